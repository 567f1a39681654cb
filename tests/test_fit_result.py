"""FitResult and FitSet as a notebook keeps them: JSON round trip, covariance and correlation of the
reported parameters, eval(t) of the fitted model and its confidence band, fit_report()."""
import json
import math

import numpy as np
import pytest

from olident.errors import OlidentError
from olident.identify.aggregation import aggregate
from olident.identify.many import FitSet
from olident.identify.pipeline import IdentifyOptions, identify
from olident.identify.result import FitResult
from olident.sim import synthetic


@pytest.fixture(scope="module")
def run():
    t, y, _ = synthetic.decay(seed=3, duration_s=6.0, snr_db=25.0, offset=0.2)
    return identify(t, y, mass_kg=3.0, mass_sd_kg=0.02, sag_m=0.01, unit="g")


def in_window(r):
    return (r.t >= r.window.start_s) & (r.t <= r.window.end_s)


def test_json_round_trip_keeps_the_summary(run):
    text = run.to_json()
    assert isinstance(text, str) and json.loads(text) == run.summary()
    back = FitResult.from_json(text)
    assert back.summary() == run.summary()
    assert FitResult.from_json(run.summary()).summary() == run.summary()   # the dict as well
    assert back.fit_report() == run.fit_report()
    assert back.stiffness.ratio == run.stiffness["ratio"]


def test_a_loaded_result_evaluates_but_does_not_plot(run):
    back = FitResult.from_json(run.to_json())
    tw = run.t[in_window(run)]
    np.testing.assert_allclose(back.eval(tw), run.fitted, rtol=0, atol=1e-12 * np.ptp(run.fitted))
    np.testing.assert_allclose(back.eval(tw, band=0.95).upper, run.eval(tw, band=0.95).upper, rtol=1e-12)
    with pytest.raises(OlidentError, match="not hold the samples"):
        back.plot()


def test_from_json_refuses_another_document():
    with pytest.raises(OlidentError):
        FitResult.from_json({"schema": "olident.simulate/1"})
    with pytest.raises(OlidentError):
        FitResult.from_json("{not json")


def test_covariance_is_symmetric_psd_with_the_stderr_on_its_diagonal(run):
    cov = run.covariance
    assert cov.names == ("omega_n", "omega_d", "f_n", "zeta", "alpha", "k", "c")
    m = cov.matrix
    np.testing.assert_allclose(m, m.T, rtol=0, atol=0)
    assert np.linalg.eigvalsh(m / np.sqrt(np.outer(np.diag(m), np.diag(m)))).min() > -1e-9
    # the same delta method as the stderr column: equal to rounding (relative 1e-10)
    for i, name in enumerate(cov.names):
        assert m[i, i] == pytest.approx(run.params[name].stderr ** 2, rel=1e-10), name
    corr = run.correlation
    np.testing.assert_allclose(np.diag(corr.matrix), 1.0, rtol=0, atol=1e-12)
    assert np.all(np.abs(corr.matrix) <= 1.0)
    doc = run.summary()
    assert doc["covariance"]["names"] == list(cov.names) and np.allclose(doc["covariance"]["matrix"], m)
    assert np.allclose(doc["correlation"]["matrix"], corr.matrix)


def test_an_undetermined_damping_has_no_covariance_row():
    t, y, _ = synthetic.decay(seed=1, zeta=1e-5, duration_s=2.0)
    r = identify(t, y, mass_kg=2.0, diagnostics=False)
    assert not r.params["zeta"].determined
    i = r.covariance.names.index("zeta")
    assert np.all(np.isnan(r.covariance.matrix[i])) and np.isfinite(r.covariance["omega_n", "omega_n"])
    assert FitResult.from_json(r.to_json()).summary() == r.summary()


def test_eval_at_the_samples_is_the_fitted_curve(run):
    tw = run.t[in_window(run)]
    np.testing.assert_allclose(run.eval(tw), run.fitted, rtol=0, atol=1e-12 * np.ptp(run.fitted))
    assert np.isscalar(run.eval(tw[0]).item()) and run.eval(float(tw[0])).shape == ()
    band = run.eval(tw, band=0.95)
    assert np.all(band.lower <= band.value) and np.all(band.value <= band.upper) and band.level == 0.95
    with pytest.raises(OlidentError):
        run.eval(tw, band=95)


def test_eval_band_needs_the_nls_covariance():
    t, y, _ = synthetic.decay(seed=2)
    r = identify(t, y, method="logdec", diagnostics=False)
    tw = r.t[in_window(r)]
    np.testing.assert_allclose(r.eval(tw), r.fitted, rtol=0, atol=1e-12 * np.ptp(r.fitted))
    with pytest.raises(OlidentError, match="nls"):
        r.eval(tw, band=0.95)


def test_the_band_covers_the_truth():
    """40 seeded records with known truth: the fraction of window samples at which the noiseless curve
    lies inside the pointwise 95 % band, averaged over records, is 0.95 within sampling error.

    The points of one record are strongly correlated (one θ error moves the whole curve), so the
    binomial sd is taken over the 40 records, not the samples: √(0.95·0.05/40) = 0.034; we ask for
    the mean coverage within 3 sd of 0.95 (0.85 … 1.0)."""
    n, inside = 40, []
    c = synthetic.DecayConditions(fs_hz=100.0, duration_s=6.0, f_hz=2.0, zeta=0.03, snr_db=20.0, offset=0.1)
    wn = 2 * np.pi * c.f_hz / np.sqrt(1 - c.zeta ** 2)
    for seed in range(n):
        t, y, _ = synthetic.decay(c, seed=100 + seed)
        r = identify(t, y, diagnostics=False, hum=False, drift=False)
        tw = r.t[in_window(r)]
        truth = c.offset + c.amplitude * np.exp(-c.zeta * wn * tw) * np.cos(2 * np.pi * c.f_hz * tw + c.phase)
        b = r.eval(tw, band=0.95)
        inside.append(float(np.mean((truth >= b.lower) & (truth <= b.upper))))
    coverage = float(np.mean(inside))
    sd = math.sqrt(0.95 * 0.05 / n)
    assert abs(coverage - 0.95) < 3 * sd, coverage


def test_fit_report_is_report(run):
    with pytest.warns(DeprecationWarning, match=r"FitResult.report\(\) is now FitResult.fit_report\(\)"):
        assert run.fit_report() == run.report()
    fs = FitSet([run, run], [("bad.csv", "bad.csv: no decay")], None, 3.0, 0.02,
                (("run", 0), ("error", 0), ("run", 1)))
    with pytest.warns(DeprecationWarning, match="FitSet.fit_report"):
        assert fs.fit_report() == fs.report()


def test_fitset_json_round_trip(run):
    fs = FitSet([run, run], [("bad.csv", "bad.csv: no decay")], aggregate([run, run], 3.0, 0.02), 3.0, 0.02,
                (("run", 0), ("error", 0), ("run", 1)))
    back = FitSet.from_json(fs.to_json())
    assert back.documents() == fs.documents()
    assert back.summary() == fs.summary()
    assert back.fit_report() == fs.fit_report()


def test_options_and_unknown_keywords():
    t, y, _ = synthetic.decay(seed=4)
    a = identify(t, y, IdentifyOptions(mass_kg=2.0), diagnostics=False)
    b = identify(t, y, mass_kg=2.0, diagnostics=False)
    assert a.summary() == b.summary()
    with pytest.raises(TypeError, match="mass_kilos"):
        identify(t, y, mass_kilos=2.0)


# -- hostile input: every failure is an OlidentError (or TypeError for a wrong keyword) that says what


def _mutations(doc: dict):
    """Each top-level field of ``doc`` replaced by a value of the wrong kind."""
    for key in doc:
        for bad in ("x", [1], {"a": 1}, None, -1):
            yield key, {**doc, key: bad}


def test_from_json_refuses_what_it_cannot_use_with_the_stages_error(run, tmp_path):
    deep = "[" * 100_000 + "]" * 100_000
    for hostile in ("[]", "null", "3", "{not json", deep, tmp_path / "r.json", [1, 2]):
        with pytest.raises(OlidentError, match="FitResult.from_json"):
            FitResult.from_json(hostile)
        if not isinstance(hostile, list):
            with pytest.raises(OlidentError, match="FitSet.from_json"):
                FitSet.from_json(hostile)
    loaded = 0
    for key, doc in _mutations(run.summary()):
        try:
            back = FitResult.from_json(doc)
        except OlidentError:
            continue
        # what loads must be usable: the views a caller reaches for first do not crash
        back.summary(), back.fit_report(), back.to_json()
        loaded += 1
    assert loaded > 0   # fields that may be null (signal, input …) still load


def test_identify_checks_its_options_as_fit_does(run):
    t, y = run.t, run.y
    for kw, match in [({"mass_kg": -1}, "mass_kg"), ({"mass_kg": "x"}, "mass_kg"), ({"mass_sd_kg": -1}, "mass_sd_kg"),
                      ({"modes": 3}, "modes"), ({"modes": "2"}, "modes"), ({"sag_m": 0}, "sag_m"),
                      ({"drift": "yes"}, "drift"), ({"unit": 3}, "unit"), ({"start_s": float("nan")}, "start_s")]:
        with pytest.raises(OlidentError, match=match):
            identify(t, y, **kw)
    with pytest.raises(TypeError, match="IdentifyOptions"):
        identify(t, y, {"method": "nls"})
    with pytest.raises(TypeError, match="bogus"):
        identify(t, y, bogus=1)


def test_eval_and_the_covariance_say_what_is_wrong(run):
    for band in ("0.95", True, 1.5, -1, 0, 1, float("nan")):
        with pytest.raises(OlidentError, match="band must be a confidence level"):
            run.eval([1.0], band=band)
    with pytest.raises(OlidentError, match="t must be times"):
        run.eval("abc")
    b = run.eval(float(run.window.start_s), band=0.9)
    assert all(isinstance(x, np.ndarray) and x.shape == () for x in (b.value, b.lower, b.upper))
    assert run.eval(np.array([])).size == 0
    with pytest.raises(KeyError, match="it holds omega_n"):
        run.covariance["bogus", "k"]
    assert isinstance(run.params["k"].stderr, float) and type(run.params["k"].value) is float
