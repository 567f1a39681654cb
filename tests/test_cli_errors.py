"""Mistakes a user makes on the command line and in the API end in one clear message, never a traceback."""
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

import olident
from olident.protocols import witmotion as wm
from .conftest import ROOT, SAMPLES


@pytest.mark.parametrize("args,code,words", [
    (["fit", SAMPLES[0], "--plot", "fit.txt"], 2, "a figure is written as one of"),
    (["simulate", "--duration", "1e9"], 2, "--duration must be at most"),
    (["simulate", "--node", "9"], 2, "--node 9 must be inside the motion"),
    # a line the model cannot simulate: it used to end in numpy's "Maximum allowed size exceeded"
    (["simulate", "--mass", "1e300"], 2, "natural period of 7.81e+148 s, outside what the model simulates"),
    (["simulate", "--mass", "1e-6"], 2, "does not oscillate"),
    (["record", "--rig", "sim", "--duration", "1e308", "--out", "r"], 2, "--duration must be at most 31622400 s"),
])
def test_bad_options_are_usage_errors(run_cli, tmp_path, monkeypatch, args, code, words):
    monkeypatch.chdir(tmp_path)
    got, _, err = run_cli(*args)
    assert got == code and words in err and "Traceback" not in err


def test_paths_of_the_wrong_kind(run_cli, tmp_path):
    folder, file = tmp_path / "d", tmp_path / "f.json"
    folder.mkdir()
    file.write_text("{}")
    for args, words in ((["simulate", "--config", folder], "a folder, not a config file"),
                        (["simulate", "--strategy", "original", "--out", file], "exists and is not a folder"),
                        (["analyze", ROOT / "data" / "trajectory" / "original-1", "--out", file], "is not a folder"),
                        (["report", SAMPLES[0], "--out", folder], "is a folder")):
        code, _, err = run_cli(*args)
        assert code == 1 and words in err and "Traceback" not in err, (args, err)


def test_config_typos_and_bad_values_name_the_file_not_a_flag(run_cli, tmp_path):
    typo = tmp_path / "typo.toml"
    typo.write_text("[line]\nk = 5000\n")      # k_N_m meant: running on the default k would be silent
    code, _, err = run_cli("simulate", "--config", typo)
    assert code == 1 and "unknown key(s) in [line]: 'k'" in err
    bad = tmp_path / "bad.toml"
    bad.write_text('[plan]\nduration_s = "abc"\n')
    code, _, err = run_cli("simulate", "--config", bad)
    assert code == 1 and "[plan] duration_s = 'abc'" in err and "--duration" not in err


def test_a_nonsense_load_in_run_json_is_refused_not_fitted(tmp_path):
    rec = tmp_path / "rec"
    shutil.copytree(ROOT / "data" / "trajectory" / "original-1", rec)   # any Recording with an IMU stream
    run = json.loads((rec / "run.json").read_text())
    run["experiment"] = {"kind": "free-vibration", "load_kg": -6.6}
    (rec / "run.json").write_text(json.dumps(run))
    with pytest.raises(olident.errors.InputError, match=r"experiment\.load_kg: -6\.6 is not allowed"):
        olident.fit(rec)


def test_api_type_mistakes_are_olident_errors():
    for call in (lambda: olident.read(42), lambda: olident.fit((["a"] * 30, ["b"] * 30)),
                 lambda: olident.fit(str(SAMPLES[0]), time=1.5), lambda: olident.fit_many([]),
                 lambda: olident.fit(str(SAMPLES[0]), mass_kg=True)):
        with pytest.raises(olident.OlidentError):
            call()
    one = olident.fit_many(str(SAMPLES[0]))          # a single path is one record, not its characters
    assert len(one.runs) == 1 and not one.errors


def test_fitset_summary_holds_every_run_and_refusal(tmp_path):
    fs = olident.fit_many([str(SAMPLES[0]), str(tmp_path / "gone.csv"), str(SAMPLES[1])], mass_kg=6.6)
    s = fs.summary()
    assert s["kind"] == "aggregate" and len(s["runs"]) == 2 and s["errors"][0]["input"].endswith("gone.csv")
    json.dumps(s, allow_nan=False)
    assert "gone.csv" in fs.report() and "gone.csv" not in fs.report(errors=False)


def test_decode_unwraps_a_capture_across_midnight(tmp_path):
    # 23:59:58.000 … 00:00:02.000 at 10 Hz: the device clock steps back a day once, the times must not
    frames = b""
    for i in range(41):
        ms = (23 * 3600 + 59 * 60 + 58) * 1000 + 100 * i
        ms %= 86400 * 1000
        clock = (26, 1, 1, ms // 3600000, ms // 60000 % 60, ms // 1000 % 60, ms % 1000)
        frames += wm.encode_wifi_frame("WT5500001234", clock, (0, 0, 1), (0, 0, 0), (0, 0, 0), 25.0,
                                       (0, 0, 0), 3.9, -40, 1)
    raw = tmp_path / "cap.bin"
    raw.write_bytes(frames)
    from olident.acquisition.decode import decode_capture
    cols, n = decode_capture(raw, "wt901wifi")
    assert n["samples"] == 41
    assert np.allclose(np.diff(cols["t_s"]), 0.1, atol=1e-6) and cols["t_s"][-1] == pytest.approx(4.0)


def test_a_terminal_without_unicode_gets_escapes_not_a_crash():
    env = dict(os.environ, PYTHONIOENCODING="latin-1")
    p = subprocess.run([sys.executable, "-m", "olident", "fit", str(SAMPLES[0]), "--mass", "6.6"],
                       capture_output=True, env=env, cwd=ROOT, timeout=120)
    assert p.returncode == 0 and b"Traceback" not in p.stderr and b"\\u03c9n" in p.stdout   # ωn escaped
