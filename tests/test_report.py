"""`olident report`: the PDF opens, holds every section, says what the stages said, and is
byte-identical for identical inputs."""
import json

import pypdf
import pytest

from .conftest import ROOT, SAMPLES

TRIALS = sorted((ROOT / "data" / "trajectory").iterdir())


def text_of(pdf):
    return "\n".join(page.extract_text() for page in pypdf.PdfReader(pdf).pages)


def test_report_of_the_bundled_data(run_cli, tmp_path):
    out = tmp_path / "r.pdf"
    code, stdout, err = run_cli("report", *SAMPLES, *TRIALS, "--out", out)
    assert code == 0, err
    text = text_of(out)
    for title in ("olident report", "1. Identification of the line", "2. The rigid–flexible coupled model",
                  "3. The experiment", "Table 3", "Table 4", "Appendix: configuration", "ωn", "ζ",
                  "Rig: simulated 2 m bench", "Recorded: 2026", "ζ and ωn against amplitude", "rigid vs flexible"):
        assert title in text, title
    # the numbers are those of the stages' own JSON
    code, fit_json, _ = run_cli("fit", *SAMPLES, "--mass", 6.6, "--json")
    agg = json.loads(fit_json)[-1]["params"]
    assert f"{agg['k']['value']:.6g}" in text and f"{agg['zeta']['value']:.6g}" in text
    code, an_json, _ = run_cli("analyze", *TRIALS, "--json")
    for t in json.loads(an_json)["trials"]:
        assert f"{t['error']['mean_mm']:.2f}" in text


def test_identical_inputs_give_identical_bytes(run_cli, tmp_path, monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1765584000")
    a, b = tmp_path / "a.pdf", tmp_path / "b.pdf"
    assert run_cli("report", *SAMPLES[:2], "--out", a)[0] == 0
    assert run_cli("report", *SAMPLES[:2], "--out", b)[0] == 0
    assert a.read_bytes() == b.read_bytes()


def test_free_vibration_only_still_builds(run_cli, tmp_path):
    out = tmp_path / "fv.pdf"
    code, _, err = run_cli("report", SAMPLES[0], "--out", out)
    assert code == 0, err
    assert "No trajectory trial among the inputs" in text_of(out)


def test_bad_inputs(run_cli, tmp_path):
    code, _, err = run_cli("report", tmp_path / "missing", "--out", tmp_path / "x.pdf")
    assert code == 1 and "no such file" in err
    j = tmp_path / "other.json"
    j.write_text('{"schema": "something/1"}')
    code, _, err = run_cli("report", j, "--out", tmp_path / "x.pdf")
    assert code == 1 and "not the JSON of olident" in err
