"""Results a notebook keeps: Simulation, Analysis and Report survive a JSON round trip.

``X.from_json(json.loads(r.to_json())).summary() == r.summary()``; a loaded result has
no time series, so plotting it says so with the stage's error; a document of another schema is
refused by name.
"""
from __future__ import annotations

import json
from pathlib import Path

import pytest

import olident
from olident.analysis.analyze import Analysis
from olident.errors import AnalysisError, OlidentError, ReportError, SimulationError
from olident.model.params import Line
from olident.model.simulate import Simulation, StrategyMetrics
from olident.io.schemas import REPORT
from olident.reporting.build import Report

from .conftest import ROOT

TRIALS = sorted((ROOT / "data" / "trajectory").glob("*"))


def _through_json(text):
    # to_json() is JSON text (as FitResult's): parse it, as a notebook reading a saved file would
    assert isinstance(text, str)
    return json.loads(text)


@pytest.fixture(scope="module")
def simulation():
    return olident.simulate(forcing="newton")


@pytest.fixture(scope="module")
def analysis():
    assert TRIALS, "data/trajectory is missing from the checkout"
    return olident.analyze(TRIALS)


# -- Simulation ------------------------------------------------------------------------------------

def test_simulation_round_trips(simulation):
    doc = _through_json(simulation.to_json())
    assert doc["schema"] == "olident.simulate/1" and "setup" in doc
    loaded = Simulation.from_json(doc)
    assert loaded.summary() == simulation.summary()
    assert loaded.setup == simulation.setup
    with pytest.warns(DeprecationWarning, match="Simulation.text_report"):   # report(): the old name, one release
        assert loaded.text_report() == simulation.text_report() == simulation.report()
    assert loaded._repr_html_() == simulation._repr_html_()
    assert all(isinstance(r, StrategyMetrics) for r in loaded.runs.values())
    assert Simulation.from_json(simulation.to_json()).summary() == simulation.summary()  # JSON text


def test_a_10m_span_simulation_round_trips():
    sim = olident.simulate(strategies=["original", "zv"], span_m=10, span_sag_m=0.015)
    loaded = Simulation.from_json(_through_json(sim.to_json()))
    assert loaded.summary() == sim.summary() and loaded.info == sim.info


def test_a_loaded_simulation_cannot_plot_or_write(simulation, tmp_path):
    loaded = Simulation.from_json(_through_json(simulation.to_json()))
    with pytest.raises(SimulationError, match="loaded from JSON.*no time series"):
        loaded.plot()
    with pytest.raises(SimulationError, match="loaded from JSON"):
        loaded.write(tmp_path / "out")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("doc,words", [({"schema": "olident.analyze/1"}, "expected an olident.simulate/1 document"),
                                       ([1, 2], "a JSON object"),
                                       ("{not json", "not valid JSON")])
def test_simulation_refuses_another_document(doc, words):
    with pytest.raises(SimulationError, match=words):
        Simulation.from_json(doc)


def test_simulation_refuses_the_cli_summary_and_a_broken_setup(simulation):
    with pytest.raises(SimulationError, match="no 'setup'"):
        Simulation.from_json(json.dumps(simulation.summary()))   # what olident simulate --json prints
    doc = _through_json(simulation.to_json())
    doc["setup"]["arm"] = {"m0": 1.0, "elbow": 2.0}
    with pytest.raises(SimulationError, match="not a complete olident.simulate/1 document"):
        Simulation.from_json(doc)


# -- Analysis --------------------------------------------------------------------------------------

def test_analysis_round_trips(analysis):
    doc = _through_json(analysis.to_json())
    assert doc["schema"] == "olident.analyze/1"
    loaded = Analysis.from_json(doc)
    assert loaded.summary() == analysis.summary()
    assert loaded.line == analysis.line and loaded.forcing == analysis.forcing
    with pytest.warns(DeprecationWarning, match="Analysis.text_report"):   # report(): the old name, one release
        assert loaded.text_report() == analysis.text_report() == analysis.report()
    assert loaded._repr_html_() == analysis._repr_html_()


def test_analysis_loads_what_the_cli_writes(analysis, run_cli, tmp_path):
    code, out, _ = run_cli("analyze", *TRIALS[:2], "--json")
    assert code == 0
    doc = json.loads(out)
    assert Analysis.from_json(doc).summary() == doc


def test_a_loaded_analysis_cannot_plot_or_write(analysis, tmp_path):
    loaded = Analysis.from_json(_through_json(analysis.to_json()))
    with pytest.raises(AnalysisError, match="loaded from JSON.*no time series"):
        loaded.plot()
    with pytest.raises(AnalysisError, match="loaded from JSON"):
        loaded.write(tmp_path / "out")


def test_analysis_refuses_another_document(analysis):
    with pytest.raises(AnalysisError, match="expected an olident.analyze/1 document, got schema 'olident.fit/1'"):
        Analysis.from_json({"schema": "olident.fit/1"})
    doc = _through_json(analysis.to_json())
    del doc["line"]
    with pytest.raises(AnalysisError, match="not a complete olident.analyze/1 document"):
        Analysis.from_json(doc)


# -- Report ----------------------------------------------------------------------------------------

# what Report.to_json wrote for a report of the bundled data (abridged: two inputs, three quantities)
STORED_REPORT = {
    "schema": REPORT, "olident_version": "0.0.0", "pdf": "out/bundled.pdf",
    "sections": ["1 Summary", "2 Identification", "3 The coupled model", "4 The experiment",
                 "A Where each number came from", "B Configuration"],
    "pages": 12,
    "inputs": [{"input": "data/free-vibration/run1.csv", "kind": "free-vibration", "sha256_16": "0123456789abcdef",
                "status": "ok"},
               {"input": "data/trajectory/original-1", "kind": "trajectory", "sha256_16": "fedcba9876543210",
                "status": "ok", "rig": "bench", "start_utc": "2025-01-01T00:00:00Z"}],
    "provenance": [{"name": "test mass m", "value": 6.6, "unit": "kg", "source": "argument mass_kg"},
                   {"name": "static sag", "value": 0.09, "unit": "m", "source": "argument sag_m"},
                   {"name": "operator", "value": None, "unit": "", "source": "absent"}],
    "verdicts": {"adjust1": {"experiment_mm": 1.5, "model_mm": 1.2, "difference_mm": 0.3, "allowance_mm": 0.5,
                             "agree": True}},
}


@pytest.mark.slow   # builds the PDF of the bundled trials (about 5 s); CI runs it with -m slow
def test_a_report_round_trips(tmp_path):
    rep = olident.report(TRIALS, tmp_path / "r.pdf", line=Line())   # trials only: a few seconds
    doc = _through_json(rep.to_json())
    assert doc["schema"] == REPORT and "verdicts" in doc
    loaded = Report.from_json(doc)
    assert loaded.summary() == rep.summary()
    assert loaded.text_report() == rep.text_report() and loaded._repr_html_() == rep._repr_html_()


def test_a_stored_report_round_trips():
    rep = Report.from_json(json.dumps(STORED_REPORT))
    assert rep.path == Path("out/bundled.pdf") and rep.pages == 12 and rep.data is None
    doc = _through_json(rep.to_json())
    assert {k: v for k, v in doc.items() if k != "olident_version"} == \
        {k: v for k, v in STORED_REPORT.items() if k != "olident_version"}
    again = Report.from_json(doc)
    assert again.summary() == rep.summary()
    with pytest.warns(DeprecationWarning, match="Report.text_report"):   # report(): the old name, one release
        assert again.text_report() == rep.text_report() == rep.report()
    assert "absent: operator (absent)" in rep.text_report()


def test_a_report_without_verdicts_round_trips(tmp_path):
    rep = Report(tmp_path / "r.pdf", ["1 Summary"], [{"input": "x.csv", "sha256_16": "0" * 16}], 3,
                 [{"name": "k", "value": 6468.0, "unit": "N/m", "source": "fit"}])
    loaded = Report.from_json(_through_json(rep.to_json()))
    assert loaded.summary() == rep.summary() and "verdicts" not in loaded.summary()


def test_a_loaded_report_cannot_plot():
    with pytest.raises(ReportError, match="loaded from JSON.*olident.report"):
        Report.from_json(STORED_REPORT).plot()


def test_report_refuses_another_document():
    with pytest.raises(ReportError, match="expected an olident.report/1 document, got schema 'olident.simulate/1'"):
        Report.from_json({**STORED_REPORT, "schema": "olident.simulate/1"})
    with pytest.raises(ReportError, match="not a complete olident.report/1 document"):
        Report.from_json({"schema": REPORT, "pdf": "r.pdf"})
    with pytest.raises(OlidentError):
        Report.from_json("[]")


# -- hostile documents: refused when loading, with the stage's error, or usable once loaded


def _mutations(doc: dict):
    for key in doc:
        for bad in ("x", [1], {"a": 1}, None, -1):
            yield {**doc, key: bad}


def _loads_usable_or_refuses(cls, error, doc):
    try:
        back = cls.from_json(doc)
    except error as exc:
        assert f"{cls.__name__}.from_json" in str(exc)
        return False
    back.summary(), back.text_report(), back.to_json()
    return True


def test_hostile_simulation_and_analysis_documents(simulation, analysis):
    sim_doc = json.loads(simulation.to_json())
    an_doc = json.loads(analysis.to_json())
    for doc in _mutations(sim_doc):
        _loads_usable_or_refuses(Simulation, SimulationError, doc)
    for doc in _mutations(an_doc):
        _loads_usable_or_refuses(Analysis, AnalysisError, doc)
    # the two a reviewer found loading and then failing in text_report()
    bad = json.loads(simulation.to_json())
    bad["strategies"][next(iter(bad["strategies"]))]["f0_peak_N"] = "x"
    assert not _loads_usable_or_refuses(Simulation, SimulationError, bad)
    bad = json.loads(analysis.to_json())
    bad["trials"][0] = {"a": 1}
    assert not _loads_usable_or_refuses(Analysis, AnalysisError, bad)
    deep = "[" * 100_000 + "]" * 100_000
    for cls, error in ((Simulation, SimulationError), (Analysis, AnalysisError), (Report, ReportError)):
        for hostile in (deep, "[]", "null", Path("x.json")):
            with pytest.raises(error, match=f"{cls.__name__}.from_json"):
                cls.from_json(hostile)
