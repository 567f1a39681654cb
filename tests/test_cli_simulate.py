"""`olident simulate` end to end: defaults, JSON schema, --line from fit, --out files, bad input."""
import json

import pytest

from .conftest import SAMPLES

STRATS = ["original", "adjust1", "adjust2", "zv", "zvd", "period"]


def test_default_table_has_every_strategy(run_cli):
    code, out, err = run_cli("simulate")
    assert code == 0, err
    assert "paper forcing" in out
    for s in STRATS:
        assert f"\n{s} " in out


def test_json_schema_and_the_papers_case(run_cli):
    code, out, _ = run_cli("simulate", "--json", "--forcing", "newton")
    d = json.loads(out)
    assert d["schema"] == "olident.simulate/1" and d["forcing"] == "newton"
    assert set(d["line"]) >= {"k", "c", "mass", "omega_n", "zeta"}
    assert d["line"]["omega_n"] == pytest.approx(31.30, abs=0.01) and d["line"]["zeta"] == pytest.approx(0.0303, abs=1e-4)
    assert list(d["strategies"]) == STRATS
    for m in d["strategies"].values():
        assert set(m) >= {"f0_peak_N", "y0_min_mm", "y0_final_mm", "y0_p2p_mm", "residual_mm", "end_error"}
        assert set(m["end_error"]) == {"max_mm", "mean_mm", "rmse_mm"}
    s = d["strategies"]
    # the compensations bring the end closer to the desired path, strategy 2 the closest (docs/model.md §6)
    assert s["adjust2"]["end_error"]["mean_mm"] < s["adjust1"]["end_error"]["mean_mm"] < s["original"]["end_error"]["mean_mm"]
    # newton forcing: the static sag m0·g/k = 10.0 mm sets the base, vibration is micrometres to tenths of mm
    assert s["original"]["y0_final_mm"] == pytest.approx(-6.6 * 9.80665 / 6468 * 1e3, rel=1e-3)
    assert max(m["y0_p2p_mm"] for m in s.values()) < 0.5


def test_line_from_fit_json(run_cli, tmp_path):
    code, out, _ = run_cli("fit", *SAMPLES, "--mass", 6.6, "--json")
    fit = tmp_path / "fit.json"
    fit.write_text(out)
    agg = json.loads(out)[-1]["params"]
    code, out, err = run_cli("simulate", "--line", fit, "--strategy", "adjust2", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["line"]["k"] == pytest.approx(agg["k"]["value"]) and d["line"]["mass"] == pytest.approx(6.6)
    assert list(d["strategies"]) == ["adjust2"]


def test_out_writes_csv_plans_and_figures(run_cli, tmp_path):
    code, _, err = run_cli("simulate", "--strategy", "adjust1", "--out", tmp_path)
    assert code == 0, err
    lines = (tmp_path / "adjust1.csv").read_text().splitlines()
    cols = lines[0].split(",")
    assert cols[:3] == ["t_s", "theta2_deg", "theta3_deg"]  # what `olident record` takes as a plan
    assert {"dtheta2_dps", "ddtheta2_dps2", "f0_N", "y0_mm", "y_flex_mm", "y_desired_mm"} <= set(cols)
    first = dict(zip(cols, map(float, lines[1].split(","))))
    # strategy 1 starts from the original start pose at constant rate; in the paper's forcing the
    # base starts on the unloaded line (the weight comes on at t = 0)
    assert first["theta3_deg"] == 90.0 and first["ddtheta2_dps2"] == 0.0 and first["y0_mm"] == 0.0
    for f in ("end_trajectories.png", "joints.png", "forcing.png", "line_response.png"):
        assert (tmp_path / f).read_bytes()[:4] == b"\x89PNG"


def test_span_10(run_cli):
    code, out, err = run_cli("simulate", "--span", "10", "--forcing", "newton", "--json")
    assert code == 0, err
    d = json.loads(out)
    # EI from the 20 mm placeholder sag: mid-span stiffness m0·g/sag, the profile peaks at mid-span there
    assert d["line"]["k"] == pytest.approx(6.6 * 9.80665 / 0.02, rel=1e-9)
    sag = d["span"]["sag_profile"]["sag_mm"]
    assert max(sag) == sag[len(sag) // 2] == pytest.approx(20.0, rel=1e-9) and d["plan"]["node_s"] == 3.5
    assert "placeholder" in d["span"]["assumption"]
    code, out, _ = run_cli("simulate", "--span", "10", "--span-sag", 0.015, "--json", "--strategy", "original")
    assert json.loads(out)["line"]["k"] == pytest.approx(6.6 * 9.80665 / 0.015, rel=1e-9)
    # a sag the forearm cannot make up is a clear error
    code, _, err = run_cli("simulate", "--span", "10", "--span-sag", 0.05)
    assert code == 1 and "the forearm reaches" in err


@pytest.mark.parametrize("args,match,exit_code", [
    (["--line", "nope.json"], "no such file", 1),        # an input that cannot be read
    (["--k", "-5"], "--k must be a positive number", 2),  # an option out of range: usage
    (["--duration", "0"], "--duration must be a positive number", 2),
])
def test_bad_input(run_cli, args, match, exit_code):
    code, _, err = run_cli("simulate", *args)
    assert code == exit_code and match in err and "Traceback" not in err


def test_fit_json_without_mass_is_refused(run_cli, tmp_path):
    code, out, _ = run_cli("fit", SAMPLES[0], "--json")
    p = tmp_path / "f.json"
    p.write_text(out)
    code, _, err = run_cli("simulate", "--line", p)
    assert code == 1 and "holds no k and c" in err


def test_config_file(run_cli, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[line]\nk_N_m = 5000.0\nc_Ns_m = 10.0\nmass_kg = 6.6\n[plan]\nduration_s = 4.0\n")
    code, out, err = run_cli("simulate", "--config", cfg, "--json", "--strategy", "original")
    d = json.loads(out)
    assert code == 0 and d["line"]["k"] == 5000.0 and d["plan"]["duration_s"] == 4.0
    bad = tmp_path / "b.toml"
    bad.write_text("[lien]\nk = 1\n")
    code, _, err = run_cli("simulate", "--config", bad)
    assert code == 1 and "unknown section(s) lien" in err


def test_help_starts_with_examples(run_cli):
    code, out, _ = run_cli("simulate", "--help")
    assert out.split("\n\n", 1)[1].startswith("examples:\n  olident simulate")
