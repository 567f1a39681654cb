"""RecordedRun (what ``olident.record`` returns) as a JSON document: to_json, from_json, and the
documents from_json refuses."""
import json

import pytest

from olident.acquisition.record import RecordedRun, record
from olident.io.schemas import RECORDED_RUN
from olident.errors import RecordError


def test_a_short_simulated_recording_round_trips_through_json(tmp_path):
    r = record(tmp_path / "run", rig="sim", duration_s=1.5)
    text = r.to_json()                           # JSON text, as every result's to_json
    doc = json.loads(text)
    assert doc["schema"] == RECORDED_RUN and doc["status"] == r.status and doc["run"]["schema"] == "olident.recording/1"
    back = RecordedRun.from_json(json.loads(text))
    assert back.summary() == r.summary()
    assert back.folder == r.folder and back.status == r.status
    assert RecordedRun.from_json(text).summary() == r.summary()   # its JSON text reads back too
    with pytest.warns(DeprecationWarning, match="RecordedRun.text_report"):   # the former name, kept one release
        assert back.text_report() == r.text_report() == r.report()
    assert f"{r.folder}: {r.status}" in r.text_report() and "imu.csv" in r.text_report()


def test_a_built_run_round_trips_without_a_recording(tmp_path):
    r = RecordedRun(tmp_path, "degraded", {"schema": "olident.recording/1", "status": "degraded",
                                           "streams": {"imu.csv": {"rows": 3, "gaps": 0}}, "reason": None})
    assert RecordedRun.from_json(r.to_json()) == r


@pytest.mark.parametrize("doc, match", [
    ({"schema": "olident.recording/1", "status": "complete"},
     r"schema is 'olident.recording/1', expected 'olident.recorded-run/1'"),
    ({"folder": "x", "status": "complete", "run": {}}, r"schema is None, expected 'olident.recorded-run/1'"),
    ({"schema": "olident.recorded-run/2", "folder": "x", "status": "complete", "run": {}}, "schema is"),
    ({"schema": "olident.recorded-run/1", "folder": "x", "status": 3, "run": []}, "needs status, run"),
    ([1, 2], "must be a JSON object"),
    ("{not json", "not valid JSON"),
])
def test_a_document_of_another_schema_is_refused_clearly(doc, match):
    with pytest.raises(RecordError, match=match):
        RecordedRun.from_json(doc)
