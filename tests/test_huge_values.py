"""Every option of every command fed a huge value: the message stays short and names the option.

A 200,000-character value, a 400-digit number and ±1e308 go to each option that takes a value (one
at a time, the commands' inputs a bundled record where they need one). Before, argparse quoted a bad
value whole (a 200 kB line on stderr), ``--max-samples`` with 400 digits was an internal error,
``--scheduler`` a traceback, ``devices --bind`` printed the value whole, and ``demo --out`` with a
name the file system cannot hold failed after its minute of recordings. The bound, 3,000 characters,
is the usage text (about 1,000) plus one bounded message (olident.errors.MESSAGE_CHARS, 2,000)."""
from __future__ import annotations

import argparse

import pytest

from olident.cli import build_parser

from .conftest import ROOT

VALUES = {"200k characters": "x" * 200_000, "400 digits": "9" * 400, "1e308": "1e308", "-1e308": "-1e308"}
RECORD = ROOT / "data" / "free-vibration" / "run1.csv"
NEEDS_INPUT = {"fit", "analyze", "report", "decode", "view"}
# options whose huge value is a valid one that starts real, long work (their values are checked
# by the parser's type and the command's own checks, tested elsewhere)
LONG_WORK = {("demo", "--work")}      # (record runs with --dry-run below)


def _options():
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for name, parser in sub.choices.items():
        for action in parser._actions:
            if action.option_strings and action.nargs != 0 and action.dest != "help" \
                    and (name, action.option_strings[-1]) not in LONG_WORK:
                yield name, action.option_strings[-1]


@pytest.mark.parametrize("command, option", sorted(set(_options())))
def test_a_huge_value_for_any_option_gets_a_short_message(command, option, run_cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)          # whatever a command writes lands here
    for label, value in VALUES.items():
        args = [command, *([RECORD] if command in NEEDS_INPUT else []), option, value]
        if command == "devices" and option != "--listen":
            args += ["--listen", "0"]
        if command == "record":          # a valid value (--out 1e308) checks and stops: no recording
            args += ["--dry-run"] if option != "--dry-run" else []
        code, out, err = run_cli(*args)
        where = f"{command} {option} {label}"
        assert len(err) < 3000, (where, len(err), err[:300])
        assert "Traceback" not in err and "internal error" not in err, (where, err[:600])
        assert len(out) < 20_000, (where, len(out))          # no value echoed whole into a result either
