"""One module per sub-command that outgrew cli.py: argument parsing, running, output."""
