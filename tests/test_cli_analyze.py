"""`olident analyze` on the bundled trials (recorded from the simulated rig) and on broken ones."""
import json
import shutil

import pytest

from .conftest import ROOT

TRIALS = sorted((ROOT / "data" / "trajectory").iterdir())


def test_bundled_trials_exist():
    names = {p.name for p in TRIALS}
    assert names == {f"{s}-{k}" for s in ("original", "adjust1", "adjust2") for k in (1, 2)}


def test_tables_and_json_on_the_bundled_trials(run_cli):
    code, out, err = run_cli("analyze", *TRIALS)
    assert code == 0, err
    assert "Table 3" in out and "Table 4" in out and "smaller than the original" in out
    code, out, err = run_cli("analyze", *TRIALS, "--json")
    d = json.loads(out)
    assert d["schema"] == "olident.analyze/1" and len(d["trials"]) == 6
    for t in d["trials"]:
        assert set(t) >= {"recording", "strategy", "error", "model_error", "base_motion", "budget_mean_abs_mm"}
        e = t["error"]
        assert e["max_mm"] >= e["rmse_mm"] >= e["mean_mm"] >= 0 and e["velocity_change_mm_s"] >= 0
        # the four parts of the budget add up to the error, to float precision
        assert t["budget_mean_abs_mm"]["closure_mm"] < 1e-9
        # static sag 10.0 mm (m0·g/k) is what the rebuilt-minus-measured base shows
        assert t["base_motion"]["measured_mean_mm"] == pytest.approx(-10.0, abs=0.3)
    s = d["strategies"]
    assert s["adjust2"]["error"]["mean_mm"]["mean"] < s["adjust1"]["error"]["mean_mm"]["mean"] \
        < s["original"]["error"]["mean_mm"]["mean"]
    # the model (same line, newton forcing) predicts the ordering and the size to within ~1 mm: the
    # rest is the pitch β1, which the model leaves out
    for name, v in s.items():
        assert abs(v["model_error"]["mean_mm"]["mean"] - v["error"]["mean_mm"]["mean"]) < 1.2
    imp = d["improvement"]["adjust2"]["error"]
    assert imp["ratio"] == pytest.approx(s["original"]["error"]["mean_mm"]["mean"] / s["adjust2"]["error"]["mean_mm"]["mean"])


def test_out_writes_series_and_figure(run_cli, tmp_path):
    code, _, err = run_cli("analyze", TRIALS[0], "--out", tmp_path)
    assert code == 0, err
    assert (tmp_path / f"{TRIALS[0].name}.csv").exists()
    assert (tmp_path / "trajectories.png").read_bytes()[:4] == b"\x89PNG"


def broken(tmp_path, edit):
    dst = tmp_path / "trial"
    shutil.copytree(TRIALS[0], dst)
    edit(dst)
    return dst


def test_misaligned_trial_is_refused(run_cli, tmp_path):
    def late(d):
        run = json.loads((d / "run.json").read_text())
        run["experiment"]["plan_start_s"] = 60.0
        (d / "run.json").write_text(json.dumps(run))
    code, _, err = run_cli("analyze", broken(tmp_path, late))
    assert code == 1 and "do not overlap" in err


def test_gappy_trial_is_refused(run_cli, tmp_path):
    def gap(d):
        lines = (d / "joints.csv").read_text().splitlines()
        keep = [ln for i, ln in enumerate(lines) if not (200 <= i < 500)]  # 3 s without joint angles
        (d / "joints.csv").write_text("\n".join(keep) + "\n")
    code, _, err = run_cli("analyze", broken(tmp_path, gap))
    assert code == 1 and "at least 90%" in err and "Traceback" not in err


def test_a_slower_but_gapless_laser_still_covers_the_motion(run_cli, tmp_path):
    # a busy host polls the Y laser at 80 % of its rate, evenly: fewer samples, no hole. Coverage is
    # the time spanned without a gap, so the trial is analysed (counting samples would call it 80 %)
    def thin(d):
        lines = (d / "laser_y.csv").read_text().splitlines()
        keep = [ln for i, ln in enumerate(lines) if i == 0 or i % 5 != 0]
        (d / "laser_y.csv").write_text("\n".join(keep) + "\n")
    code, out, err = run_cli("analyze", broken(tmp_path, thin), "--json")
    assert code == 0, err
    assert json.loads(out)["trials"][0]["alignment"]["samples"] > 0


def test_short_and_wrong_inputs(run_cli, tmp_path):
    def short(d):
        lines = (d / "laser_y.csv").read_text().splitlines()
        (d / "laser_y.csv").write_text("\n".join(lines[:105]) + "\n")  # stops right as the plan starts
    code, _, err = run_cli("analyze", broken(tmp_path, short))
    assert code == 1 and ("do not overlap" in err or "at least 90%" in err)
    free = tmp_path / "fv"
    free.mkdir()
    (free / "run.json").write_text(json.dumps({"experiment": {"kind": "free-vibration"}}))
    code, _, err = run_cli("analyze", free)
    assert code == 1 and "not a trajectory trial" in err
    code, _, err = run_cli("analyze", tmp_path / "nope")
    assert code == 1 and "not a Recording folder" in err
