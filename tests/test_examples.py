"""The examples run as the README in examples/ says, and give the numbers it promises.

examples/fit_and_simulate.py runs as a subprocess from a directory outside the repository (it must
find its data by its own location and write only into its output folder); examples/quickstart.ipynb
is executed with nbclient from examples/, as ``jupyter lab examples/quickstart.ipynb`` would run it.
"""
from __future__ import annotations

import importlib.util
import json
import re
import subprocess
import sys

import nbclient
import nbformat
import pytest

from .conftest import ROOT

EXAMPLES = ROOT / "examples"
SCRIPT = EXAMPLES / "fit_and_simulate.py"
NOTEBOOK = EXAMPLES / "quickstart.ipynb"

# The bundled runs were simulated at k = 6468 N/m, and each run's standard error is about 3 N/m
# (1.4 N/m for the mean of five), so the estimator itself lands within 0.1 %. These tests check the
# examples' plumbing, not the estimator (tests/test_estimators.py does that): ±2 % still catches
# every plumbing mistake that matters — a wrong or missing mass (k = m·ωn² moves with it, and the
# nearest plausible wrong load is tens of percent off), the wrong column or record, a default folder
# resolved against the wrong directory — while leaving room for a changed window rule or noise model.
K_TRUE_N_M = 6468.0
K_TOL_N_M = 0.02 * K_TRUE_N_M
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
K_LINE = re.compile(r"identified (?:line: )?k = ([0-9.]+) ± ([0-9.]+) N/m")


def assert_png(path):
    assert path.is_file(), f"{path} was not written"
    data = path.read_bytes()
    assert len(data) > 10_000 and data.startswith(PNG_MAGIC), f"{path}: not a real PNG ({len(data)} bytes)"


@pytest.fixture(scope="module")
def script_run(tmp_path_factory):
    """The script with its defaults, from an empty directory outside the repository."""
    cwd = tmp_path_factory.mktemp("cwd")
    proc = subprocess.run([sys.executable, str(SCRIPT)], cwd=cwd, capture_output=True, text=True,
                          timeout=300)
    return proc, cwd / "examples-out"   # the default --out, in the current directory


@pytest.fixture(scope="module")
def script():
    """The script as a module, for its helpers."""
    spec = importlib.util.spec_from_file_location("fit_and_simulate", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow   # several seconds; CI runs it with -m slow
def test_script_runs_from_outside_the_repository(script_run):
    proc, out = script_run
    assert proc.returncode == 0, proc.stderr
    assert "fitting 5 record(s)" in proc.stdout
    assert out.is_dir()


@pytest.mark.slow   # several seconds; CI runs it with -m slow
def test_script_prints_k_near_the_simulated_line(script_run):
    proc, _ = script_run
    m = K_LINE.search(proc.stdout)
    assert m, proc.stdout
    k, k_se = float(m.group(1)), float(m.group(2))
    assert abs(k - K_TRUE_N_M) <= K_TOL_N_M
    assert 0 < k_se < 10   # the mean of five runs of ≈3 N/m each


@pytest.mark.slow   # shares the script run (7 s) of the two above; CI runs it with -m slow
def test_script_writes_the_figures_the_fit_and_the_plans(script_run):
    _, out = script_run
    for name in ("zeta_vs_amplitude.png", "end_trajectories.png"):
        assert_png(out / name)
    for i in range(1, 6):
        assert_png(out / "fits" / f"run{i}.png")
    for strategy in ("original", "adjust1", "adjust2"):
        plan = out / "plans" / f"{strategy}.csv"
        assert plan.is_file() and plan.read_text().startswith("t_s,")
    docs = json.loads((out / "line.json").read_text(encoding="utf-8"))
    agg = [d for d in docs if d["kind"] == "aggregate"]
    assert len(agg) == 1 and agg[0]["n_runs"] == 5 and agg[0]["mass_kg"] == 6.6


def test_script_prints_an_rmse_per_strategy_and_compensation_helps(script_run):
    proc, _ = script_run
    rmse = {m.group(1): float(m.group(2))
            for m in re.finditer(r"^\s+(original|adjust1|adjust2)\s+([0-9.]+)\s", proc.stdout, re.M)}
    assert set(rmse) == {"original", "adjust1", "adjust2"}, proc.stdout
    # the original plan runs m0·g/k ≈ 10 mm low; both strategies compensate most of it
    assert rmse["original"] == pytest.approx(6.6 * 9.81 / K_TRUE_N_M * 1e3, rel=0.05)
    assert rmse["adjust2"] < rmse["adjust1"] < 0.5 * rmse["original"]


def test_script_resolves_a_relative_folder_against_the_repository(script, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert script.resolve_folder(None) == ROOT / "data" / "free-vibration"
    assert script.resolve_folder("data/seismometer") == ROOT / "data" / "seismometer"
    (tmp_path / "mine").mkdir()
    assert script.resolve_folder("mine").resolve() == (tmp_path / "mine").resolve()   # the current directory first
    names = [p.name for p in script.records_in(ROOT / "data" / "seismometer")]
    assert names == ["Q1.txt", "Q2_20.txt", "Q3_10.txt", "Q4_5.txt"]   # not LICENSE, not SOURCE.md
    trials = [p.name for p in script.records_in(ROOT / "data" / "trajectory")]
    assert "original-1" in trials   # Recording folders count as records


def test_script_refuses_a_folder_with_nothing_to_fit(script, tmp_path, capsys):
    assert script.main([str(tmp_path / "missing"), "--out", str(tmp_path / "out")]) == 1
    assert "no such folder" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert script.main([str(tmp_path / "empty"), "--out", str(tmp_path / "out")]) == 1
    assert "no decay files" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_notebook_is_stored_without_outputs():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert len(code) >= 8
    assert all(c.outputs == [] and c.execution_count is None for c in code), "clear the notebook's outputs"


# a kernel start, the fits, the analysis and four figures: 6–10 s on an idle two-core machine, up to
# 17 s on a busy one, so it is marked slow (left out by default; -m slow runs it)
@pytest.mark.slow
def test_notebook_runs_and_finds_the_identified_line():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(EXAMPLES)}})
    client.execute()   # raises CellExecutionError on the first cell that fails
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    text = "\n".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    m = K_LINE.search(text)
    assert m, text
    assert abs(float(m.group(1)) - K_TRUE_N_M) <= K_TOL_N_M
    assert f"repository root {ROOT}" in text
    assert "Table 3" in text and "Table 4" in text   # the trajectory trials were analyzed
    assert re.search(r"adjust2\s+end error RMSE\s+[0-9.]+ mm", text)
    figures = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(figures) >= 4   # decay fit, ζ against amplitude, end trajectories, trials
