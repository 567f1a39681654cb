"""Every headline benchmark runs on each change, in a small configuration (``--quick``), so that the
code behind a figure in the README or docs cannot rot unseen: each must complete and its own
correctness checks must hold (tables identical, events found equal to events plucked, the simulated
ζ recovered, a light start-up in modules loaded). The figures themselves are measured by hand."""
from __future__ import annotations

import subprocess
import sys

import pytest

from .conftest import ROOT


@pytest.mark.slow   # tens of seconds each; CI runs them with -m slow
@pytest.mark.parametrize("script, words", [
    ("fit_batch.py", ["tables identical: True", "plucks without an event starting within 3 s after them: []"]),
    ("fit_scale.py", ["growth exponent", "peak memory"]),
    ("startup.py", ["olident --help", "× baseline"]),
    ("read_scale.py", ["exponent"]),            # asserts every reader returned every row
    ("decode_scale.py", ["baseline"]),          # asserts every frame decoded, for each framing
    ("response.py", ["exact O(N) ms"]),         # exits 1 when the exact response leaves the closed form
    ("parse_scale.py", ["real frames"]),        # the adversarial byte patterns parse to the end
    ("fit_accuracy.py", ["nls targets hold: True"]),    # bias, sd/CRLB and coverage within their band
    ("friction.py", ["friction targets hold: True"]),
    ("few_cycles.py", ["few-cycle targets hold: True"]),    # fitted share, coverage, no oscillation invented   # the Coulomb model at the bound, detection, no false alarms
    ("drive.py", ["checks hold: True"]),        # the drive ends with its commands sent; every abort stops the motors
    ("record_soak.py", ["checks hold: True"]),  # complete, every stream has rows, no forged row written
    ("under_load.py", ["checks hold: True"]),   # the harness's whole path, idle and under both loads
])
def test_the_benchmark_runs_quick_and_its_checks_hold(script, words):
    args = [] if script == "parse_scale.py" else ["--quick"]     # parse_scale takes seconds as it is
    p = subprocess.run([sys.executable, str(ROOT / "benchmarks" / script), *args], capture_output=True,
                       text=True, timeout=900, cwd=ROOT)
    assert p.returncode == 0, (p.stdout[-1500:], p.stderr[-1500:])
    for w in words:
        assert w in p.stdout, p.stdout[-1500:]
