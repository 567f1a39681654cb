"""`olident report` as a document a lab signs: every input number has a source (run.json or an
option) or is absent and said to be; the summary answers first; tables match the stages' JSON to
the printed precision; no glyph outside the margins; fonts embedded; an outline of every section;
page n of N; A4 and letter; byte-identical for identical inputs."""
import json
import shutil

import pdfplumber
import pypdf
import pytest

import olident
from olident.constants import G

from .conftest import ROOT, SAMPLES

TRIALS = sorted((ROOT / "data" / "trajectory").iterdir())
MM = 72 / 25.4
MARGIN = 15 * MM   # docs/report.md: nothing closer than 15 mm to the paper's edge


def text_of(pdf) -> str:
    return "\n".join(page.extract_text() for page in pypdf.PdfReader(pdf).pages)


def rows_of(pdf, page_no: int) -> list[list[str]]:
    """The words of one page grouped into lines (top to bottom), as a reader sees the table rows."""
    with pdfplumber.open(pdf) as doc:
        words = doc.pages[page_no].extract_words(keep_blank_chars=False, use_text_flow=False)
    lines: dict = {}
    for w in words:
        lines.setdefault(round(w["top"]), []).append(w)
    return [[w["text"] for w in sorted(ws, key=lambda w: w["x0"])] for _, ws in sorted(lines.items())]


def as_printed(cell: str, value: float) -> bool:
    """The cell shows ``value`` rounded to the decimals the cell has."""
    d = len(cell.split(".")[1]) if "." in cell else 0
    return abs(float(cell) - value) <= 0.5 * 10.0 ** -d * (1 + 1e-9)


def summary_rows(pdf) -> dict:
    rows = {}
    for r in rows_of(pdf, 1):   # the summary's table is the first on the page with these rows
        if r and r[0] in ("ωn", "fn", "ζ", "k", "c"):
            rows.setdefault(r[0], r)
    return rows


@pytest.fixture(scope="module")
def bundled(tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "bundled.pdf"
    return olident.report([*SAMPLES, *TRIALS], out, mass_kg=6.6, sag_m=0.09)


def test_the_document_has_its_sections_in_contents_and_outline_and_page_n_of_n(bundled):
    reader = pypdf.PdfReader(bundled.path)
    titles = [o.title for o in reader.outline]
    assert titles == bundled.sections and len(titles) == 6
    assert [t.split(maxsplit=1)[1] for t in titles] == [
        "Summary", "Identification of the line", "The rigid–flexible coupled model", "The experiment",
        "Where each number came from", "Configuration"]
    n = len(reader.pages)
    assert n == bundled.pages
    for i, page in enumerate(reader.pages, 1):
        assert f"page {i} of {n}" in page.extract_text()
    first = reader.pages[0].extract_text()
    assert "Contents" in first and all(t.split(maxsplit=1)[1] in first for t in titles)
    from matplotlib.figure import Figure
    assert isinstance(bundled.plot(), Figure)   # the model section's runs, not a new simulation on defaults
    # the summary comes first, right after the title page
    assert reader.pages[1].extract_text().lstrip().startswith("1 Summary") or "1 Summary" in reader.pages[1].extract_text()[:40]


@pytest.mark.slow   # pdfplumber reads every glyph of two reports: 7 s
def test_no_glyph_lies_outside_the_margins(bundled, tmp_path):
    letter = olident.report([SAMPLES[0], TRIALS[0]], tmp_path / "letter.pdf", mass_kg=6.6, paper="letter")
    for pdf, size in ((bundled.path, (595.3, 841.9)), (letter.path, (612, 792))):
        with pdfplumber.open(pdf) as doc:
            for page in doc.pages:
                assert (round(page.width, 1), round(page.height, 1)) == pytest.approx(size, abs=0.2)
                assert page.chars, "a page without text"
                for c in page.chars:
                    assert c["x0"] >= MARGIN - 0.5 and c["x1"] <= page.width - MARGIN + 0.5, (pdf.name, page.page_number, c["text"])
                    assert c["top"] >= MARGIN - 0.5 and c["bottom"] <= page.height - MARGIN + 0.5, (pdf.name, page.page_number, c["text"])


def _frame_content(page):
    """(top, bottom) of what the page holds inside its text frame: glyphs, rules and the figures'
    drawing, not the running header and footer in the margins."""
    from olident.reporting.document import FRAME
    top, bottom = FRAME["top"], page.height - FRAME["bottom"]
    objs = [o for o in page.chars + page.lines + page.rects + page.curves
            if o["top"] >= top - 1 and o["bottom"] <= bottom + 1]
    return top, bottom, max((o["bottom"] for o in objs), default=top)


def test_no_page_but_the_last_is_left_half_empty(bundled):
    """A figure or table that does not fit the rest of a page moves on, but never leaves more than
    half of the page's frame blank behind it (a figure shrinks to end the page instead; a heading's
    page break asks for a quarter)."""
    with pdfplumber.open(bundled.path) as doc:
        for page in doc.pages[:-1]:
            top, bottom, lowest = _frame_content(page)
            assert lowest - top >= 0.5 * (bottom - top), (page.page_number, round((lowest - top) / (bottom - top), 2))


def test_a_figure_that_nearly_fits_ends_its_page_instead_of_leaving_it_half_empty(tmp_path):
    """Text down to 45 % of the page, then a figure asked at 55 % of it with its caption: shrunk
    (to no less than 60 %) it ends the first page; at its full size it would leave that page more
    than half empty."""
    import matplotlib.pyplot as plt
    from reportlab.lib.pagesizes import A4

    from olident.reporting.document import Writer
    w = Writer(A4, "test")
    for i in range(13):
        w.para(f"Line {i}: " + "words that fill the line of a paragraph, " * 3)
    fig, ax = plt.subplots(figsize=(7, 5))
    ax.plot([0, 1], [0, 1])
    w.figure(fig, "A figure of 55 % of the page.", height_frac=0.55)
    w.heading("After")
    w.para("The text after the figure.")
    pages = w.build(tmp_path / "f.pdf", "t")
    plt.close(fig)
    with pdfplumber.open(tmp_path / "f.pdf") as doc:
        top, bottom, lowest = _frame_content(doc.pages[0])
        assert lowest - top >= 0.8 * (bottom - top), round((lowest - top) / (bottom - top), 2)
        assert pages == 2 and "The text after the figure." in doc.pages[1].extract_text()


def test_no_heading_ends_a_page(bundled):
    """A section's heading stands on the page of its first table, figure or paragraph."""
    headings = {t for t in bundled.sections}
    with pdfplumber.open(bundled.path) as doc:
        for page in doc.pages[:-1]:
            lines = [" ".join(r) for r in rows_of(bundled.path, page.page_number - 1)]
            body = [ln for ln in lines if not ln.startswith("olident report —") and "page " not in ln]
            last = body[-1] if body else ""
            assert not any(last.replace(" ", "") == h.replace(" ", "") for h in headings), (page.page_number, last)


def test_a_tables_number_columns_have_one_format(bundled):
    """Fixed decimals down a column of one quantity (the same decimals for all its cells, so the
    points line up), or e-notation for all of it when one cell needs it; never both."""
    from olident.reporting.document import number, uniform_columns
    rows = [[number(0.02, 2)], [number(0.003665, 2)], [number(None, 2)], [number(12.5, 2)]]
    assert [r[0] for r in uniform_columns(rows, [True])] == ["0.0200", "0.0037", "—", "12.5000"]
    rows = [[number(0.02, 2)], [number(3.2e-9, 2)]]
    assert [r[0] for r in uniform_columns(rows, [True])] == ["2.000e-02", "3.200e-09"]
    rows = [[number(31.3, 4)], [number(0.0303, 5)]]        # two quantities, each its own decimals
    assert [r[0] for r in uniform_columns(rows, [True])] == ["31.3000", "0.03030"]


def test_every_font_is_embedded(bundled):
    reader = pypdf.PdfReader(bundled.path)
    seen = 0
    for page in reader.pages:
        stack = [page["/Resources"]]
        while stack:   # page fonts, and the fonts of the figures laid in as form XObjects
            res = stack.pop().get_object()
            for font in (res.get("/Font") or {}).values():
                font = font.get_object()
                if font.get("/Subtype") == "/Type3":   # glyphs drawn by the font's own procedures
                    seen += 1
                    continue
                desc = font.get("/FontDescriptor")
                if desc is None and "/DescendantFonts" in font:
                    desc = font["/DescendantFonts"][0].get_object().get("/FontDescriptor")
                assert desc is not None, font.get("/BaseFont")
                desc = desc.get_object()
                assert any(k in desc for k in ("/FontFile", "/FontFile2", "/FontFile3")), font.get("/BaseFont")
                seen += 1
            for xo in (res.get("/XObject") or {}).values():
                xo = xo.get_object()
                if "/Resources" in xo:
                    stack.append(xo["/Resources"])
    assert seen > 10


def test_the_identified_line_matches_fit_json_to_the_printed_precision(bundled, run_cli):
    code, out, _ = run_cli("fit", *SAMPLES, "--mass", 6.6, "--json")
    agg = json.loads(out)[-1]["params"]
    rows = summary_rows(bundled.path)
    for sym, key in (("ωn", "omega_n"), ("ζ", "zeta"), ("k", "k"), ("c", "c")):
        a = agg[key]
        value, low, high = rows[sym][2:5]
        assert as_printed(value, a["value"]) and as_printed(low, a["ci95"][0]) and as_printed(high, a["ci95"][1]), \
            (sym, rows[sym], a)
        # printed to two significant digits of the interval's half-width: the precision is the data's
        half = (a["ci95"][1] - a["ci95"][0]) / 2
        d = len(value.split(".")[1]) if "." in value else 0
        assert 10.0 ** -d <= half < 10.0 ** (2 - d), (sym, value, half)


@pytest.mark.slow   # several seconds; CI runs it with -m slow
def test_every_cell_of_the_strategy_table_matches_analyze_json(bundled, run_cli, tmp_path):
    code, out, _ = run_cli("fit", *SAMPLES, "--mass", 6.6, "--json")
    fit_json = tmp_path / "fit.json"
    fit_json.write_text(out)
    code, out, err = run_cli("analyze", *TRIALS, "--line", fit_json, "--json")
    assert code == 0, err
    doc = json.loads(out)
    rows = {r[0]: r for r in rows_of(bundled.path, 1) if r and r[0] in doc["strategies"]}
    assert set(rows) == set(doc["strategies"])
    for s, v in doc["strategies"].items():
        imp = doc["improvement"].get(s)
        want = [s, str(v["trials"])]
        for src in ("error", "model_error"):
            want += [f"{v[src][k]['mean']:.2f}" for k in ("max_mm", "mean_mm", "rmse_mm")]
            want.append(f"{imp[src]['ratio']:.2f}" if imp else "—")
        assert rows[s] == want


def test_each_strategy_has_one_verdict_line_citing_the_figure(bundled):
    text = text_of(bundled.path)
    for s, v in bundled.summary()["verdicts"].items():
        word = "agree" if v["agree"] else "disagree"
        assert f"{s}: experiment and model {word} within the error budget" in text
        assert f"{v['difference_mm']:.2f} mm" in text
    assert text.count("(Figure 5)") == 3 and "Figure 5." in text
    first = pypdf.PdfReader(bundled.path).pages[0].extract_text()
    assert all(i["sha256_16"] in first for i in bundled.inputs)   # the title page lists the inputs, hashed


@pytest.mark.slow   # several seconds; CI runs it with -m slow
def test_a_non_paper_mass_and_sag_show_and_give_their_k_and_c(tmp_path):
    rep = olident.report(SAMPLES[:2], tmp_path / "m12.pdf", mass_kg=12.0, mass_sd_kg=0.05, sag_m=0.04)
    text = text_of(rep.path)
    fits = [olident.fit(s, mass_kg=12.0) for s in SAMPLES[:2]]
    k = sum(f.params["k"].value for f in fits) / 2
    c = sum(f.params["c"].value for f in fits) / 2
    rows = summary_rows(rep.path)
    assert as_printed(rows["k"][2], k) and as_printed(rows["c"][2], c)
    assert f"{12.0 * G / 0.04:.0f}" in text          # the static m·g/sag of these numbers, not the paper's 719
    prov = {q["name"]: q for q in rep.provenance}
    assert prov["test mass m"]["value"] == 12.0 and prov["test mass m"]["source"] == "option --mass"
    assert prov["static sag of the test mass"]["value"] == 0.04
    assert prov["mass standard uncertainty σm"]["value"] == 0.05
    assert "6.6" not in text.replace("6.6 kg load", "")   # no paper mass anywhere


@pytest.mark.slow   # several seconds; CI runs it with -m slow
def test_a_csv_without_a_mass_gives_no_k_or_c_and_says_why(tmp_path):
    rep = olident.report(SAMPLES[:2], tmp_path / "nomass.pdf")
    text = text_of(rep.path)
    assert "no test mass" in text
    paper_k = olident.fit(SAMPLES[0], mass_kg=6.6).params["k"].value
    assert f"{paper_k:.1f}" not in text and "k [N/m]" in text
    k_row = next(r for r in rows_of(rep.path, 1) if r and r[0] == "k")
    assert k_row[2:5] == ["—", "—", "—"]
    assert "Not computed" in text          # no line, so no model
    assert {q["name"]: q["value"] for q in rep.provenance}["test mass m"] is None
    from olident.errors import ReportError
    with pytest.raises(ReportError, match="no model section"):
        rep.plot()


@pytest.mark.slow   # several seconds; CI runs it with -m slow
def test_a_recordings_run_json_is_the_source_of_its_mass_sag_and_geometry(tmp_path):
    fv = tmp_path / "fv"
    fv.mkdir()
    shutil.copy(SAMPLES[0], fv / "imu.csv")
    run = json.loads((TRIALS[0] / "run.json").read_text())
    run["experiment"] = {"kind": "free-vibration", "load_kg": 12.0, "sag_m": 0.04}
    run["rig"]["masses"]["m0_kg"] = 12.0
    run["operator"], run["notes"] = "A. Lab", "span 3, after re-tensioning"
    run["streams"] = {"imu.csv": {"rows": 10}}
    (fv / "run.json").write_text(json.dumps(run))
    rep = olident.report([fv], tmp_path / "rec.pdf")
    prov = {q["name"]: q for q in rep.provenance}
    assert prov["test mass m"]["value"] == 12.0 and prov["test mass m"]["source"] == "run.json of fv"
    assert prov["mass m0"]["value"] == 12.0 and prov["mass m0"]["source"] == "run.json of fv"
    text = text_of(rep.path)
    assert "A. Lab" in text and "span 3, after re-tensioning" in text
    assert f"{12.0 * G / 0.04:.0f}" in text


def test_trials_without_a_line_leave_the_experiment_out_and_say_why(tmp_path):
    rep = olident.report(TRIALS[:2], tmp_path / "t.pdf")
    text = text_of(rep.path)
    assert "trajectory trials need a line" in text and "--line" in text


@pytest.mark.slow   # several seconds; CI runs it with -m slow
def test_identical_inputs_give_identical_bytes(run_cli, tmp_path, monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1765584000")
    a, b = tmp_path / "a.pdf", tmp_path / "b.pdf"
    assert run_cli("report", SAMPLES[0], TRIALS[0], "--mass", 6.6, "--out", a)[0] == 0
    assert run_cli("report", SAMPLES[0], TRIALS[0], "--mass", 6.6, "--out", b)[0] == 0
    assert a.read_bytes() == b.read_bytes()
    assert "2025-12-13 00:00 UTC" in text_of(a)


def test_bad_inputs_and_options(run_cli, tmp_path):
    code, _, err = run_cli("report", tmp_path / "missing", "--out", tmp_path / "x.pdf")
    assert code == 1 and "no such file" in err
    j = tmp_path / "other.json"
    j.write_text('{"schema": "something/1"}')
    code, _, err = run_cli("report", j, "--out", tmp_path / "x.pdf")
    assert code == 1 and "not the JSON of olident" in err
    for args, words in ((["--mass", "-1"], "--mass must be a finite number"),
                        (["--mass-sd", "0.1"], "--mass-sd needs --mass"),
                        (["--title", ""], "title must be one line")):
        code, _, err = run_cli("report", SAMPLES[0], "--out", tmp_path / "x.pdf", *args)
        assert code == 2 and words in err and "Traceback" not in err, err
    code, _, err = run_cli("report", SAMPLES[0], "--paper", "a5")
    assert code == 2 and "invalid choice" in err
    assert not (tmp_path / "x.pdf").exists()
