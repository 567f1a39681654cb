"""The Python API: what a lab engineer types in a notebook, checked against the CLI and the truth."""
import json

import matplotlib
import numpy as np
import pytest
from matplotlib.figure import Figure

import olident
from olident import errors
from olident.sim import synthetic

from .conftest import ROOT, SAMPLES


def test_fit_summary_is_the_cli_json(run_cli):
    # one code path: the API's summary and the CLI's JSON are the same document
    r = olident.fit(str(SAMPLES[0]), mass_kg=6.6)
    code, out, _ = run_cli("fit", SAMPLES[0], "--mass", 6.6, "--json")
    doc = json.loads(out)
    assert code == 0
    got = r.summary()
    assert got["schema"] == doc["schema"] == "olident.fit/1" and got["input"] == doc["input"]
    for name in ("omega_n", "zeta", "k", "c"):
        for key in ("value", "stderr"):
            assert got["params"][name][key] == pytest.approx(doc["params"][name][key], rel=1e-12)
    code, out, _ = run_cli("fit", SAMPLES[0], "--mass", 6.6)
    assert r.report() == out.rstrip("\n")   # the CLI prints the result's own text


def test_fit_on_arrays_recovers_the_truth_within_the_bound():
    # a seeded decay at 30 dB: the estimate lies within 4 of its standard errors of the truth (a
    # 4-sigma miss happens with probability 6e-5), and the standard error is the bound's
    f_d, zeta = 3.0, 0.02
    t, y, _ = synthetic.decay(fs_hz=500.0, duration_s=6.0, f_hz=f_d, zeta=zeta, snr_db=30.0, seed=7)
    r = olident.fit((t, y), unit="mm", start_s=0.0)
    assert r.input is None and r.signal == "y" and r.unit == "mm"
    truth = {"omega_d": 2 * np.pi * f_d, "zeta": zeta}
    for name in ("omega_d", "zeta"):
        p = r.params[name]
        assert abs(p.value - truth[name]) < 4 * p.stderr, (name, p.value, truth[name], p.stderr)
        assert p.stderr == pytest.approx(r.crlb[name], rel=0.3)   # the fit's error is the bound's
    assert "k" not in r.params  # no mass, no k


@pytest.mark.parametrize("kwargs,param", [
    ({"mass_kg": -1.0}, "mass_kg"), ({"mass_sd_kg": float("nan")}, "mass_sd_kg"), ({"method": "magic"}, "method"),
    ({"start_s": 2.0, "end_s": 1.0}, "end_s"), ({"modes": 3}, "modes"), ({"offset": "cubic"}, "offset"),
])
def test_bad_parameters_are_named(kwargs, param):
    with pytest.raises(errors.ParameterError, match=param):
        olident.fit(str(SAMPLES[0]), **kwargs)


def test_bad_arrays_are_refused_with_the_reason():
    t = np.linspace(0, 1, 100)
    with pytest.raises(errors.ParameterError, match="one length"):
        olident.fit((t, t[:-1]))
    with pytest.raises(errors.ParameterError, match="finite"):
        olident.fit((t, np.where(t > 0.5, np.nan, t)))
    with pytest.raises(errors.ParameterError, match="increase strictly"):
        olident.fit((t[::-1], t))
    with pytest.raises(errors.ParameterError, match="a path, a Signal"):
        olident.fit(42)


def test_every_error_class_is_an_olident_error():
    classes = [c for c in vars(errors).values() if isinstance(c, type) and issubclass(c, Exception)]
    assert len(classes) >= 8 and all(issubclass(c, olident.OlidentError) for c in classes)
    with pytest.raises(olident.OlidentError):
        olident.fit(str(ROOT / "no-such-file.csv"))


def test_plots_are_figures_and_leave_the_backend_alone():
    before = matplotlib.get_backend()
    r = olident.fit(str(SAMPLES[0]), mass_kg=6.6)
    fig = r.plot()
    assert isinstance(fig, Figure) and len(fig.axes) == 3
    own = Figure()
    ax = own.subplots()
    assert r.plot(ax=ax) is own and len(ax.lines) >= 2   # measured and fit drawn into the caller's axes
    assert matplotlib.get_backend() == before
    assert "<table" in r._repr_html_() and "CRLB" in r._repr_html_()


def test_fit_many_keeps_going_and_aggregates(tmp_path):
    fs = olident.fit_many([str(SAMPLES[0]), str(tmp_path / "gone.csv"), str(SAMPLES[1])], mass_kg=6.6)
    assert len(fs.runs) == 2 and len(fs.errors) == 1 and "gone.csv" in fs.errors[0][1]
    assert fs.aggregate["k"]["n"] == 2
    kinds = [d["kind"] for d in fs.documents()]
    assert kinds == ["run", "error", "run", "aggregate"]   # input order, then the aggregate
    assert isinstance(fs.plot(), Figure) and "mean" in fs.report()


def test_read_gives_a_signal_with_a_summary():
    sig = olident.read(str(SAMPLES[0]))
    d = sig.summary()
    assert d["signal"] == "acc_z_g" and d["unit"] == "g" and d["n_samples"] == sig.t.size > 500
    assert 150 < d["median_rate_hz"] < 250   # the bundled runs are 200 Hz IMU records
    assert isinstance(sig.plot(), Figure)


def test_simulate_and_analyze_take_a_fit_as_the_line(run_cli):
    fs = olident.fit_many([str(p) for p in SAMPLES[:2]], mass_kg=6.6)
    sim = olident.simulate(line=fs, forcing="newton", strategies=("original", "adjust2"))
    assert sim.summary()["line"]["k"] == pytest.approx(fs.aggregate["k"]["value"])
    assert sim.summary()["line"]["source"] == "fit"
    code, out, _ = run_cli("simulate", "--forcing", "newton", "--strategy", "adjust2", "--json",
                           "--k", fs.aggregate["k"]["value"], "--c", fs.aggregate["c"]["value"], "--mass", 6.6)
    cli = json.loads(out)["strategies"]["adjust2"]["end_error"]["rmse_mm"]
    assert sim.summary()["strategies"]["adjust2"]["end_error"]["rmse_mm"] == pytest.approx(cli, rel=1e-9)
    assert isinstance(sim.plot(quantity="line"), Figure)
    an = olident.analyze(sorted((ROOT / "data" / "trajectory").glob("original-*")), line=fs)
    assert an.summary()["schema"] == "olident.analyze/1" and len(an.trials) == 2
    assert an.summary()["line"]["k"] == pytest.approx(fs.aggregate["k"]["value"])
    with pytest.raises(errors.ParameterError, match="strategies"):
        olident.simulate(strategies=("original", "nope"))


def test_public_names_have_numpydoc_docstrings():
    for name in olident.__all__:
        if name.startswith("__") or name == "rigs":
            continue
        obj = getattr(olident, name)
        doc = obj.__doc__ or ""
        assert len(doc) > 40, name
        if callable(obj) and not isinstance(obj, type):
            assert "Parameters\n    ----------" in doc and "Returns\n    -------" in doc, name
