"""The package's version, in a module of its own: every stage stamps its JSON with it, and importing
the package root for it would make each stage depend on everything the root imports."""
__version__ = "0.1.0"
