"""MkDocs hook: put the real ``olident --help`` text into the command pages.

A page writes a marker on a line of its own:

    <!-- olident-help -->            the top-level ``olident --help``
    <!-- olident-help fit -->        ``olident fit --help``
    <!-- olident-help rigs copy -->  a nested sub-command, should one ever exist

and the hook replaces it with a fenced ``text`` block holding that parser's help, taken from
``olident.cli.build_parser()`` at build time. The pages therefore cannot drift from the code.

A marker that names a command the parser does not have raises ``PluginError``, which stops
the build (``mkdocs build`` and ``mkdocs build --strict`` alike), so a renamed or removed
command is noticed. The help is formatted 100 columns wide whatever the terminal, and without
colour, so the output is the same on every machine.

Registered in ``mkdocs.yml`` under ``hooks:`` (MkDocs 1.4 or later).
"""
from __future__ import annotations

import argparse
import os
import re

from mkdocs.exceptions import PluginError

WIDTH = "100"
MARKER = re.compile(r"^[ \t]*<!--\s*olident-help((?:\s+[A-Za-z0-9_][A-Za-z0-9_-]*)*)\s*-->[ \t]*$", re.MULTILINE)
ANSI = re.compile(r"\x1b\[[0-9;]*m")

_parser: argparse.ArgumentParser | None = None


def _root() -> argparse.ArgumentParser:
    global _parser
    if _parser is None:
        try:
            from olident.cli import build_parser
        except ImportError as exc:  # the package is not installed in the environment running mkdocs
            raise PluginError(f"cli_help hook: cannot import olident.cli ({exc}); "
                              "install the package first: pip install '.[docs]'") from exc
        _parser = build_parser()
    return _parser


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """The sub-parsers of ``parser`` by name (aliases included), empty when it has none."""
    out: dict[str, argparse.ArgumentParser] = {}
    for action in parser._actions:  # argparse has no public way to walk sub-commands
        if isinstance(action, argparse._SubParsersAction):
            out.update(action.choices)
    return out


def _help(path: list[str]) -> str:
    parser = _root()
    walked = ["olident"]
    for name in path:
        subs = _subcommands(parser)
        if name not in subs:
            known = ", ".join(sorted(subs)) or "none"
            raise PluginError(f"cli_help hook: '{' '.join(walked)}' has no sub-command {name!r} "
                              f"(it has: {known})")
        parser = subs[name]
        walked.append(name)
    # argparse sizes its output from the terminal (shutil.get_terminal_size reads COLUMNS);
    # fix it, and switch colour off (Python 3.14 colours help written to a terminal)
    os.environ["COLUMNS"] = WIDTH
    os.environ["NO_COLOR"] = "1"
    if hasattr(parser, "color"):
        parser.color = False
    text = ANSI.sub("", parser.format_help()).rstrip()
    if "```" in text:
        raise PluginError(f"cli_help hook: the help of '{' '.join(walked)}' contains ``` and would end its code block")
    return text


def on_page_markdown(markdown: str, page, config, files) -> str:
    def replace(match: re.Match) -> str:
        path = match.group(1).split()
        try:
            text = _help(path)
        except PluginError as exc:
            raise PluginError(f"{page.file.src_path}: {exc}") from None
        return f"```text\n{text}\n```"

    return MARKER.sub(replace, markdown)
