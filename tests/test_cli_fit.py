"""`olident fit` end to end: the bundled sample decays, JSON schema, tables, plots, every bad input."""
import json

import numpy as np
import pytest

from olident.sim import synthetic
from olident.io.recording import write_csv

from .conftest import SAMPLES

TRUTH = synthetic.Truth(6.6, 6468.0, 12.54)


def test_bundled_samples_exist_and_are_small():
    assert len(SAMPLES) == 5
    assert sum(p.stat().st_size for p in SAMPLES) < 250_000


def test_bundled_runs_give_the_papers_line_with_intervals_that_hold_the_truth(run_cli):
    code, out, err = run_cli("fit", *SAMPLES, "--mass", 6.6, "--json")
    assert code == 0, err
    docs = json.loads(out)
    runs, agg = docs[:-1], docs[-1]
    assert len(runs) == 5 and agg["kind"] == "aggregate" and agg["n_runs"] == 5
    p = agg["params"]
    # the brief: ωn ≈ 31.3 rad/s, ζ ≈ 0.030, k ≈ 6470 N/m, c ≈ 12.5 N·s/m
    assert p["omega_n"]["value"] == pytest.approx(31.3, abs=0.05)
    assert p["zeta"]["value"] == pytest.approx(0.030, abs=0.001)
    assert p["k"]["value"] == pytest.approx(6470, abs=20)
    assert p["c"]["value"] == pytest.approx(12.5, abs=0.3)
    for name, truth in (("omega_n", TRUTH.omega_n), ("zeta", TRUTH.zeta), ("k", TRUTH.k_N_m), ("c", TRUTH.c_Ns_m)):
        lo, hi = p[name]["ci95"]
        assert lo <= truth <= hi, (name, lo, truth, hi)


def test_json_has_the_documented_keys(run_cli):
    code, out, _ = run_cli("fit", SAMPLES[0], "--mass", 6.6, "--mass-sd", 0.05, "--json")
    assert code == 0
    d = json.loads(out)
    assert d["schema"] == "olident.fit/1" and d["kind"] == "run"
    for key in ("input", "signal", "method", "window", "snr_db", "params", "crlb", "amplitude_dependence",
                "warnings", "olident_version", "time_column", "start_sweep", "noise_sd"):
        assert key in d, key
    assert set(d["window"]) >= {"start_s", "end_s", "release_s"}
    assert d["window"]["start_s"] < d["window"]["end_s"]
    units = {"omega_n": "rad/s", "omega_d": "rad/s", "f_n": "Hz", "zeta": "1", "alpha": "1/s",
             "k": "N/m", "c": "N*s/m"}
    for name, unit in units.items():
        par = d["params"][name]
        assert set(par) == {"value", "stderr", "unit"} and par["unit"] == unit
        assert np.isfinite(par["value"]) and par["stderr"] > 0
    assert d["crlb"]["omega_n"] > 0 and d["crlb"]["zeta"] > 0
    # the mass sd widens k's error beyond the fit's alone: √((ωn²σm)² + (2mωnσω)²)
    wn, swn = d["params"]["omega_n"]["value"], d["params"]["omega_n"]["stderr"]
    assert d["params"]["k"]["stderr"] == pytest.approx(np.hypot(wn ** 2 * 0.05, 2 * 6.6 * wn * swn), rel=1e-9)
    assert d["signal"] == "acc_z_g" and d["input"] == str(SAMPLES[0])


def test_table_output_single_and_several(run_cli):
    code, out, _ = run_cli("fit", SAMPLES[0], "--mass", 6.6)
    assert code == 0
    for text in ("ωn", "ζ", "k", "N/m", "CRLB", "window", "SNR"):
        assert text in out
    code, out, _ = run_cli("fit", *SAMPLES[:3])
    assert code == 0 and "mean" in out and "95 % CI" in out and out.count("run") >= 3
    assert "k [N/m]" not in out  # no mass, no stiffness


def test_plot_files(run_cli, tmp_path):
    code, _, err = run_cli("fit", SAMPLES[0], "--plot", tmp_path / "f.png")
    assert code == 0 and (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, _, err = run_cli("fit", *SAMPLES[:2], "--plot", tmp_path / "m.png")
    assert code == 0 and (tmp_path / "m-1.png").exists() and (tmp_path / "m-2.png").exists()


def test_sag_reports_static_stiffness_and_warns(run_cli):
    code, out, _ = run_cli("fit", SAMPLES[0], "--mass", 6.6, "--sag", 0.09, "--json")
    d = json.loads(out)
    assert d["stiffness"]["static_N_m"] == pytest.approx(6.6 * 9.80665 / 0.09)
    assert any("tangent stiffness" in w for w in d["warnings"])
    code, out, _ = run_cli("fit", SAMPLES[0], "--mass", 6.6, "--sag", 0.0100, "--json")
    assert not any("tangent stiffness" in w for w in json.loads(out)["warnings"])  # 6473 N/m: within 20 %


def test_start_and_end_override_the_window(run_cli):
    code, out, _ = run_cli("fit", SAMPLES[0], "--start", 1.5, "--end", 4.0, "--json")
    w = json.loads(out)["window"]
    assert code == 0 and w["start_s"] == 1.5 and w["end_s"] == 4.0 and w["automatic"] is False


@pytest.mark.parametrize("method", ["logdec", "hilbert", "ode"])
def test_other_methods_from_the_cli(run_cli, method):
    code, out, err = run_cli("fit", SAMPLES[1], "--method", method, "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["method"] == method and d["params"]["omega_n"]["value"] == pytest.approx(TRUTH.omega_n, rel=0.01)


def test_recording_folder_takes_the_mass_from_run_json(run_cli, tmp_path):
    run = synthetic.free_vibration_imu(seed=9)
    rec = tmp_path / "run1"
    write_csv(rec / "imu.csv", {k: run[k] for k in ("t_s", "device_time_s", "acc_z_g")})
    (rec / "run.json").write_text(json.dumps({"schema": "olident.recording/1", "status": "complete",
                                              "experiment": {"kind": "free-vibration", "load_kg": 6.6}}))
    code, out, err = run_cli("fit", rec, "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["mass_kg"] == 6.6 and abs(d["params"]["k"]["value"] - TRUTH.k_N_m) < 4 * d["params"]["k"]["stderr"]


# -- bad inputs: exit 1, a message that says what and where, never a traceback -------------

def csv(tmp_path, name, t, y, header="t_s,acc_z_g"):
    p = tmp_path / name
    p.write_text(header + "\n" + "\n".join(f"{float(a)!r},{float(b)!r}" for a, b in zip(t, y)) + "\n")
    return p


def bad(run_cli, *args, match):
    code, out, err = run_cli("fit", *args)
    assert code == 1, (code, err)
    assert "Traceback" not in err and "error:" in err
    assert match in err, err
    return err


def test_bad_files(run_cli, tmp_path):
    bad(run_cli, tmp_path / "missing.csv", match="no such file or folder")
    bad(run_cli, SAMPLES[0], "--signal", "acc_q_g", match="no column 'acc_q_g'; the columns are")
    p = tmp_path / "nn.csv"
    p.write_text("t_s,acc_z_g\n" + "".join(f"{i / 100},{'abc' if i == 1 else 1}\n" for i in range(40)))
    bad(run_cli, p, match="non-numeric values (line 3: 'abc')")


def test_duplicated_time_is_refused(run_cli, tmp_path):
    d = synthetic.free_vibration_imu(seed=1)
    t = d["t_s"].copy()
    t[100] = t[99]
    bad(run_cli, csv(tmp_path, "dup.csv", t, d["acc_z_g"]), match="duplicated time stamp")


def test_many_nans_refused_few_dropped(run_cli, tmp_path):
    d = synthetic.free_vibration_imu(seed=1)
    y = d["acc_z_g"].copy()
    y[::10] = np.nan
    bad(run_cli, csv(tmp_path, "nan.csv", d["t_s"], y), match="rows have empty, NaN or infinite cells")
    y = d["acc_z_g"].copy()
    y[[50, 400]] = np.nan
    code, out, err = run_cli("fit", csv(tmp_path, "few.csv", d["t_s"], y), "--json")
    assert code == 0 and any("dropped 2 row(s)" in w for w in json.loads(out)["warnings"])


def test_too_short_for_three_cycles(run_cli, tmp_path):
    d = synthetic.free_vibration_imu(seed=1, duration_s=1.4, release_s=1.0)  # 0.4 s ≈ 2 cycles
    err = bad(run_cli, csv(tmp_path, "short.csv", d["t_s"], d["acc_z_g"]), match="cycles")
    assert "at least 3 are needed" in err or "at least 2 are needed" in err


def test_pure_noise_has_no_oscillation(run_cli, tmp_path):
    rng = np.random.default_rng(0)
    t = np.arange(1000) / 200
    bad(run_cli, csv(tmp_path, "noise.csv", t, 1 + rng.normal(0, 0.01, t.size)), match="no oscillation found")


def test_undamped_sine_gives_omega_n_but_not_zeta(run_cli, tmp_path):
    # No decay within the record: ωn is still measured, ζ and c are reported as not determined
    # with a 95 % upper limit, never as a number the record cannot back.
    rng = np.random.default_rng(1)
    t = np.arange(1200) / 200
    y = np.cos(2 * np.pi * 5 * t) + rng.normal(0, 0.01, t.size)
    code, out, err = run_cli("fit", csv(tmp_path, "sine.csv", t, y), "--json", "--mass", "2")
    assert code == 0, err
    doc = json.loads(out)
    # 6 s of a 5 Hz sine at 37 dB: ωn to a few 1e-5 (6 sd of its stderr is far below 0.1 %)
    assert abs(doc["params"]["omega_n"]["value"] - 2 * np.pi * 5) < 1e-3 * 2 * np.pi * 5
    assert doc["params"]["zeta"]["value"] is None and doc["params"]["zeta"]["determined"] is False
    assert doc["params"]["c"]["value"] is None and doc["params"]["k"]["value"] > 0
    assert 0 < doc["undetermined"]["zeta_upper_95"] < 1e-3
    assert any("ζ and c are not" in w for w in doc["warnings"])


def test_overdamped_record_reports_its_estimate(run_cli, tmp_path):
    # ζ = 2: y = e^(−λ1 t)… with λ1,2 = ωn(ζ ∓ √(ζ²−1)) for ωn = 10 rad/s
    wn, z = 10.0, 2.0
    l1, l2 = wn * (z - np.sqrt(z * z - 1)), wn * (z + np.sqrt(z * z - 1))
    t = np.arange(1200) / 200
    y = (l2 * np.exp(-l1 * t) - l1 * np.exp(-l2 * t)) / (l2 - l1) + np.random.default_rng(2).normal(0, 0.002, t.size)
    err = bad(run_cli, csv(tmp_path, "od.csv", t, y), match="overdamped decay fits")
    zeta = float(err.split("ζ ≈ ")[1].split()[0])
    assert zeta == pytest.approx(2.0, rel=0.1)


def test_one_bad_input_among_good_ones_keeps_the_good(run_cli, tmp_path):
    code, out, err = run_cli("fit", SAMPLES[0], tmp_path / "gone.csv", SAMPLES[1], "--json")
    assert code == 1 and "gone.csv: no such file" in err and "1 of 3 input(s)" in err
    docs = json.loads(out)
    assert [d["kind"] for d in docs] == ["run", "error", "run", "aggregate"]


def test_usage_errors_exit_2(run_cli):
    assert run_cli("fit", SAMPLES[0], "--method", "magic")[0] == 2
    code, _, err = run_cli("fit", SAMPLES[0], "--mass", "-3")
    assert code == 2 and "--mass must be a positive number" in err
    assert run_cli("fit")[0] == 2
    assert run_cli()[0] == 2


def test_help_starts_with_a_copy_paste_example(run_cli):
    code, out, _ = run_cli("fit", "--help")
    assert code == 0
    body = out.split("\n\n", 1)[1]
    first = body.splitlines()[:3]      # the heading, the sample data copied, the first fit
    assert first[0].startswith("examples") and first[1].split("#")[0].strip() == "olident data --copy data"
    assert first[2].strip() == "olident fit data/free-vibration/*.csv --mass 6.6"
    code, out, _ = run_cli("--help")
    assert "olident fit data/free-vibration/*.csv" in out
