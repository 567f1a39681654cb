"""The checks around the estimate: amplitude dependence, start sweep, aggregate over runs."""
import numpy as np
import pytest

from olident.sim import synthetic
from olident.identify import aggregate, identify


def test_quadratic_damping_is_flagged_as_amplitude_dependent():
    t, y = synthetic.nonlinear_decay(quad=0.1, noise_sd=0.002)
    r = identify(t, y)
    a = r.amplitude_dependence
    assert a["significant"] and a["zeta_trend_per_decade"]["value"] > 0  # more damping at large amplitude
    assert any("not linear" in w and "stands for amplitudes" in w for w in r.warnings)


def test_hardening_spring_is_flagged_through_omega_n():
    t, y = synthetic.nonlinear_decay(cubic=300.0, noise_sd=0.002)
    r = identify(t, y)
    assert r.amplitude_dependence["omega_n_trend_per_decade"]["value"] > 0
    assert any("ωn" in w and "not linear" in w for w in r.warnings)


def test_linear_decay_is_not_flagged():
    flagged = 0
    for s in range(10):
        t, y = synthetic.nonlinear_decay(noise_sd=0.01, seed=s)
        r = identify(t, y)
        flagged += r.amplitude_dependence["significant"]
        assert r.start_sweep["stable"]
    # a 3-sd trend test on two quantities: false alarms ≈ 0.5 % per record; 10 records give ≤ 1
    assert flagged <= 1


def test_start_sweep_catches_an_unskipped_transient():
    d = synthetic.free_vibration_imu(seed=1, transient_g=0.6, transient_tau_s=0.15, transient_hz=9.0)
    # forcing the start onto the release keeps a slow 9 Hz transient inside the window
    r = identify(d["t_s"], d["acc_z_g"], start_s=1.0)
    assert not r.start_sweep["stable"]
    assert any("move with the window start" in w for w in r.warnings)


@pytest.mark.parametrize("cubic", [8.0, 30.0])
def test_a_window_dependent_estimate_gets_a_systematic_term_that_covers_it(cubic):
    """A hardening spring shifting ωn by 0.07 % and 0.3 % between the release's amplitude and rest:
    the statistical stderr alone leaves the small-amplitude ωn 15 of them away; with the start
    sweep's systematic term (in quadrature, both in the JSON) the automatic estimate and each later
    window's lie within 2 total stderr of it (measured: 1.3 and ≤ 0.7)."""
    wn = 31.3
    t, y = synthetic.nonlinear_decay(omega_n=wn, zeta=0.01, cubic=cubic, x0=1.0, noise_sd=0.01, duration_s=20)
    r = identify(t, y)
    p = r.params["omega_n"]
    assert p.stderr_systematic is not None and p.stderr_systematic > p.stderr_statistical
    assert p.stderr == pytest.approx(np.hypot(p.stderr_statistical, p.stderr_systematic))
    assert abs(p.value - wn) > 5 * p.stderr_statistical       # the statistical error bar alone fails
    assert abs(p.value - wn) < 2 * p.stderr
    for k in (5, 10, 20):
        later = identify(t, y, start_s=r.window.start_s + k * 2 * np.pi / wn).params["omega_n"]
        assert abs(later.value - wn) < 2 * p.stderr
    d = r.to_dict()["params"]["omega_n"]
    assert d["stderr_systematic"] == pytest.approx(p.stderr_systematic)
    assert d["stderr_statistical"] == pytest.approx(p.stderr_statistical)


def test_a_linear_decay_gets_no_systematic_term():
    for seed in range(3):
        t, y = synthetic.nonlinear_decay(omega_n=31.3, zeta=0.01, x0=1.0, noise_sd=0.01, duration_s=20, seed=seed)
        p = identify(t, y).params["omega_n"]
        assert p.stderr_systematic is None and "stderr_systematic" not in p.to_dict()


def test_aggregate_interval_is_students_t_and_adds_the_mass_term():
    runs = [identify(*(lambda d: (d["t_s"], d["acc_z_g"]))(synthetic.free_vibration_imu(seed=s)),
                     mass_kg=6.6, diagnostics=False) for s in range(4)]
    agg = aggregate(runs, mass_kg=6.6, mass_sd_kg=0.066)
    wn = np.array([r.value("omega_n") for r in runs])
    half = 3.182446305284263 * wn.std(ddof=1) / 2  # t(0.975, 3) · sd / √4
    assert agg["omega_n"]["ci95"] == pytest.approx([wn.mean() - half, wn.mean() + half], rel=1e-12)
    k = np.array([r.value("k") for r in runs])
    half_k = np.hypot(3.182446305284263 * k.std(ddof=1) / 2, 1.96 * k.mean() * 0.01)
    assert agg["k"]["ci95"][1] - agg["k"]["value"] == pytest.approx(half_k, rel=1e-12)
    assert agg["k"]["n"] == 4 and agg["k"]["unit"] == "N/m"


def test_single_run_aggregate_falls_back_to_its_own_stderr():
    d = synthetic.free_vibration_imu(seed=2)
    r = identify(d["t_s"], d["acc_z_g"], diagnostics=False)
    agg = aggregate([r])
    se = r.params["zeta"].stderr
    assert agg["zeta"]["ci95"] == pytest.approx([r.value("zeta") - 1.96 * se, r.value("zeta") + 1.96 * se])
