"""The ``olident`` command line: it parses and dispatches; each sub-command lives in
``olident.commands`` and turns its arguments into one library call.

Results go to stdout (a table, or JSON with ``--json``), messages to stderr. Exit codes: 0 done,
1 an input could not be processed (the message says why), 2 usage, 130 interrupted.
"""
from __future__ import annotations

import argparse
import logging
import os
import sys

from olident._version import __version__
from olident.commands import COMMANDS
from olident.commands.common import flagify
from olident.errors import OlidentError, ParameterError

log = logging.getLogger("olident")


def build_parser() -> argparse.ArgumentParser:
    """The parser of every sub-command (the docs' command pages are generated from it)."""
    parser = argparse.ArgumentParser(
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


def main(argv: list[str] | None = None) -> int:
    for stream in (sys.stdout, sys.stderr):   # ωn, ζ, ± on a terminal that cannot show them: escapes, not a crash
        if hasattr(stream, "reconfigure"):
            stream.reconfigure(errors="backslashreplace")
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="olident: %(message)s", stream=sys.stderr)
    log.setLevel(logging.DEBUG if args.verbose else logging.WARNING)
    names = getattr(sys.modules[args.func.__module__], "FLAG_NAMES", None)
    try:
        return args.func(args)
    except ParameterError as exc:     # an option out of range: a usage error, exit 2
        parser.exit(2, f"olident {args.command}: error: {flagify(str(exc), names)}\n")
    except OlidentError as exc:
        print(f"olident {args.command}: error: {flagify(str(exc), names)}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # the reader (head, less) closed stdout: nothing more to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:   # a path the file system refuses (a folder for a file, a full disk, no permission)
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"olident {args.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"olident {args.command}: interrupted", file=sys.stderr)
        return 130
