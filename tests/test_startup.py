"""Start-up does no work it does not need: ``import olident`` and every ``--help`` load no stage, and
a Ctrl-C at any moment, during a stage's imports too, ends with exit 130 and no traceback.

These are tests of work done (which modules are in ``sys.modules``), not of time: the time is
benchmarks/startup.py's, measured against numpy and scipy.optimize in the same run.
"""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# what a fit, a recording or a report needs, and a help screen or the facade's import does not
HEAVY = ("numpy", "pandas", "pyarrow", "scipy", "scipy.stats", "scipy.signal", "scipy.optimize", "lmfit",
         "reportlab", "pypdf", "matplotlib", "can", "canopen", "serial", "minimalmodbus", "h5py", "nptdms")
COMMANDS = ("fit", "simulate", "record", "analyze", "report", "demo", "decode", "rigs", "devices")


def _python(code: str, *args, timeout=120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=timeout,
                          cwd=ROOT)


def _loaded_after(statement: str) -> tuple[list, str]:
    code = (f"import sys, json, io, contextlib\nout = io.StringIO()\n"
            f"with contextlib.redirect_stdout(out):\n    {statement}\n"
            f"print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))\nprint(len(out.getvalue()))")
    r = _python(code)
    assert r.returncode == 0, r.stderr
    heavy, chars = r.stdout.strip().splitlines()[-2:]
    return json.loads(heavy), chars


def test_import_olident_loads_no_stage():
    heavy, _ = _loaded_after("import olident")
    assert heavy == []


@pytest.mark.parametrize("argv", [["--help"], *[[c, "--help"] for c in COMMANDS]])
def test_every_help_screen_is_built_without_loading_a_stage(argv):
    statement = ("from olident.cli import main\n    try:\n        main(%r)\n    except SystemExit:\n        pass" % argv)
    heavy, chars = _loaded_after(statement)
    assert heavy == [] and int(chars) > 200      # and the help was printed


def test_the_public_names_still_load_their_stage_on_first_use():
    r = _python("import sys, olident\nf = olident.fit\nprint('olident.identify' in sys.modules, callable(f))")
    assert r.returncode == 0 and r.stdout.split() == ["True", "True"], r.stderr


def test_ctrl_c_while_a_stage_is_being_imported_ends_with_130_and_no_traceback(tmp_path):
    """A KeyboardInterrupt raised by the import of pandas (which only a running command loads)."""
    code = ("import sys\n"
            "class Interrupt:\n"
            "    def find_spec(self, name, path=None, target=None):\n"
            "        if name == 'pandas':\n"
            "            raise KeyboardInterrupt\n"
            "sys.meta_path.insert(0, Interrupt())\n"
            "from olident.cli import main\n"
            "sys.exit(main(['fit', sys.argv[1], '--mass', '6.6']))")
    r = _python(code, str(ROOT / "data" / "free-vibration" / "run1.csv"))
    assert r.returncode == 130 and "Traceback" not in r.stderr and "interrupted" in r.stderr, r.stderr


# what the `olident` command's script does (`from olident.__main__ import run; sys.exit(run())`),
# saying on stderr when its import line is done: the delays count from there, so that they fall in
# the command line's own imports and work however slow the machine is today. Before it (Python's
# start-up, the package root and the 15-line __main__ being read) no program's code can catch a signal
_AFTER_START = ("import sys\nfrom olident.__main__ import run\nsys.stderr.write('up\\n'); sys.stderr.flush()\n"
                "sys.argv = ['olident', 'fit', sys.argv[1], '--mass', '6.6', '--jobs', '1']\nsys.exit(run())")


def _interrupt_after(delay_s: float):
    p = subprocess.Popen([sys.executable, "-c", _AFTER_START, str(ROOT / "data" / "free-vibration")],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    assert p.stderr.readline() == "up\n"
    time.sleep(delay_s)
    running = p.poll() is None
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    return p.returncode, err, running


@pytest.mark.parametrize("delay_s", [0.0, 0.05, 0.15, 0.3, 0.5, 0.8])
def test_sigint_at_any_moment_ends_with_130_and_no_traceback(delay_s):
    """A real SIGINT to a fit as a process, early (the command line or a stage loading: scipy's
    pybind11 modules turn a KeyboardInterrupt in their start-up into "ImportError: initialization
    failed", and CPython would then exit by SIGINT, not 130) or later (fitting). On a loaded machine a
    signal sent at once can still fall in the two lines of this harness between its "up" and the
    call of olident's ``run()`` (a traceback whose only frame is ``<string>``): then it is sent again."""
    for _ in range(5):
        code, err, running = _interrupt_after(delay_s)
        harness_only = "Traceback" in err and "olident" not in err.split("Traceback", 1)[1]
        if not harness_only:
            break
    assert "Traceback" not in err, err
    if running:
        assert code == 130 and err.rstrip().endswith("interrupted"), (code, err)


def test_the_lazy_names_and_the_statically_visible_ones_are_the_same():
    """``olident/__init__.py`` names each public object twice: ``_PUBLIC`` for the import on first use,
    and a ``TYPE_CHECKING`` block that type checkers and mkdocstrings read. They must agree."""
    import ast

    import olident
    tree = ast.parse((ROOT / "olident" / "__init__.py").read_text())
    block = next(n for n in tree.body if isinstance(n, ast.If) and getattr(n.test, "id", "") == "TYPE_CHECKING")
    static = {}
    for imp in block.body:
        for a in imp.names:
            static[a.asname or a.name] = (imp.module, a.name) if imp.module != "olident" else (f"olident.{a.name}", None)
    assert static == {k: tuple(v) for k, v in olident._PUBLIC.items()}
    assert set(olident.__all__) == set(static) | {"__version__"}


def test_a_ctrl_c_while_the_command_sets_up_its_logging_ends_with_130(monkeypatch, capsys):
    """A SIGINT once fell in logging.basicConfig, between parsing and the command's own handlers,
    and ended in a traceback (seen in CI at a 0.15 s delay); injected there, it is an exit 130."""
    import logging

    from olident.cli import main

    def interrupted(*a, **kw):
        raise KeyboardInterrupt
    monkeypatch.setattr(logging, "basicConfig", interrupted)
    assert main(["rigs"]) == 130
    assert "olident rigs: interrupted" in capsys.readouterr().err


def test_a_ctrl_c_inside_the_import_systems_callbacks_comes_again_outside_them():
    # CI caught one: a SIGINT landing in importlib's module-lock weakref callback raised there, which
    # Python prints as "Exception ignored … Traceback" and drops. The handler now sends it again
    # 10 ms later instead; elsewhere it raises as before
    from types import SimpleNamespace

    from olident import cli
    frame = SimpleNamespace(f_code=SimpleNamespace(co_filename="<frozen importlib._bootstrap>"))
    got = []
    previous = signal.signal(signal.SIGINT, lambda s, f: got.append(s))
    try:
        cli._sigints.clear()
        cli._on_sigint(signal.SIGINT, frame)            # returns: nothing raised inside the callback
        deadline = time.monotonic() + 5.0
        while not got and time.monotonic() < deadline:
            time.sleep(0.005)
        assert got == [signal.SIGINT]                    # and the Ctrl-C came again, to this handler
        with pytest.raises(KeyboardInterrupt):
            cli._on_sigint(signal.SIGINT, sys._getframe())
    finally:
        signal.signal(signal.SIGINT, previous)
        cli._sigints.clear()
