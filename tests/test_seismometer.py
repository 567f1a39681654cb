"""Real measurements from outside the project: four pendulum-seismometer free decays (10 Hz, noisy,
heavier damping, messy start). SOURCE.md beside them: fd about 0.11 Hz, ζ roughly 0.05–0.15."""
import json

import pytest

FILES = ["Q1.txt", "Q2_20.txt", "Q3_10.txt", "Q4_5.txt"]


@pytest.mark.parametrize("name", FILES)
def test_seismometer_decays_fit(run_cli, seismometer_dir, name):
    code, out, err = run_cli("fit", seismometer_dir / name, "--json")
    assert code == 0, err
    d = json.loads(out)
    p = d["params"]
    fd = p["omega_d"]["value"] / (2 * 3.141592653589793)
    assert 0.10 < fd < 0.12  # the documented ≈ 0.11 Hz
    assert 0.04 < p["zeta"]["value"] < 0.16  # the documented 0.05–0.15, with a little slack
    # the recordings begin with a hand excitation that is over by about 4.5 s in all four (see the
    # plots of the raw records): the window must start after it
    assert d["window"]["start_s"] >= 4.5
    assert d["signal"] == "Voltage ( V )" and d["unit"] == "V"
    assert 10 < d["snr_db"] < 30  # documented initial SNR about 14–21 dB
    # the two-line header is found and said
    assert any("preamble" in w for w in d["warnings"])


def test_seismometer_stderr_is_honest_about_coloured_noise(run_cli, seismometer_dir):
    # Q2_20's residuals are far from white near the decay frequency: its standard errors must be
    # wider than the white-noise bound, and the output must say so.
    code, out, _ = run_cli("fit", seismometer_dir / "Q2_20.txt", "--json")
    d = json.loads(out)
    assert d["params"]["omega_n"]["stderr"] > 1.5 * d["crlb"]["omega_n"]
    assert any("coloured" in w for w in d["warnings"])


def test_all_four_as_repeated_runs(run_cli, seismometer_dir):
    code, out, err = run_cli("fit", *(seismometer_dir / f for f in FILES))
    assert code == 0, err
    assert "mean" in out and "95 % CI" in out
