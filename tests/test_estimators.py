"""Estimators recover known parameters; nls reaches the Cramér–Rao bound (small seeded Monte Carlo).

The large Monte Carlo lives in benchmarks/fit_accuracy.py; here n runs are enough to catch an
estimator that is off its bound by more than the tolerance, whose derivation is stated each time.
"""
import numpy as np
import pytest

from olident.sim import synthetic
from olident.identify import IdentificationError, decay, identify

TRUTH = synthetic.Truth(**{"mass_kg": 6.6, "k_N_m": 6468.0, "c_Ns_m": 12.54})


def imu(snr_db, seed, fs=200.0, **kw):
    amp = synthetic.acc_amplitude_g(TRUTH, 0.003)
    return synthetic.free_vibration_imu(noise_g=synthetic.noise_for_snr(amp, snr_db), fs_hz=fs, seed=seed, **kw)


def bound_at(d, r, sigma):
    w = r.window
    sel = (d["t_s"] >= w.start_s) & (d["t_s"] <= w.end_s)
    return decay.crlb(d["t_s"][sel] - w.start_s, r.theta, sigma)


@pytest.mark.parametrize("snr_db", [10.0, 25.0])
def test_nls_spread_is_at_the_cramer_rao_bound(snr_db):
    n = 80
    amp = synthetic.acc_amplitude_g(TRUTH, 0.003)
    sigma = synthetic.noise_for_snr(amp, snr_db)
    wn, z, bw, bz = [], [], [], []
    for s in range(n):
        d = imu(snr_db, 1000 + s)
        r = identify(d["t_s"], d["acc_z_g"], diagnostics=False)
        b = bound_at(d, r, sigma)
        wn.append(r.value("omega_n"))
        z.append(r.value("zeta"))
        bw.append(b["omega_n"])
        bz.append(b["zeta"])
    for est, b, truth in ((np.array(wn), bw, TRUTH.omega_n), (np.array(z), bz, TRUTH.zeta)):
        rms_bound = np.sqrt(np.mean(np.square(b)))
        ratio = est.std(ddof=1) / rms_bound
        # The sample sd of n=80 efficient estimates scatters by 1/√(2n) ≈ 8 % around the bound:
        # 1.3 is 3.8 of those above 1, and 0.75 is 3 below (an over-tight "bound" would show there).
        assert 0.75 < ratio < 1.3, ratio
        # unbiased: the mean lies within 3.5 standard errors of the truth
        assert abs(est.mean() - truth) < 3.5 * est.std(ddof=1) / np.sqrt(n)


def test_nls_stderr_covers_the_truth():
    hits = 0
    n = 60
    for s in range(n):
        d = imu(20.0, 2000 + s)
        r = identify(d["t_s"], d["acc_z_g"], mass_kg=TRUTH.mass_kg, diagnostics=False)
        hits += abs(r.value("k") - TRUTH.k_N_m) <= 1.96 * r.params["k"].stderr
    # 95 % nominal; with n = 60 the count is Binomial(60, 0.95): ≥ 52 holds with probability > 0.99
    assert hits >= 52, hits


@pytest.mark.parametrize("method", ["nls", "ode"])
def test_least_squares_methods_recover_k_and_c(method):
    d = imu(30.0, 7)
    r = identify(d["t_s"], d["acc_z_g"], mass_kg=6.6, method=method, diagnostics=False)
    # each within 4 of its own standard errors of the simulator's truth (a 6e-5 two-sided chance)
    assert abs(r.value("k") - TRUTH.k_N_m) < 4 * r.params["k"].stderr
    assert abs(r.value("c") - TRUTH.c_Ns_m) < 4 * r.params["c"].stderr
    assert abs(r.value("omega_n") - TRUTH.omega_n) < 4 * r.crlb["omega_n"]


def test_ode_route_lands_on_the_nls_optimum():
    # The ODE solution is the same curve family, so its least-squares optimum is the same point;
    # they differ only by the ODE solver's tolerance (rtol 1e-9) and the optimiser's stopping rule.
    d = imu(25.0, 11)
    a = identify(d["t_s"], d["acc_z_g"], method="nls", diagnostics=False)
    b = identify(d["t_s"], d["acc_z_g"], method="ode", diagnostics=False)
    assert abs(a.value("omega_n") - b.value("omega_n")) < 0.01 * a.params["omega_n"].stderr
    assert abs(a.value("zeta") - b.value("zeta")) < 0.01 * a.params["zeta"].stderr
    assert b.extra["K1_per_s"] == pytest.approx(2 * b.value("alpha"), rel=1e-12)


@pytest.mark.parametrize("method", ["logdec", "hilbert"])
def test_hand_methods_are_close_at_high_snr(method):
    # At 40 dB the hand methods are biased by the peak picking and the transform's edges, but
    # the frequency is right to 0.5 % and the damping ratio to 15 % (measured: see the benchmark).
    d = imu(40.0, 3)
    r = identify(d["t_s"], d["acc_z_g"], method=method, diagnostics=False)
    assert r.value("omega_n") == pytest.approx(TRUTH.omega_n, rel=5e-3)
    assert r.value("zeta") == pytest.approx(TRUTH.zeta, rel=0.15)


def test_bare_decay_with_offset_and_phase():
    t, y, sd = synthetic.decay(f_hz=2.0, zeta=0.05, snr_db=30, offset=3.0, phase=1.0, fs_hz=100, duration_s=10)
    r = identify(t, y, diagnostics=False)
    wd = 2 * np.pi * 2.0
    assert abs(r.value("omega_d") - wd) < 4 * r.crlb["omega_d"]
    assert abs(r.value("zeta") - 0.05) < 4 * r.crlb["zeta"]
    # the offset is nearly orthogonal to a decaying cosine: its sd is about σ/√N
    assert r.theta[-1] == pytest.approx(3.0, abs=5 * sd / np.sqrt(t.size))


def test_two_modes_recovers_a_weak_second_mode():
    d = synthetic.free_vibration_imu(seed=3, second_mode=(13.0, 0.01, 0.02))
    one = identify(d["t_s"], d["acc_z_g"], unit="g")
    assert one.second_mode is not None and one.second_mode["f_hz"] == pytest.approx(13.0, abs=0.2)
    assert any("modes=2" in w for w in one.warnings)
    two = identify(d["t_s"], d["acc_z_g"], unit="g", modes=2)
    f2 = two.params["f_n_2"]
    assert abs(f2.value - 13.0 / np.sqrt(1 - 0.01 ** 2)) < 4 * f2.stderr
    assert abs(two.params["zeta_2"].value - 0.01) < 4 * two.params["zeta_2"].stderr
    # the main mode does not suffer from fitting the second (same truth, same window)
    assert abs(two.value("omega_n") - TRUTH.omega_n) < 4 * two.params["omega_n"].stderr


def test_two_modes_refuses_when_there_is_none():
    d = imu(30.0, 5)
    with pytest.raises(IdentificationError, match="no second line"):
        identify(d["t_s"], d["acc_z_g"], modes=2, diagnostics=False)


def test_clean_runs_rarely_raise_a_second_mode_false_alarm():
    # the detector's false-alarm probability is 1e-3 per record; 30 clean records should give
    # none (a chance of 3 %), certainly not more than one
    alarms = sum(identify(*(lambda d: (d["t_s"], d["acc_z_g"]))(imu(28.0, 300 + s))).second_mode is not None
                 for s in range(30))
    assert alarms <= 1


def test_laser_displacement_with_its_release_step():
    # A laser under the line reads a constant while the weight hangs, then the decay about the new
    # equilibrium: a step at release, in mm, at 100 Hz with 0.01 mm resolution.
    rng = np.random.default_rng(0)
    t = np.arange(0, 6, 0.01)
    x = np.full(t.size, -3.0)
    after = t >= 1.2
    x[after] = synthetic.sdof_free(t[after] - 1.2, TRUTH, -3.0)[0]
    y = np.round((104 + x + rng.normal(0, 0.05, t.size)) / 0.01) * 0.01
    r = identify(t, y, mass_kg=6.6, unit="mm")
    assert abs(r.window.release_s - 1.2) < 0.02  # two samples
    assert abs(r.value("k") - TRUTH.k_N_m) < 4 * r.params["k"].stderr
    assert abs(r.value("c") - TRUTH.c_Ns_m) < 4 * r.params["c"].stderr


def test_logdec_is_not_biased_by_its_small_late_peaks():
    # e^(−t)·cos(30 t) at 200 Hz, noise sd 1e-3 (60 dB at the start, down to the noise by 7 s): the
    # late peaks once read high and gave α = 0.934. Now within 4 standard errors of 1 (a 4-sigma
    # miss has probability 6e-5), and within 1 % whatever the error bar says
    from olident import fit
    rng = np.random.default_rng(1)
    t = np.arange(0, 6, 1 / 200)
    y = np.exp(-t) * np.cos(30 * t) + rng.normal(0, 1e-3, t.size)
    a = fit((t, y), method="logdec", start_s=0.0, diagnostics=False).params["alpha"]
    assert abs(a.value - 1.0) < max(4 * a.stderr, 0.01), (a.value, a.stderr)


def test_logdec_on_the_bundled_runs_brackets_the_simulated_damping():
    # the five bundled runs were simulated at c = 12.54 N·s/m (6.6 kg); their 95 % interval must
    # hold it (the unweighted fit once gave 9.42–10.76)
    from olident import fit_many
    from .conftest import SAMPLES
    fs = fit_many([str(p) for p in SAMPLES], mass_kg=6.6, method="logdec")
    lo, hi = fs.aggregate["c"]["ci95"]
    assert lo <= 12.54 <= hi, (lo, hi)
