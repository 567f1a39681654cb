"""Short, strongly damped decays (a teaching lab's mass on a spring: two to five cycles or a single
overshoot, ζ 0.1–0.6, 100–200 Hz, long flat leads and tails) are found and fitted with error bars
that hold; overdamped releases and plain steps are not taken for oscillations.

The records are drawn by ``synthetic.short_release`` over the whole range (the seeds are a block
the code was not tuned on; benchmarks/few_cycles.py measures 180 more)."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from olident.errors import IdentificationError
from olident.identify import window
from olident.identify.pipeline import identify
from olident.sim import synthetic


def _fit(t, y):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return identify(t, y, unit="mm")


def test_a_set_of_few_cycle_releases_is_fitted_with_error_bars_that_hold():
    """30 records: at most one refused (at 100 Hz and 20 dB a ζ = 0.55 overshoot is ~2σ, at the
    limit of detection); ωn within 3 stderr on all but one; ±1.96 stderr holds ωn and ζ on at least
    25 of 30 (90 % coverage gives ≤ 24 with probability 1.6 %)."""
    z_wn, z_zeta, refused = [], [], []
    for seed in range(300, 330):
        t, y, truth = synthetic.short_release(seed)
        try:
            r = _fit(t, y)
        except IdentificationError as exc:
            refused.append((seed, truth["zeta"], str(exc)[:80]))
            continue
        z_wn.append((r.params["omega_n"].value - truth["omega_n"]) / r.params["omega_n"].stderr)
        z_zeta.append((r.params["zeta"].value - truth["zeta"]) / r.params["zeta"].stderr)
        assert r.window.release_s == pytest.approx(truth["release_s"], abs=0.5 * 2 * np.pi / truth["omega_n"])
    z_wn, z_zeta = np.abs(z_wn), np.abs(z_zeta)
    assert len(refused) <= 1, refused
    assert np.sum(z_wn > 3) <= 1, z_wn
    assert np.sum(z_wn < 1.96) >= 25 - len(refused) and np.sum(z_zeta < 1.96) >= 25 - len(refused), (z_wn, z_zeta)


def test_one_visible_overshoot_is_underdamped_not_overdamped():
    """ζ = 0.55 at 30 dB: the record crosses its final level once (by 13 % of the release); the
    time-domain fit around the release finds the line (within 10 % of the damped frequency) and
    the fit gives ζ within 3 stderr, not 'overdamped'."""
    rng = np.random.default_rng(4)
    fs, lead, zeta, wn = 200.0, 2.0, 0.55, 2 * np.pi * 5.0
    t = np.arange(0.0, 8.0, 1 / fs)
    tau = np.clip(t - lead, 0, None)
    al, wd = zeta * wn, wn * np.sqrt(1 - zeta ** 2)
    y = 10 * np.exp(-al * tau) * (np.cos(wd * tau) + al / wd * np.sin(wd * tau))
    y += rng.normal(0, synthetic.noise_for_snr(10.0, 30.0), t.size)
    f, release = window.short_decay_line(t, y)
    assert f == pytest.approx(wd / (2 * np.pi), rel=0.10)
    assert release == pytest.approx(lead, abs=0.02)
    r = _fit(t, y)
    assert abs(r.params["zeta"].value - zeta) < 3 * r.params["zeta"].stderr


@pytest.mark.parametrize("seed", range(400, 412))
def test_an_overdamped_release_or_a_step_is_no_oscillation(seed):
    """ζ 1–3 released from rest (every third a bare step): refused as no oscillation, naming the
    overdamped fit. A damped cosine of ζ ≈ 0.6–0.9 mimics such a decay over a window; the fit must
    not report it (90 of 90 refused when this was written; before, 6 got an ωn and ζ)."""
    t, y, truth = synthetic.short_release(seed, zeta_range=(1.0, 3.0))
    if seed % 3 == 0:
        y = np.where(t < truth["release_s"], 10.0, 0.0) + np.random.default_rng(seed).normal(0, truth["noise_sd"], t.size)
    with pytest.raises(IdentificationError, match="no oscillation found"):
        _fit(t, y)


def _release(t, t0, A, fn, zeta):
    """A release from rest at t0 (underdamped): A before it, A·e^(−ζωn s)(cos ωd s + ζ/√(1−ζ²)·sin ωd s) after."""
    wn = 2 * np.pi * fn
    s = np.clip(t - t0, 0, None)
    wd = wn * np.sqrt(1 - zeta ** 2)
    return A * np.exp(-zeta * wn * s) * (np.cos(wd * s) + zeta / np.sqrt(1 - zeta ** 2) * np.sin(wd * s))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_single_overshoot_two_and_a_half_noise_sd_high_is_fitted(seed):
    """ζ 0.4 at 100 Hz, σ a tenth of the release (17 dB): the one overshoot stands 2.5 σ above the
    final level for about 35 samples. A hostile review found all three refused as 'no oscillation'
    (the stretch around the release cut the overshoot in half); ωn within 3 stderr."""
    t = np.arange(1000) / 100
    y = _release(t, 3.0, 10.0, 1.5, 0.4) + np.random.default_rng(seed).normal(0, 1.0, t.size)
    r = _fit(t, y)
    assert abs(r.params["omega_n"].value - 2 * np.pi * 1.5) < 3 * r.params["omega_n"].stderr
    assert abs(r.params["zeta"].value - 0.4) < 3 * r.params["zeta"].stderr


def test_a_decay_that_has_died_out_is_not_refused_for_too_few_cycles():
    """ζ 0.5, 1 Hz, the record ending 2.5 s after the release with the envelope at e^−7.9: 2.1
    cycles are all the decay has, and "record a longer decay" was wrong advice."""
    t = np.arange(450) / 100
    y = _release(t, 2.0, 10.0, 1.0, 0.5) + np.random.default_rng(5).normal(0, 0.1, t.size)
    r = _fit(t, y)
    assert abs(r.params["omega_n"].value - 2 * np.pi) < 3 * r.params["omega_n"].stderr


def test_a_later_window_the_noise_fills_adds_no_systematic_term():
    """ζ 0.3–0.5 at 100 Hz and 17–20 dB: a start half a period later leaves a window the noise
    fills, whose refit (refused on its own as 'no oscillation') had made ζ ± 0.26 of a ± 0.04 fit.
    Such starts no longer count: any systematic term stays below three statistical errors. (At
    these SNRs a ζ ≈ 0.47 overshoot may stand only 1.4 σ high: refused, and not what this tests.)"""
    fitted = 0
    for seed in range(6):
        g = np.random.default_rng(50 + seed)
        zeta, fn = g.uniform(0.3, 0.5), g.uniform(2.0, 3.0)
        t = np.arange(int((3 + 6 / (zeta * 2 * np.pi * fn)) * 100)) / 100
        y = _release(t, 1.5, 10.0, fn, zeta) + g.normal(0, 10 / 10 ** (g.uniform(17, 20) / 20), t.size)
        try:
            z = _fit(t, y).params["zeta"]
        except IdentificationError:
            continue
        fitted += 1
        assert z.stderr_systematic is None or z.stderr_systematic < 3 * z.stderr_statistical, (seed, z)
    assert fitted >= 4


@pytest.mark.parametrize("seed", [1, 4])
def test_a_strongly_damped_decay_found_the_usual_way_starts_near_its_release(seed):
    """ζ 0.4, 1.5 Hz at 100 Hz and 37 dB, the noise draws (of eight) whose decay the spectrum finds
    without the short-decay route: half a period after the release a quarter of the decay is left,
    and the fit started there had 3–5× the error it needs (±0.15 and ±0.20 rad/s against ±0.043).
    With no transient seen, the start is a tenth of a period after the release; ωn within 3 stderr."""
    t = np.arange(1000) / 100
    y = _release(t, 3.0, 10.0, 1.5, 0.4) + np.random.default_rng(seed).normal(0, 0.1, t.size)
    r = _fit(t, y)
    period = 1 / (1.5 * np.sqrt(1 - 0.4 ** 2))
    assert r.window.start_s - 3.0 < 0.2 * period and "tenth of a period" in r.window.start_reason
    w = r.params["omega_n"]
    assert abs(w.value - 2 * np.pi * 1.5) < 3 * w.stderr and w.stderr < 0.1
