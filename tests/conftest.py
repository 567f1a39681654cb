"""Shared fixtures: the CLI runner, paths to the bundled data."""
from __future__ import annotations

from pathlib import Path

import pytest

from olident.cli import main

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = sorted((ROOT / "data" / "free-vibration").glob("run*.csv"))


@pytest.fixture
def run_cli(capsys):
    """Run ``olident ARGS`` in-process; returns (exit code, stdout, stderr)."""
    def run(*args):
        try:
            code = main([str(a) for a in args])
        except SystemExit as exc:  # argparse usage errors and --help
            code = exc.code
        out, err = capsys.readouterr()
        return code, out, err
    return run


@pytest.fixture
def seismometer_dir():
    """Real seismometer decays bundled in data/seismometer (MIT, see SOURCE.md there)."""
    d = ROOT / "data" / "seismometer"
    assert d.is_dir(), f"{d} is missing from the checkout"
    return d
