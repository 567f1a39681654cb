"""A stop asked for before the code that honours it is running.

``olident record`` turns SIGTERM and SIGHUP into a KeyboardInterrupt from its first instant; but a
library running in the main thread at that moment may swallow the exception (a bare ``except``
while it opens a port or a socket), and the run would go on to "complete" as if never asked to
stop. The signal is also noted here, and the recorder, once its own handlers are in place, ends
the run at once when a stop was asked for.
"""
from __future__ import annotations

asked: list[str] = []


def ask(name: str) -> None:
    """Note that ``name`` (a signal's name) asked the run to stop."""
    asked.append(name)


def clear() -> None:
    asked.clear()
