"""Every example a command's --help shows runs as written, from an empty folder.

Each command's examples are taken from its help text (what a person reads), in order, as one
session in a fresh empty folder: a line may use what an earlier line of the same block made (the
sample data copied by ``olident data --copy data``, a ``fit.json``). A line marked ``(hardware)``
needs a bench this machine does not have: it must end with olident's own one-line error (exit 1 or
2), never a traceback. The quick test parses every line with olident's own parser (a misspelt or
removed option fails it) and checks each ``data/…`` path against the installed samples; the slow
one runs them all in a shell, as a person pastes them.
"""
from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from olident import data
from olident.cli import build_parser

COMMANDS = ("analyze", "data", "decode", "demo", "devices", "fit", "record", "report", "rigs", "simulate")
SUBSTITUTION = re.compile(r'"\$\((olident data --path [^)]+)\)"')


def help_text(command: str) -> str:
    p = subprocess.run([sys.executable, "-m", "olident", command, "--help"], capture_output=True, text=True,
                       env={**os.environ, "COLUMNS": "200"}, timeout=60)
    assert p.returncode == 0, p.stderr
    return p.stdout


def examples(command: str) -> list[tuple[str, bool]]:
    """(shell line, needs hardware) for each example line of the command's --help, in order."""
    text = help_text(command)
    block = text.split("examples", 1)[1].split("\n\n", 1)[0]
    out: list[tuple[str, bool]] = []
    for line in block.splitlines()[1:]:
        s = line.strip()
        if s.startswith("olident ") or s.startswith("olident\t"):
            out.append((s, "(hardware)" in s))
        elif s.startswith("#") and out and "(hardware)" in s:
            out[-1] = (out[-1][0], True)      # a continuation comment under the line
    assert out, f"olident {command} --help shows no example"
    return out


def argv_of(line: str) -> list[str]:
    """The line as olident's argv: without the shell comment and redirection, a substitution of
    ``olident data --path X`` replaced by the sample's path."""
    line = SUBSTITUTION.sub(lambda m: shlex.quote(str(data.path(m.group(1).split()[-1]))), line)
    words = shlex.split(line, comments=True)
    if ">" in words:
        words = words[:words.index(">")]
    assert words[0] == "olident"
    return words[1:]


@pytest.mark.parametrize("command", COMMANDS)
def test_every_example_parses_with_the_options_that_exist(command):
    parser = build_parser()
    for line, _ in examples(command):
        argv = argv_of(line)
        try:
            parser.parse_args(argv)
        except SystemExit as exc:   # argparse's error: an option or value the parser refuses
            pytest.fail(f"olident {command} --help shows {line!r}, which the parser refuses (exit {exc.code})")


@pytest.mark.parametrize("command", COMMANDS)
def test_every_sample_an_example_names_is_installed(command):
    lines = examples(command)
    copied = any(argv_of(line)[:3] == ["data", "--copy", "data"] for line, _ in lines)
    made_here = {"data/run1"}      # record's example records it, the next line fits it
    for line, _ in lines:
        for word in argv_of(line):
            if word.startswith("data/") and word not in made_here:
                assert copied, f"{line!r} names {word} but the examples never copy the sample data"
                base = data.root()
                matches = list(base.glob(word[len("data/"):]))
                assert matches, f"{line!r}: {word} is not in the installed sample data"


@pytest.mark.slow   # every example of every command, the demo twice: several minutes; CI runs it with -m slow
@pytest.mark.parametrize("command", COMMANDS)
def test_every_example_runs_as_written_in_an_empty_folder(command, tmp_path):
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
           "MPLBACKEND": "Agg"}
    for line, hardware in examples(command):
        if line.startswith("olident devices") and "--bind" not in line and "--listen 0" not in line:
            # tests listen on loopback only (the network rule); a lab's run listens on every interface
            line = line.split("#")[0].rstrip() + " --bind 127.0.0.1"
        p = subprocess.run(["bash", "-c", line], cwd=tmp_path, env=env, capture_output=True, text=True,
                           timeout=600, stdin=subprocess.DEVNULL)
        assert "Traceback" not in p.stderr, f"{line}\n{p.stderr[-2000:]}"
        if hardware:
            assert p.returncode in (1, 2), f"{line}: needs a bench, yet exit {p.returncode}\n{p.stderr[-800:]}"
            assert p.stderr.strip().splitlines()[-1].startswith("olident"), p.stderr[-800:]
        else:
            assert p.returncode == 0, f"{line}\nexit {p.returncode}\n{p.stderr[-2000:]}"
