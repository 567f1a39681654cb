"""The ``olident`` command line: it parses and dispatches; each sub-command lives in
``olident.commands`` and turns its arguments into one library call.

Results go to stdout (a table, or JSON with ``--json``), messages to stderr. Exit codes: 0 done,
1 an input could not be processed (the message says why), 2 usage, 130 interrupted.
"""
from __future__ import annotations

import argparse
import logging
import os
import re
import signal
import sys
import threading

from olident._version import __version__
from olident.commands import COMMANDS
from olident.commands.common import flagify
from olident.errors import SHOWN_CHARS, OlidentError, ParameterError, bounded, shown

log = logging.getLogger("olident")


class Parser(argparse.ArgumentParser):
    """argparse's parser, with its usage errors short: it quotes a bad value whole (a 200 kB value, a
    200 kB message), so each quoted value is cut as every olident message cuts it. The sub-commands'
    parsers are of this class too (add_subparsers makes them of the parent's)."""

    def error(self, message):
        message = re.sub(r"'([^']{%d,})'" % SHOWN_CHARS, lambda m: shown(m.group(1)), message)
        super().error(bounded(message))


def build_parser() -> argparse.ArgumentParser:
    """The parser of every sub-command (the docs' command pages are generated from it)."""
    parser = Parser(
        prog="olident",
        description="Record, identify, simulate and analyze overhead-line robot experiments: the line's "
                    "stiffness and damping from free-vibration tests, the rigid–flexible coupled model, the end error.",
        epilog="examples:\n  olident demo                                   # the whole chain, no hardware\n"
               "  olident fit data/free-vibration/*.csv --mass 6.6\n  olident rigs\n\n"
               "Run 'olident COMMAND --help' for a command's options.",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"olident {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress to stderr")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for module in COMMANDS:
        module.add_parser(sub)
    return parser


_sigints: list = []   # the Ctrl-Cs this call of main() received


def _on_sigint(signum, frame):
    _sigints.append(signum)
    if frame is not None and frame.f_code.co_filename.startswith("<frozen importlib") and len(_sigints) < 50:
        # inside the import system's own callbacks (a module lock's weakref callback) an exception is
        # "ignored" with a traceback printed and lost: the Ctrl-C is delivered again 10 ms later
        again = threading.Timer(0.01, os.kill, (os.getpid(), signum))
        again.daemon = True
        again.start()
        return
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    for stream in (sys.stdout, sys.stderr):   # ωn, ζ, ± on a terminal that cannot show them: escapes, not a crash
        if hasattr(stream, "reconfigure"):
            stream.reconfigure(errors="backslashreplace")
    _sigints.clear()
    previous = None
    try:   # Python's own handler, counted: a Ctrl-C that a library turns into something else is still known
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            previous = signal.signal(signal.SIGINT, _on_sigint)
    except ValueError:   # not the main thread: Python's handler stays
        pass
    try:
        try:
            parser = build_parser()
            args = parser.parse_args(argv)
        except KeyboardInterrupt:
            return interrupted("olident")
        try:
            return _run(parser, args)
        except KeyboardInterrupt:   # in the lines around the command's own handlers (logging's set-up)
            return interrupted(f"olident {args.command}")
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)


def interrupted(who: str) -> int:
    """Exit status 130 after a Ctrl-C, said once. When the KeyboardInterrupt came out of code an
    extension module ran at its start-up, CPython notes it and, although it was caught, would end the
    process by SIGINT instead of the 130: PyRun_SimpleString clears that note (it does so on entry)."""
    print(f"{who}: interrupted", file=sys.stderr)
    try:
        import ctypes
        ctypes.pythonapi.PyRun_SimpleString(b"pass")
    except (ImportError, AttributeError, OSError):
        pass
    return 130


def _run(parser, args) -> int:
    """The sub-command, its errors as messages and exit codes; a Ctrl-C at any moment (the stage's
    imports, which load only now, included) ends with 130 and no traceback."""
    logging.basicConfig(level=logging.WARNING, format="olident: %(message)s", stream=sys.stderr)
    log.setLevel(logging.DEBUG if args.verbose else logging.WARNING)
    names = getattr(sys.modules[args.func.__module__], "FLAG_NAMES", None)
    try:
        rc = args.func(args)
    except ParameterError as exc:     # an option out of range: a usage error, exit 2
        parser.exit(2, f"olident {args.command}: error: {bounded(flagify(str(exc), names))}\n")
    except OlidentError as exc:
        print(f"olident {args.command}: error: {bounded(flagify(str(exc), names))}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # the reader (head, less) closed stdout: nothing more to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:   # a path the file system refuses (a folder for a file, a full disk, no permission)
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"olident {args.command}: error: {bounded(f'{where}{exc.strerror or exc}')}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return interrupted(f"olident {args.command}")
    except MemoryError:      # an input larger than this machine holds: say so, not a traceback
        print(f"olident {args.command}: error: not enough memory for this input; give a shorter record "
              "or stretch, or use a machine with more memory", file=sys.stderr)
        return 1
    except ImportError:
        if _sigints:   # an extension's start-up (pybind11: "initialization failed") turned the Ctrl-C into this
            return interrupted(f"olident {args.command}")
        raise
    if _sigints:       # a Ctrl-C some library swallowed: the run went on, but it ends saying it was asked to stop
        return interrupted(f"olident {args.command}")
    return rc
