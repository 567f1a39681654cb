"""The DAQ-record generator (olident.sim.synthetic.daq_record): exact dynamics and each imperfection.

Every reference here takes a route independent of the generator's closed forms: a ZOH-discretised
state-space simulation (scipy.signal.cont2discrete + lfilter), Duhamel integrals by quadrature,
finite differences, or projections of the residual. All records are seeded.
"""
from __future__ import annotations

from dataclasses import asdict

import numpy as np
import pytest
from scipy import signal
from scipy.integrate import quad

from olident.identify.decay import model
from olident.sim.synthetic import DAQ_CONDITIONS, DAQ_LONG, DaqConditions, daq_record, noise_for_snr


def _sdof(truth):
    """m = 1, c = 2ζωn, k = ωn² as used by the generator."""
    return 2 * truth.alpha, truth.omega_n ** 2


# --- the dynamics -------------------------------------------------------------------------------

@pytest.mark.parametrize("zeta", [5e-4, 0.003, 0.03, 0.3, 0.7])
def test_step_release_matches_closed_form_and_zoh_simulation(zeta):
    fs, lead = 1000.0, 0.5
    rec = daq_record(fs_hz=fs, duration_s=5.0, f_hz=5.0, zeta=zeta, lead_s=lead, snr_db=None)
    tr = rec.truth
    a, wd, wn = tr.alpha, tr.omega_d, tr.omega_n
    assert rec.free_s == rec.release_s == lead
    # the envelope of x0(cos + α/ωd sin) is x0·ωn/ωd, so unit envelope means x0 = ωd/ωn
    x0 = rec.amplitude * wd / wn
    tau = rec.t - lead
    after = tau >= 0
    ref = np.where(after, x0 * np.exp(-a * tau) * (np.cos(wd * tau) + a / wd * np.sin(wd * tau)), x0)
    # 1e-9 of the amplitude: both are exact, the difference is float rounding (~1e-14)
    np.testing.assert_allclose(rec.y, ref, rtol=0, atol=1e-9 * rec.amplitude)
    # independent route: the static load k·x0 held, removed at the sample t = lead (ZOH is exact for a
    # force that only changes on a sample); by linearity x = x0 + response to −k·x0 from rest
    c, k = _sdof(tr)
    A = np.array([[0.0, 1.0], [-k, -c]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[1.0, 0.0]])
    Ad, Bd, Cd, Dd, _ = signal.cont2discrete((A, B, C, np.zeros((1, 1))), 1 / fs, method="zoh")
    num, den = signal.ss2tf(Ad, Bd, Cd, Dd)
    u = np.where(after, -k * x0, 0.0)
    x = x0 + signal.lfilter(num[0], den, u)
    # 1e-9 relative: the recursion over 5000 steps accumulates ~1e-13
    np.testing.assert_allclose(rec.y, x, rtol=0, atol=1e-9 * rec.amplitude)


def _duhamel(truth, release, T, t_rel):
    """x and ẋ of the unit-load test (m = 1) at t_rel ≥ 0 by quadrature of the impulse response."""
    a, wd = truth.alpha, truth.omega_d
    c, k = _sdof(truth)
    h = lambda s: np.exp(-a * s) * np.sin(wd * s) / wd                         # noqa: E731
    dh = lambda s: np.exp(-a * s) * (np.cos(wd * s) - a / wd * np.sin(wd * s))  # noqa: E731
    if release == "ramp":  # from the static sag x = 1 under F0 = k; ΔF = −k·min(s/T, 1)
        dF = lambda s: -k * min(s / T, 1.0)                                     # noqa: E731
        x0, top = 1.0, t_rel
    else:                  # tap: F = k·sin(πs/T) on [0, T] from rest at 0
        dF = lambda s: k * np.sin(np.pi * s / T)                                # noqa: E731
        x0, top = 0.0, min(t_rel, T)
    if top <= 0:  # before the excitation: at rest
        return x0, 0.0
    pts = [T] if 0 < T < top else None
    opts = dict(points=pts, limit=400, epsabs=1e-12, epsrel=1e-11)
    x = x0 + quad(lambda s: h(t_rel - s) * dF(s), 0.0, top, **opts)[0]
    v = quad(lambda s: dh(t_rel - s) * dF(s), 0.0, top, **opts)[0]
    return x, v


@pytest.mark.parametrize("release", ["ramp", "tap"])
def test_ramp_and_tap_follow_duhamel_and_theta_after_the_excitation(release):
    rec = daq_record(fs_hz=1000.0, duration_s=4.0, f_hz=5.0, zeta=0.03, lead_s=0.5, release=release,
                     snr_db=None, amplitude=2.0, offset=0.3)
    tr = rec.truth
    T = rec.free_s - rec.release_s
    assert T == pytest.approx(0.25 / 5.0 if release == "ramp" else 0.1 / 5.0)
    # the envelope from the Duhamel state at the end of the excitation → the scale of the unit test
    xT, vT = _duhamel(tr, release, T, T)
    scale = rec.amplitude / np.hypot(xT, (vT + tr.alpha * xT) / tr.omega_d)
    # samples across the excitation and a few cycles of the free decay
    idx = np.r_[np.arange(495, 580, 3), np.arange(580, 1500, 37)]
    ref = np.array([rec.theta[-1] + scale * _duhamel(tr, release, T, rec.t[i] - rec.release_s)[0] for i in idx])
    # 1e-8 of A: quadrature to ~1e-13, the closed forms to rounding
    np.testing.assert_allclose(rec.y[idx], ref, rtol=0, atol=1e-8 * rec.amplitude)
    # for t ≥ free_s the record is olident's decay model at θ, θ's envelope is the amplitude
    tau = rec.t - rec.free_s
    after = tau >= 0
    np.testing.assert_allclose(rec.y[after], model(tau[after], rec.theta), rtol=0, atol=1e-8 * rec.amplitude)
    assert np.hypot(*rec.theta[:2]) == pytest.approx(rec.amplitude, rel=1e-12)
    np.testing.assert_allclose(rec.theta[2:4], [tr.alpha, tr.omega_d], rtol=1e-15)
    # before the excitation the line is at rest: at its static sag (ramp) or at 0 (tap)
    before = rec.t < rec.release_s
    expected = rec.theta[-1] + (scale if release == "ramp" else 0.0)
    np.testing.assert_allclose(rec.y[before], expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("release", ["step", "ramp", "tap"])
def test_acceleration_is_the_second_derivative_of_displacement(release):
    fs = 50000.0
    kw = dict(fs_hz=fs, duration_s=1.5, f_hz=5.0, zeta=0.05, lead_s=0.5, release=release, snr_db=None)
    disp = daq_record(**kw, amplitude=1.0)
    wn = disp.truth.omega_n
    acc = daq_record(**kw, quantity="acceleration", amplitude=wn ** 2)  # same motion: envelope ×ωn²
    x, y = disp.y, acc.y
    d2 = (x[2:] - 2 * x[1:-1] + x[:-2]) * fs ** 2
    keep = np.ones(d2.size, bool)
    for edge in (disp.release_s, disp.free_s):  # ẍ jumps (step) or kinks there: skip ±2 samples
        i = int(round(edge * fs)) - 1
        keep[max(i - 2, 0):i + 3] = False
    # central difference error ≈ (Ω/fs)²/12·|ẍ| for the fastest content Ω: ωn in the decay (4e-8 of
    # ωn²), π/tap_s = 5ωn with |ẍ| ≈ 2ωn² during the tap (2e-6); rounding ≈ 4ε·fs²·x ≈ 2e-9 of ωn²
    # → 1e-5 of ωn² (a wrong factor, sign or missing force term is off by ≥ 1e-2)
    np.testing.assert_allclose(y[1:-1][keep], d2[keep], rtol=0, atol=1e-5 * wn ** 2)
    # second route: the acceleration θ is the displacement θ times s² (s = −α + iωd): −(c ẋ + k x)/m
    s = complex(-disp.truth.alpha, disp.truth.omega_d)
    za = (disp.theta[0] - 1j * disp.theta[1]) * s ** 2
    np.testing.assert_allclose(acc.theta[:2], [za.real, -za.imag], rtol=0, atol=1e-10 * wn ** 2)
    if release == "step":  # at rest before, then a jump to −ωn²·x0 at the release
        i = int(round(disp.release_s * fs))
        assert np.all(y[:i] == 0.0)
        assert y[i] == pytest.approx(-wn ** 2 * x[i], rel=1e-12)


def test_negative_lead_starts_mid_decay_and_theta_still_describes_it():
    rec = daq_record(lead_s=-2.0, zeta=0.02, snr_db=None)
    assert rec.release_s == rec.free_s == -2.0 and rec.t[0] == 0.0
    tau = rec.t - rec.free_s
    np.testing.assert_allclose(rec.y, model(tau, rec.theta), rtol=0, atol=1e-9)  # exact up to rounding
    # 2 s into the decay the envelope is down to e^(−2α); a record starting at the release would not be
    assert np.max(np.abs(rec.y)) <= rec.amplitude * np.exp(-2.0 * rec.truth.alpha) * (1 + 1e-9)
    # a ramp begun before the record: the record starts mid-ramp, the free decay inside it
    rec = daq_record(lead_s=-0.02, release="ramp", snr_db=None)
    assert rec.release_s < 0 < rec.free_s
    tau = rec.t - rec.free_s
    after = tau >= 0
    np.testing.assert_allclose(rec.y[after], model(tau[after], rec.theta), rtol=0, atol=1e-9)
    assert np.max(np.abs(rec.y[~after] - model(tau[~after], rec.theta))) > 1e-3  # forced, not free, before


# --- the imperfections ----------------------------------------------------------------------------

def test_noise_sd_matches_snr():
    rec = daq_record(fs_hz=1000.0, duration_s=100.0, snr_db=30.0, amplitude=3.0, seed=4)
    assert rec.t.size == 100_000
    assert rec.noise_sd == pytest.approx(noise_for_snr(3.0, 30.0), rel=1e-15)
    # 3 %: the sd of a sample sd over 1e5 samples is 0.22 %, so this fails only on a wrong σ
    assert np.std(rec.y - rec.clean) == pytest.approx(rec.noise_sd, rel=0.03)


def test_hum_rms_per_harmonic_by_projection():
    rec = daq_record(fs_hz=1000.0, duration_s=100.0, snr_db=30.0, hum_hz=50.0, hum_rel=2.0,
                     hum_harmonics=(1.0, 0.5, 0.25), seed=5)
    r = rec.y - rec.clean
    sd = rec.noise_sd
    assert [f for f, _ in rec.hum] == [50.0, 100.0, 150.0]
    for (f, rms), h in zip(rec.hum, (1.0, 0.5, 0.25)):
        assert rms == pytest.approx(h * 2.0 * sd, rel=1e-12)
        z = 2 / r.size * np.sum(r * np.exp(-2j * np.pi * f * rec.t))  # whole cycles: orthogonal
        # 3 %: noise leaks σ·√(2/N) ≈ 0.005σ into the amplitude, ≤ 0.7 % of the smallest (0.7σ)
        assert abs(z) / np.sqrt(2) == pytest.approx(rms, rel=0.03)
    # the hum has its own random stream: without it the noise is the same, so the difference is the
    # hum alone, and its projections give each harmonic's RMS exactly (whole cycles; 1e-9: rounding)
    quiet = daq_record(fs_hz=1000.0, duration_s=100.0, snr_db=30.0, seed=5)
    hum = r - (quiet.y - quiet.clean)
    fit = np.zeros_like(hum)
    for f, rms in rec.hum:
        z = 2 / hum.size * np.sum(hum * np.exp(-2j * np.pi * f * rec.t))
        assert abs(z) / np.sqrt(2) == pytest.approx(rms, rel=1e-9)
        fit += np.real(z * np.exp(2j * np.pi * f * rec.t))
    np.testing.assert_allclose(hum, fit, rtol=0, atol=1e-9 * sd)  # nothing but those harmonics
    # harmonics at or above Nyquist are left out: 60 Hz on 200 Hz keeps only 60
    rec = daq_record(fs_hz=200.0, duration_s=5.0, hum_hz=60.0, hum_harmonics=(1.0, 1.0, 1.0))
    assert [f for f, _ in rec.hum] == [60.0]


@pytest.mark.parametrize("kind, mid", [("exp", (1 - np.exp(-1.5)) / (1 - np.exp(-3.0))),
                                       ("linear", 0.5), ("quadratic", 0.25)])
def test_drift_total_change_and_shape(kind, mid):
    rec = daq_record(duration_s=10.0, fs_hz=100.0, amplitude=2.0, drift_rel=0.2, drift_kind=kind, snr_db=None)
    d = rec.drift
    np.testing.assert_allclose(rec.y - rec.clean, d, rtol=0, atol=1e-12)
    # total change drift_rel·A over the record, exactly (span = last sample's time)
    assert d[-1] - d[0] == pytest.approx(0.2 * 2.0, rel=1e-12)
    # halfway through the record: the exponential's τ = span/3 shows as 1 − e^(−1.5)
    i = (d.size - 1) // 2
    u = rec.t[i] / rec.t[-1]
    assert u == pytest.approx(0.5, abs=0.01)
    shape = {"exp": (1 - np.exp(-3 * u)) / (1 - np.exp(-3.0)), "linear": u, "quadratic": u ** 2}[kind]
    assert d[i] == pytest.approx(0.4 * shape, rel=1e-12)
    assert shape == pytest.approx(mid, abs=0.02)


@pytest.mark.parametrize("bits, full_scale", [(16, None), (16, 1.5), (24, None), (24, 2.5)])
def test_quantisation_to_the_lsb(bits, full_scale):
    kw = dict(amplitude=0.8, offset=0.3, snr_db=40.0, hum_hz=50.0, drift_rel=0.1, seed=7)
    rec = daq_record(bits=bits, full_scale=full_scale, **kw)
    raw = daq_record(**kw)  # the same draws without the ADC
    fs = rec.full_scale
    if full_scale is not None:
        assert fs == full_scale
    assert rec.lsb == 2 * fs / 2 ** bits
    codes = rec.y / rec.lsb
    np.testing.assert_allclose(codes, np.round(codes), rtol=0, atol=1e-6)  # multiples of the LSB
    assert codes.min() >= -2 ** (bits - 1) and codes.max() <= 2 ** (bits - 1) - 1
    inside = np.abs(raw.y) < fs - rec.lsb
    assert inside.all()  # nothing clips with these ranges, so the error is the rounding alone:
    assert np.max(np.abs(rec.y - raw.y)) <= rec.lsb / 2 * (1 + 1e-9)
    clipped = daq_record(bits=16, full_scale=0.4, **kw)  # a range too small clips at the codes' ends
    assert clipped.y.max() == 0.4 - clipped.lsb and clipped.y.min() == -0.4


def test_jitter_stamps_are_the_true_instants():
    fs, jit = 1000.0, 5e-5
    rec = daq_record(fs_hz=fs, duration_s=10.0, jitter_s=jit, snr_db=None, seed=3)
    nominal = np.arange(rec.t.size) / fs
    assert np.all(np.diff(rec.t) > 0)
    # 3 %: 1e4 draws give the sd to 0.7 %; jitter of dt/20 almost never reorders samples
    assert np.std(rec.t - nominal) == pytest.approx(jit, rel=0.03)
    tau = rec.t - rec.free_s
    after = tau >= 0
    np.testing.assert_allclose(rec.y[after], model(tau[after], rec.theta), rtol=0, atol=1e-9)
    even = daq_record(fs_hz=fs, duration_s=10.0, snr_db=None, seed=3)
    assert np.max(np.abs(rec.y - even.y)) > 1e-4  # the signal moved with the stamps


# --- the conditions table -------------------------------------------------------------------------

_CELLS = [pytest.param(name, marks=pytest.mark.slow) if name in DAQ_LONG else name for name in DAQ_CONDITIONS]


@pytest.mark.parametrize("name", _CELLS)
def test_every_condition_generates_a_sensible_record(name):
    rec = daq_record(**DAQ_CONDITIONS[name])
    c = rec.conditions
    assert np.all(np.isfinite(rec.t)) and np.all(np.isfinite(rec.y))
    assert (rec.t[-1] - rec.free_s) * rec.truth.f_d >= 3  # ≥ 3 cycles of decay in the record
    assert 20 <= c["snr_db"] <= 40
    assert c["fs_hz"] / c["f_hz"] >= 8  # ≥ 8 samples a cycle
    assert rec.t.size <= 300_000 or name in DAQ_LONG
    if rec.lsb is not None:  # the ADC range holds the record: nothing clipped
        assert np.max(np.abs(rec.y)) < rec.full_scale - rec.lsb


def test_conditions_cover_the_range():
    recs = {name: {**asdict(DaqConditions()), **kw} for name, kw in DAQ_CONDITIONS.items()}
    vals = lambda key: {r[key] for r in recs.values()}  # noqa: E731
    assert 20 <= len(recs) <= 32
    assert {100.0, 200.0, 500.0, 2000.0, 10000.0} <= vals("fs_hz")
    assert min(vals("duration_s")) <= 5.0 and max(vals("duration_s")) >= 600.0
    assert {5e-4, 0.003, 0.03, 0.1, 0.3} <= vals("zeta")
    assert {0.5, 5.0, 50.0} <= vals("f_hz")
    assert min(vals("lead_s")) < 0 and {0.0, 0.5, 60.0} <= vals("lead_s")
    assert {"step", "ramp", "tap"} <= vals("release")
    assert {"displacement", "acceleration"} <= vals("quantity")
    assert {50.0, 60.0} <= vals("hum_hz") - {None}
    assert 0.2 in vals("drift_rel") and {"exp", "linear", "quadratic"} <= vals("drift_kind")
    assert {16, 24} <= vals("bits") - {None}
    fast = recs["fast_decay"]
    assert (fast["f_hz"], fast["zeta"], fast["fs_hz"], fast["duration_s"]) == (10.0, 0.037, 1000.0, 10.0)
    assert 1 <= len(DAQ_LONG) <= 2


@pytest.mark.slow
def test_a_million_samples():
    rec = daq_record(fs_hz=10000.0, duration_s=100.0, f_hz=5.0, zeta=0.003, release="tap", hum_hz=50.0,
                     hum_harmonics=(1.0, 0.5, 0.3), drift_rel=0.2, bits=24, jitter_s=1e-6)
    assert rec.t.size == 1_000_000
    assert np.all(np.isfinite(rec.y)) and np.all(np.diff(rec.t) > 0)


def test_conditions_as_one_value_or_keywords():
    cond = DaqConditions(fs_hz=200.0, duration_s=5.0, zeta=0.01, release="ramp")
    a, b = daq_record(cond, seed=3), daq_record(fs_hz=200.0, duration_s=5.0, zeta=0.01, release="ramp", seed=3)
    assert np.array_equal(a.y, b.y) and a.conditions == b.conditions
    assert a.conditions == {**asdict(cond), "seed": 3} and list(a.conditions)[-1] == "seed"
    c = daq_record(cond, snr_db=None)   # keywords override the conditions' fields
    assert c.noise_sd == 0.0 and c.conditions["release"] == "ramp"
    with pytest.raises(TypeError, match="fs"):
        daq_record(fs=100.0)
