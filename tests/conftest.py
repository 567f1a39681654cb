"""Shared fixtures: the CLI runner, paths to bundled and shared data."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from olident.cli import main

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = sorted((ROOT / "data" / "free-vibration").glob("run*.csv"))
SHARED = ROOT.parent / "shared"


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
    d = SHARED / "real-data" / "seismometer"
    if not d.is_dir():
        if os.environ.get("CI"):
            pytest.fail(f"{d} is missing: CI lays shared/ beside the clone")
        pytest.skip("shared/real-data is not beside this checkout")
    return d
