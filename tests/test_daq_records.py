"""`identify` on the records DAQs write: rates, leads, releases, damping, hum, drift,
quantisation, records that start mid-decay, decays longer than the record, aliases — and a
check, by counting work rather than timing it, that no stage is quadratic in the record length.

Records come from ``olident.sim.synthetic.daq_record``; each test is seeded. An estimate is held
within 4.5 of its own standard errors (a 1-in-150,000 miss for a Gaussian estimate at the
bound; the benchmark measures the spread and coverage over hundreds of seeds), and its
standard error within 25 % of the Cramér–Rao bound (the binned fit loses under 1 %).
"""
from __future__ import annotations

import numpy as np
import pytest

from olident.sim import synthetic
from olident.identify import IdentificationError, identify, spectral
from olident.identify import pipeline

CELLS = [n for n in synthetic.DAQ_CONDITIONS if not n.startswith("long")]


def check_at_bound(rec, r, k=4.5):
    tr = rec.truth
    wn, z = r.params["omega_n"], r.params["zeta"]
    assert abs(wn.value - tr.omega_n) < k * wn.stderr, (wn, tr.omega_n, r.warnings)
    assert z.determined, r.warnings
    assert abs(z.value - tr.zeta) < k * z.stderr, (z, tr.zeta, r.warnings)
    for name, p in (("omega_n", wn), ("zeta", z)):
        assert 0.8 < p.stderr / r.crlb[name] < 1.25, (name, p.stderr, r.crlb[name])
    # the window never starts before the free decay does (ramp and tap end, or the release)
    assert r.window.start_s >= rec.free_s - 0.1 / tr.f_n


@pytest.mark.parametrize("name", CELLS)
def test_every_daq_condition_is_fitted_at_the_bound(name):
    rec = synthetic.daq_record(**synthetic.DAQ_CONDITIONS[name], seed=7)
    r = identify(rec.t, rec.y)
    check_at_bound(rec, r)


@pytest.mark.parametrize("lead", [-2.0, 0.0, 0.5, 30.0])
def test_quiet_lead_from_none_to_long(lead):
    # 2 kHz, ζ = 0.004: the decay fills most of a 5 s record (the case that used to put the release at 0 s)
    rec = synthetic.daq_record(fs_hz=2000, duration_s=max(5.0, lead + 5.0), f_hz=5.0, zeta=0.004,
                               lead_s=lead, snr_db=40, seed=3)
    r = identify(rec.t, rec.y)
    check_at_bound(rec, r)
    if lead > 0:  # the release is found to within a tenth of a period
        assert abs(r.window.release_s - rec.release_s) < 0.1 / 5.0


@pytest.mark.parametrize("zeta", [0.1, 0.3])
def test_well_damped_decays_start_after_the_release(zeta):
    # 200 Hz, 43 dB, release at 1 s: the window used to start 0.5 s early and give ζ < 0 at 0.3
    rec = synthetic.daq_record(fs_hz=200, duration_s=6.0, f_hz=5.0, zeta=zeta, lead_s=1.0, snr_db=43,
                               quantity="acceleration", seed=11)
    r = identify(rec.t, rec.y)
    assert r.window.release_s > 1.0 - 0.02
    check_at_bound(rec, r)


def test_short_decay_in_a_long_record():
    # 10 Hz, ζ = 0.037, 1 kHz, 10 s at 40 dB: over within a tenth of the record (was "no oscillation")
    rec = synthetic.daq_record(**synthetic.DAQ_CONDITIONS["fast_decay"], seed=5)
    r = identify(rec.t, rec.y)
    check_at_bound(rec, r)
    assert r.window.end_s < 4.0  # the window stops where the envelope meets the noise


@pytest.mark.parametrize("mains", [50.0, 60.0])
def test_hum_is_found_removed_and_reported(mains):
    rec = synthetic.daq_record(fs_hz=1000, duration_s=10, f_hz=5.0, zeta=0.02, snr_db=30, hum_hz=mains,
                               hum_rel=1.0, hum_harmonics=(1.0, 0.7, 0.5), seed=2)
    r = identify(rec.t, rec.y)
    found = sorted(h["f_hz"] for h in r.hum)
    assert found == pytest.approx([mains, 2 * mains, 3 * mains], abs=0.02)
    # each line's amplitude: rms·√2 of the generator, to 10 % (a line at the noise level over
    # ~5 s at 1 kHz has an amplitude error of about 2 %)
    for h, (fh, rms) in zip(sorted(r.hum, key=lambda h: h["f_hz"]), sorted(rec.hum)):
        assert h["amplitude"] == pytest.approx(rms * np.sqrt(2), rel=0.1)
    assert r.second_mode is None  # nothing is left of the hum in the residuals
    assert abs(r.noise_sd - rec.noise_sd) < 0.05 * rec.noise_sd
    check_at_bound(rec, r)


def test_no_hum_is_invented():
    hits = 0
    for seed in range(6):
        rec = synthetic.daq_record(fs_hz=1000, duration_s=10, f_hz=5.0, zeta=0.02, snr_db=30, seed=seed)
        hits += len(identify(rec.t, rec.y, diagnostics=False).hum)
    # 1e-3 false-alarm probability per mains family: six clean records give none (a 1 % chance)
    assert hits == 0


@pytest.mark.parametrize("kind,degree", [("linear", 1), ("quadratic", 2), ("exp", None)])
def test_drift_gets_a_polynomial_offset_chosen_by_the_test(kind, degree):
    rec = synthetic.daq_record(fs_hz=500, duration_s=30, f_hz=2.0, zeta=0.005, snr_db=30,
                               drift_rel=0.2, drift_kind=kind, seed=4)
    r = identify(rec.t, rec.y)
    om = r.offset_model
    assert om["kind"] == "polynomial"
    if degree is None:
        assert 1 <= om["degree"] <= pipeline.MAX_DEGREE
    else:
        assert om["degree"] >= degree
    check_at_bound(rec, r)
    # without the drift terms the same record is fitted worse: the test did pick something real
    plain = identify(rec.t, rec.y, drift=False, diagnostics=False)
    assert plain.offset_model["degree"] == 0 and plain.noise_sd > r.noise_sd


def test_no_drift_keeps_a_constant_offset():
    kept = [identify(*(lambda d: (d.t, d.y))(synthetic.daq_record(fs_hz=500, duration_s=20, f_hz=2.0,
                                                                     zeta=0.01, seed=s)),
                     diagnostics=False).offset_model["degree"] for s in range(5)]
    assert kept.count(0) >= 4  # each degree at 1e-3: a drift term is almost never added by chance


@pytest.mark.parametrize("bits", [16, 24])
def test_quantised_records(bits):
    name = "adc_16bit" if bits == 16 else "adc_24bit"
    rec = synthetic.daq_record(**synthetic.DAQ_CONDITIONS[name], seed=9)
    check_at_bound(rec, identify(rec.t, rec.y))


def test_decay_longer_than_the_record_gives_omega_but_not_zeta():
    # ζ = 5e-4 at 2 Hz over 10 s: 0.06 time constants
    rec = synthetic.daq_record(fs_hz=500, duration_s=10, f_hz=2.0, zeta=5e-4, lead_s=0.5, snr_db=30, seed=1)
    r = identify(rec.t, rec.y, mass_kg=3.0)
    wn = r.params["omega_n"]
    assert abs(wn.value - rec.truth.omega_n) < 4.5 * wn.stderr
    assert not r.params["zeta"].determined and not r.params["c"].determined
    assert r.params["k"].determined
    u = r.undetermined
    assert u["time_constants_in_window"] < pipeline.MIN_TIME_CONSTANTS
    assert u["zeta_upper_95"] > rec.truth.zeta  # the limit holds the truth
    d = r.to_dict()
    assert d["params"]["zeta"]["value"] is None and d["params"]["zeta"]["determined"] is False


def test_a_line_near_nyquist_is_flagged_as_a_possible_alias():
    # a 5 Hz line sampled at 8 Hz shows up at 3 Hz: the record cannot tell, the warning must
    rec = synthetic.daq_record(fs_hz=8.0, duration_s=60, f_hz=5.0, zeta=0.01, lead_s=1.0, snr_db=40, seed=2)
    r = identify(rec.t, rec.y)
    assert abs(r.params["f_n"].value - 3.0) < 0.1
    assert any("alias" in w for w in r.warnings)
    ok = synthetic.daq_record(fs_hz=200.0, duration_s=10, f_hz=5.0, zeta=0.01, seed=2)
    assert not any("alias" in w for w in identify(ok.t, ok.y).warnings)


def test_a_growing_oscillation_is_refused():
    t = np.arange(4000) / 400
    y = np.exp(0.2 * t) * np.cos(2 * np.pi * 4 * t) + np.random.default_rng(0).normal(0, 0.01, t.size)
    with pytest.raises(IdentificationError, match="grows"):
        identify(t, y)


# -- cost: counted, not timed ------------------------------------------------------------------

def test_periodogram_work_is_linear_in_the_record(monkeypatch):
    """The residual and coloured-noise spectra allocate O(N) arrays and one FFT of O(N) length.

    The old stage evaluated Lomb–Scargle on N samples × N/2 frequencies (N² work and memory):
    every FFT length and every array the periodogram makes is recorded here, for two record
    lengths, and must grow with N, not N².
    """
    lengths = []
    real_rfft = spectral.sp_fft.rfft

    def counting_rfft(x, n=None, *a, **k):
        lengths.append(int(n if n is not None else np.shape(x)[-1]))
        return real_rfft(x, n, *a, **k)

    monkeypatch.setattr(spectral.sp_fft, "rfft", counting_rfft)
    import scipy.signal

    def no_lombscargle(*a, **k):
        raise AssertionError("the N×M Lomb–Scargle must not be called")

    monkeypatch.setattr(scipy.signal, "lombscargle", no_lombscargle)
    sizes = {}
    for n in (20_000, 80_000):
        lengths.clear()
        rec = synthetic.daq_record(fs_hz=n / 10, duration_s=10, f_hz=5.0, zeta=0.01, seed=1)
        identify(rec.t, rec.y)
        assert lengths, "the periodogram stage ran no FFT"
        sizes[n] = max(lengths)
        assert max(lengths) <= 2 * n  # next_fast_len pads by a few per cent, never to N²
    assert sizes[80_000] / sizes[20_000] < 4.5


def test_uneven_stamps_use_the_fast_lomb_scargle(monkeypatch):
    # truly uneven stamps: astropy's Press–Rybicki method, whose grid is O(N), not scipy's N×M
    rng = np.random.default_rng(0)
    t = np.sort(rng.uniform(0, 20, 6000))
    assert spectral.uniform_grid(t) is None
    y = np.cos(2 * np.pi * 3 * t) + rng.normal(0, 1, t.size)
    f, p = spectral.periodogram(t, y)
    assert f.size == pytest.approx(20 * 0.5 * (1 / np.median(np.diff(t))), rel=0.01)
    # a sinusoid of amplitude A over N samples peaks at N·A²/4 (the normalisation the tests rely on)
    i = int(np.argmax(p))
    assert abs(f[i] - 3.0) < 1 / 20 and p[i] == pytest.approx(t.size / 4, rel=0.15)
    # white noise alone: mean ordinate σ² = 1 (±8 %: ~2,000 exponential ordinates give ±2 %
    # each, correlated over a few bins on random stamps). With the line in, random sampling
    # spreads A²/2 over every frequency, so the noise test runs without it.
    _, pn = spectral.periodogram(t, rng.normal(0, 1, t.size))
    assert np.mean(pn) == pytest.approx(1.0, rel=0.08)


def test_nearly_uniform_stamps_take_the_fft():
    # the WT901's jitter (0.2 ms at 200 Hz) and a few lost samples still sit on the grid
    d = synthetic.free_vibration_imu(seed=1)
    g = spectral.uniform_grid(d["t_s"])
    assert g is not None and abs(g[0] - 0.005) < 1e-5


# -- the binned fit of long windows keeps the full record's bound ---------------------------------

def _long_record(seed):
    # 2 kHz, 30 s, a 5 Hz line with ζ = 0.003: a 60,000-sample window, fitted on blocks of 25
    return synthetic.daq_record(fs_hz=2000, duration_s=30, f_hz=5.0, zeta=0.003, lead_s=0.5, snr_db=30, seed=seed)


def test_binned_fit_lands_where_the_full_rate_fit_does(monkeypatch):
    """Block means lose under 1 % of the information at 16 blocks a cycle, so the binned and the
    full-rate estimates of the same record differ by about √0.006 ≈ 0.08 of the bound; 0.35 of
    the bound is a generous ceiling that a biased or misplaced binning (a wrong block gain or
    block time) would break."""
    for seed in range(4):
        rec = _long_record(seed)
        binned = identify(rec.t, rec.y, diagnostics=False)
        assert binned.extra["binned"]["samples_per_block"] >= 20
        monkeypatch.setattr(pipeline, "BIN_ABOVE", 10 ** 9)
        full = identify(rec.t, rec.y, diagnostics=False)
        monkeypatch.setattr(pipeline, "BIN_ABOVE", 20_000)
        assert "binned" not in full.extra
        for name in ("omega_n", "zeta"):
            d = abs(binned.value(name) - full.value(name)) / full.crlb[name]
            assert d < 0.35, (seed, name, d)
        # the bound reported is the full record's, and the stderr stays at it
        assert binned.crlb["zeta"] == pytest.approx(full.crlb["zeta"], rel=0.02)
        assert binned.params["zeta"].stderr / binned.crlb["zeta"] == pytest.approx(1.0, abs=0.05)


@pytest.mark.slow   # several seconds; CI runs it with -m slow
def test_binned_fits_spread_at_the_full_record_bound():
    """40 seeds: the spread of ζ over the full record's CRLB stays ≤ 1.35 (the sample sd of 40
    has a relative sd of 11 %, so an efficient estimator passes at 3 sd, one 35 % off fails)."""
    errs, cover = [], 0
    for seed in range(100, 140):
        rec = _long_record(seed)
        r = identify(rec.t, rec.y, diagnostics=False)
        e = r.value("zeta") - rec.truth.zeta
        errs.append(e / r.crlb["zeta"])
        cover += abs(e) <= 1.96 * r.params["zeta"].stderr
    assert np.std(errs, ddof=1) < 1.35
    assert abs(np.mean(errs)) < 0.5   # |bias| below 0.5 bound (3 sd of a mean of 40)
    assert cover >= 33                # ≥ 82 % of 40 (95 % expected; 33 is 3.4 sd below it)


def test_cli_offset_and_hum_switches(run_cli, tmp_path):
    from olident.io.recording import write_csv
    import json

    rec = synthetic.daq_record(fs_hz=500, duration_s=30, f_hz=2.0, zeta=0.005, snr_db=30, drift_rel=0.2,
                               drift_kind="linear", hum_hz=50.0, seed=4)
    p = write_csv(tmp_path / "drift.csv", {"t_s": rec.t, "y_mm": rec.y}, float_format="%.9g")
    code, out, err = run_cli("fit", p, "--json")
    auto = json.loads(out)
    assert code == 0 and auto["offset_model"]["degree"] >= 1 and auto["hum"]
    code, out, err = run_cli("fit", p, "--json", "--offset", "constant", "--no-hum")
    const = json.loads(out)
    assert code == 0 and const["offset_model"]["degree"] == 0 and const["hum"] == []
    code, out, err = run_cli("fit", p, "--offset", "cubic")
    assert code == 2 and "invalid choice" in err


def test_hum_on_the_decays_own_line_is_fitted_with_it():
    """A 50 Hz line under 50 Hz hum: the steady sinusoid, seen in the quiet lead and tail, is
    fitted jointly (else the decay's tail absorbs it and ζ comes out ~10 sd low)."""
    errs = []
    for seed in range(3):
        rec = synthetic.daq_record(fs_hz=1000, duration_s=10, f_hz=50.0, zeta=0.01, lead_s=1.0, hum_hz=50.0,
                                   seed=seed)
        r = identify(rec.t, rec.y)
        on_line = [h for h in r.hum if h.get("with_decay")]
        assert len(on_line) == 1 and abs(on_line[0]["f_hz"] - 50.0) < 0.02
        # the drift coefficients are the drift's alone, not the hum line's cos/sin
        assert len(r.offset_model["coefficients"]) == r.offset_model["degree"]
        # the generator's hum: rms = noise sd, so amplitude √2·σ (to 25 %: ~9 s of quiet record)
        assert on_line[0]["amplitude"] == pytest.approx(np.sqrt(2) * rec.noise_sd, rel=0.25)
        check_at_bound(rec, r)
        errs.append((r.value("zeta") - rec.truth.zeta) / r.params["zeta"].stderr)
    assert abs(np.mean(errs)) < 2.6  # no systematic pull (3 seeds: mean of N(0,1)/√3 at 4.5 sd)


def test_clean_records_get_no_hum_across_rates():
    # 1e-3 false-alarm probability for the whole search: 30 clean records, at most one (a 4 % chance)
    hits = 0
    for seed in range(30):
        rec = synthetic.daq_record(fs_hz=1000, duration_s=10, f_hz=(5.0, 50.0)[seed % 2], zeta=0.01, seed=seed)
        hits += len(identify(rec.t, rec.y, diagnostics=False).hum)
    assert hits <= 1


def test_a_start_before_the_release_is_refused_clearly():
    # a window over the quiet lead is no free decay: a message naming the release, not a number
    rec = synthetic.daq_record(fs_hz=500, duration_s=8, f_hz=5.0, zeta=0.03, lead_s=2.0, seed=1)
    with pytest.raises(IdentificationError, match=r"before the release found at 2\.0"):
        identify(rec.t, rec.y, start_s=1.0)
    ok = identify(rec.t, rec.y, start_s=2.2)
    check_at_bound(rec, ok)


def test_a_decays_own_tail_is_not_taken_for_hum():
    # a 50 Hz line, ζ = 0.003: after the window the decay goes on below the noise, coherent enough
    # to stand out in a periodogram; it must be subtracted before hum is looked for there
    for seed in range(4):
        rec = synthetic.daq_record(**synthetic.DAQ_CONDITIONS["rate_2khz"], seed=seed)
        r = identify(rec.t, rec.y, diagnostics=False)
        assert not any(h.get("with_decay") for h in r.hum), r.hum


def test_extreme_time_scales_and_gaps_stay_bounded():
    # picosecond stamps (a line at ~1e11 Hz): the mains searches must not loop over 1e10 harmonics
    rec = synthetic.daq_record(fs_hz=1000, duration_s=10, f_hz=5.0, zeta=0.02, seed=1)
    r = identify(rec.t * 1e-12, rec.y, diagnostics=False)
    assert r.params["f_n"].value == pytest.approx(5e12, rel=1e-3) and r.hum == []
    # one stamp a million seconds later: a uniform copy would be 10^9 samples; refused, named
    t = np.append(rec.t, 1e6)
    y = np.append(rec.y, 0.0)
    with pytest.raises(IdentificationError, match="long gaps"):
        identify(t, y)


@pytest.mark.parametrize("spike", [0.5, 20.0, 1e3, 1e300])
def test_an_isolated_glitch_is_left_out_and_named(spike):
    rec = synthetic.daq_record(fs_hz=1000, duration_s=10, f_hz=3.0, zeta=0.02, seed=1)
    clean = identify(rec.t, rec.y)
    y = rec.y.copy()
    y[5000] = spike
    r = identify(rec.t, y)
    assert any("glitch" in w and "t = 5 s" in w for w in r.warnings)
    # the same estimate as without the glitch (one sample of 8,800 in the window: a few % of a sd)
    for name in ("omega_n", "zeta"):
        assert abs(r.value(name) - clean.value(name)) < 0.1 * clean.params[name].stderr
    assert r.noise_sd == pytest.approx(clean.noise_sd, rel=0.01)


def test_no_glitch_is_invented():
    names = [n for n in CELLS][::3]
    for name in names:
        rec = synthetic.daq_record(**synthetic.DAQ_CONDITIONS[name], seed=5)
        assert not any("glitch" in w for w in identify(rec.t, rec.y, diagnostics=False).warnings), name


def test_slow_wander_does_not_inflate_the_noise_of_a_binned_record():
    """The same physical record at 60 Hz (fitted on every sample) and 1 kHz (on block means): a
    slow wander (0.02·sin(2πt/120)) left in the residuals once made the binned noise sd √q too
    large and cut the window short. Both now read the raw samples' sd, within 20 %, and agree
    on ζ within their errors."""
    out = {}
    for fs in (60.0, 1000.0):
        t = np.arange(int(300 * fs)) / fs
        rng = np.random.default_rng(3)
        tr = t - 2.0
        wn, z = 2 * np.pi * 1.0, 0.002
        y = np.where(tr >= 0, np.exp(-z * wn * tr) * np.cos(wn * np.sqrt(1 - z * z) * tr), 0.0)
        y = y + 0.02 * np.sin(2 * np.pi * t / 120) + rng.normal(0, 0.01, t.size)
        out[fs] = identify(t, y)
    lo, hi = out[60.0], out[1000.0]
    assert "binned" in hi.extra and "binned" not in lo.extra
    assert hi.noise_sd == pytest.approx(lo.noise_sd, rel=0.2)
    assert hi.window.end_s == pytest.approx(lo.window.end_s, rel=0.1)
    d = abs(hi.value("zeta") - lo.value("zeta"))
    assert d < 4 * np.hypot(hi.params["zeta"].stderr, lo.params["zeta"].stderr)


def test_a_line_far_outside_any_overhead_line_is_questioned():
    rec = synthetic.daq_record(fs_hz=1000, duration_s=10, f_hz=5.0, zeta=0.02, seed=1)
    r = identify(rec.t * 1e-6, rec.y, diagnostics=False)  # seconds read as megaseconds…
    assert any("check the time column's unit" in w for w in r.warnings)
    assert not any("time column's unit" in w for w in identify(rec.t, rec.y, diagnostics=False).warnings)


def test_a_higher_mode_near_a_mains_multiple_is_neither_hum_nor_glitches():
    """A cantilever-like accelerometer record: the second mode (6.27·f1 = 50.2 Hz, 39× the
    acceleration gain) decays fast. It is the structure's, not the mains': it must not be
    removed as hum (hum is steady between the window's halves), its crests must not be taken for
    glitches (they are not sharp), and the fundamental stays the line that is fitted."""
    fs = 2048
    t = np.arange(20 * fs) / fs
    tr = t - 1.0

    def mode(f, a, z=0.01):
        w = 2 * np.pi * f
        return np.where(tr >= 0, a * np.exp(-z * w * tr) * np.cos(w * np.sqrt(1 - z * z) * tr), 0.0)

    y = mode(8.0, 1.0) + mode(6.27 * 8.0, 3.9) + np.random.default_rng(0).normal(0, 0.02, t.size)
    r = identify(t, y)
    assert abs(r.params["f_n"].value - 8.0) < 0.01
    assert r.hum == [] and not any("glitch" in w for w in r.warnings)
    assert r.second_mode is not None and abs(r.second_mode["f_hz"] - 50.16) < 0.3


def test_an_end_inside_the_first_cycles_says_too_few_cycles():
    rec = synthetic.daq_record(fs_hz=500, duration_s=10, f_hz=0.5, zeta=0.02, lead_s=0.5, seed=1)
    with pytest.raises(IdentificationError, match="cycles"):
        identify(rec.t, rec.y, end_s=1.7)


def test_hum_only_at_the_harmonics_of_one_mains_frequency():
    """Hum is one grid's: lines at k × one mains frequency (within 0.5 % of 50 or 60 Hz). Lines near a
    harmonic but off it (a mode of the structure at 302.76 Hz, 0.9 % from 300; 1696.47 Hz, 3.5 Hz
    from 34 × 50), or of the other family (359.73 Hz, near 6 × 60), were removed as "hum" before;
    now the hum is 50, 100 and 150 Hz, and the other lines are left in and said once each."""
    rec = synthetic.daq_record(fs_hz=5000, duration_s=10, f_hz=5.0, zeta=0.02, snr_db=30, hum_hz=50.0,
                               hum_rel=3.0, hum_harmonics=(1.0, 0.7, 0.5), seed=2)
    extra = (302.76, 359.73, 1696.47)
    y = rec.y + sum(3.0 * rec.noise_sd * np.sqrt(2) * np.cos(2 * np.pi * f * rec.t + 1.0) for f in extra)
    r = identify(rec.t, y)
    assert sorted(h["f_hz"] for h in r.hum) == pytest.approx([50.0, 100.0, 150.0], abs=0.02)
    said = [w for w in r.warnings if "not at a harmonic of this record's mains" in w]
    # each said once, where it is (302.76 Hz, not the edge of the band searched about 300 Hz)
    assert len(said) == 1 and said[0].endswith("302.76 Hz, 359.73 Hz, 1696.47 Hz"), r.warnings
    assert not any("hum removed" in w and ("302" in w or "359" in w or "1696" in w) for w in r.warnings)


def test_hum_of_a_grid_off_its_nominal_frequency_is_still_hum():
    # 50.2 Hz (0.4 % high, within a grid's range): every harmonic found at k × 50.2
    rec = synthetic.daq_record(fs_hz=1000, duration_s=10, f_hz=5.0, zeta=0.02, snr_db=30, hum_hz=50.2,
                               hum_rel=2.0, hum_harmonics=(1.0, 0.7, 0.5), seed=3)
    r = identify(rec.t, rec.y)
    assert sorted(h["f_hz"] for h in r.hum) == pytest.approx([50.2, 100.4, 150.6], abs=0.02)
    assert not [w for w in r.warnings if "not at a harmonic" in w]


def _released_from_rest(zeta, f_hz, fs, lead_s, tail_s=5.0, snr_db=30.0, seed=0):
    """A displacement held at 1 (a weight's static deflection), released at lead_s: x = e^{−ζωn t}
    (cos ωd t + ζωn/ωd · sin ωd t), then a long flat tail; white noise at snr_db."""
    wn = 2 * np.pi * f_hz / np.sqrt(1 - zeta ** 2)
    wd = 2 * np.pi * f_hz
    t = np.arange(int((lead_s + 6 / (zeta * wn) + tail_s) * fs)) / fs
    tt = t - lead_s
    x = np.where(tt >= 0, np.exp(-zeta * wn * tt) * (np.cos(wd * tt) + zeta * wn / wd * np.sin(wd * tt)), 1.0)
    sd = 1 / np.sqrt(2) / 10 ** (snr_db / 20)
    return t, x + np.random.default_rng(seed).normal(0, sd, t.size) + 0.3, wn


@pytest.mark.parametrize("zeta, f_hz, fs, lead_s", [
    (0.42, 2.2, 200, 1.75), (0.39, 4.0, 100, 1.6), (0.44, 1.4, 200, 4.0), (0.37, 3.4, 200, 1.5),
    (0.35, 3.3, 100, 4.3), (0.45, 2.0, 200, 0.0)])
def test_a_short_strongly_damped_decay_after_a_lead_is_fitted(zeta, f_hz, fs, lead_s):
    """Two or three visible cycles, ζ 0.35–0.45, a long flat lead and tail: the displacement's
    spectrum has no peak (the lead's level and the decay's low-frequency content rise above its
    line), so the window was placed from a wrong line and four of these six were refused as "no
    oscillation". The second look places it from the line of the rate of change. ωn within 3
    standard errors (seeded; odds of a miss at the bound 0.3 % each), the release where it was."""
    t, y, wn = _released_from_rest(zeta, f_hz, fs, lead_s, seed=int(100 * zeta))
    r = identify(t, y)
    p = r.params["omega_n"]
    assert abs(p.value - wn) < 3 * p.stderr, (p.value, p.stderr, wn)
    assert r.window.release_s == pytest.approx(lead_s, abs=2 / fs + 0.05 / f_hz)
