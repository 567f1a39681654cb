"""Release detection, fit window and clipped samples."""
import numpy as np
import pytest

from olident.sim import synthetic
from olident.identify import identify, window

TRUTH = synthetic.Truth(6.6, 6468.0, 12.54)
PERIOD = 2 * np.pi / TRUTH.omega_d


@pytest.mark.parametrize("snr_db", [5.0, 30.0])
def test_release_found_within_half_a_period_even_at_low_snr(snr_db):
    amp = synthetic.acc_amplitude_g(TRUTH, 0.003)
    errs = []
    for s in range(20):
        release = 0.7 + 0.03 * s
        d = synthetic.free_vibration_imu(noise_g=synthetic.noise_for_snr(amp, snr_db), release_s=release, seed=s)
        o = window.find_onset(d["t_s"], d["acc_z_g"])
        errs.append(o.release_s - release)
        # the fit never starts before the release, nor more than two periods after it
        assert release <= o.start_s < release + 2 * PERIOD + 1e-9
    assert np.max(np.abs(errs)) < 0.5 * PERIOD


def test_largest_step_is_not_the_release():
    # A spike (a bump of the rig) before the release is the largest sample difference in the
    # record; the energy-based detector must not take it for the release.
    d = synthetic.free_vibration_imu(seed=4, release_s=1.5)
    y = d["acc_z_g"].copy()
    i = np.searchsorted(d["t_s"], 0.5)
    y[i] += 2.0
    o = window.find_onset(d["t_s"], y)
    assert abs(o.release_s - 1.5) < 0.5 * PERIOD


def test_window_skips_the_release_transient():
    d = synthetic.free_vibration_imu(seed=2, release_s=1.0, transient_g=0.4, transient_tau_s=0.06)
    o = window.find_onset(d["t_s"], d["acc_z_g"])
    # the 38 Hz burst decays as e^(−t/0.06 s): at 0.15 s after release it is down to 0.4·e^(−2.5) = 0.033 g,
    # comparable to the noise; the start must be past that
    assert o.start_s >= 1.0 + 0.15


def test_window_ends_near_the_noise_floor():
    d = synthetic.free_vibration_imu(seed=1, duration_s=12.0)
    r = identify(d["t_s"], d["acc_z_g"], diagnostics=False)
    amp, alpha = float(np.hypot(*r.theta[:2])), r.value("alpha")
    envelope_at_end = amp * np.exp(-alpha * (r.window.end_s - r.window.start_s))
    # the end is where the envelope meets the noise sd (within the noise sd's own spread)
    assert envelope_at_end == pytest.approx(r.noise_sd, rel=0.1)
    assert r.window.end_s < 11.0  # and not the end of the record


def test_clipped_mask_finds_rails_and_only_rails():
    t = np.linspace(0, 4, 800)
    y = np.exp(-0.5 * t) * np.cos(2 * np.pi * 3 * t)
    assert not window.clipped_mask(y).any()
    yc = np.clip(y, -0.6, 0.6)
    m = window.clipped_mask(yc)
    assert m.sum() == int(np.sum(np.abs(y) >= 0.6))


def test_saturated_record_is_fitted_without_its_clipped_samples():
    d = synthetic.free_vibration_imu(seed=5, x0_m=0.005)
    y = np.clip(d["acc_z_g"], None, 1.35)  # the first peaks hit a rail
    r = identify(d["t_s"], y, unit="g", mass_kg=6.6, diagnostics=False)
    assert any("rails" in w for w in r.warnings)
    assert abs(r.value("k") - TRUTH.k_N_m) < 4 * r.params["k"].stderr


def test_a_quantised_crest_that_ties_three_samples_is_not_a_rail():
    # a laser at 1 mm steps, a 12 mm decay at 100 Hz, 1.5 Hz: the first crest's top three samples
    # quantise to one value (the rule said "saturated" and dropped a real crest); one crest is no rail
    t = np.arange(600) / 100.0
    y = np.round(12.0 * np.exp(-0.3 * t) * np.cos(2 * np.pi * 1.5 * t)) * 1.0
    top = np.abs(y - y.max()) < 1e-12
    assert top.sum() >= 3 and np.any(top[1:] & top[:-1])       # the old rule's pattern
    assert not window.clipped_mask(y).any()
    # the first trough ties more (six samples at -11): one trough is no rail either; clipped at two
    # crests or more, it is one
    yc = np.clip(y, None, 8.0)
    assert window.clipped_mask(yc).sum() == int(np.sum(yc == 8.0)) > 0
