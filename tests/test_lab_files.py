"""Files written the way labs write them: separators, decimal commas, no header, comment lines, one
column and no time (a sample rate given), LabVIEW's spreadsheet files with their leading tab.

Each file holds a generated decay with a known truth; a file read right gives the estimate of the
same samples written as a plain CSV (to the digits printed: the same numbers parsed), and that is
within 3 standard errors of the truth (a fit at the bound: a miss at 3 sd has odds of 0.3 %, and
the seeds are fixed). A file read wrong fails these, or the error asserted.
"""
from __future__ import annotations

import argparse
import ast
import json
import math
import re

import numpy as np
import pytest

from olident.cli import build_parser
from olident.sim import synthetic

from .conftest import ROOT

F_HZ, ZETA = 1.5, 0.05          # a teaching lab's mass on a spring: 100 Hz, a few seconds
WN = 2 * math.pi * F_HZ / math.sqrt(1 - ZETA ** 2)


def _decay(fs=100.0, seconds=6.0, seed=3, snr=30.0, f_hz=F_HZ, zeta=ZETA):
    t, y, _ = synthetic.decay(fs_hz=fs, duration_s=seconds, f_hz=f_hz, zeta=zeta, snr_db=snr, amplitude=12.0,
                              offset=0.0, seed=seed)
    return t, y


def _fit(run_cli, *args):
    code, out, err = run_cli("fit", *args, "--json")
    assert code == 0, err
    return json.loads(out)


def _plain(tmp_path, t, y, run_cli):
    p = tmp_path / "plain.csv"
    p.write_text("t_s,y\n" + "".join(f"{a:.2f},{b:.4f}\n" for a, b in zip(t, y)))
    return _fit(run_cli, p)


def _same_fit(doc, ref, wn=WN):
    a, b = doc["params"]["omega_n"], ref["params"]["omega_n"]
    assert a["value"] == pytest.approx(b["value"], rel=1e-9), (a, b)
    assert abs(a["value"] - wn) < 3 * a["stderr"], (a, wn)


def test_a_teaching_labs_semicolon_file_with_decimal_commas_and_no_header(tmp_path, run_cli):
    t, y = _decay(seconds=2.5)                                # 250 rows at 100 Hz
    p = tmp_path / "feder.csv"
    p.write_text("".join(f"{a:.2f};{b:.4f}\n".replace(".", ",") for a, b in zip(t, y)))
    doc = _fit(run_cli, p)
    _same_fit(doc, _plain(tmp_path, t, y, run_cli))
    assert any("decimal comma" in w for w in doc["warnings"])
    assert doc["time_column"] == "0" and doc["signal"] == "1"
    # forced to a decimal point, its cells are refused with the hint to the option that reads them
    code, _, err = run_cli("fit", p, "--decimal", ".")
    assert code == 1 and "decimal comma: give --decimal ," in err, err


def test_a_tab_file_with_decimal_commas_and_a_german_header(tmp_path, run_cli):
    t, y = _decay()
    p = tmp_path / "messung.txt"
    p.write_text("Zeit [s]\tWeg [mm]\n" + "".join(f"{a:.2f}\t{b:.4f}\n".replace(".", ",") for a, b in zip(t, y)))
    doc = _fit(run_cli, p)
    _same_fit(doc, _plain(tmp_path, t, y, run_cli))
    assert doc["signal"] == "Weg [mm]" and doc["time_column"] == "Zeit [s]"


def test_runs_of_spaces_comment_lines_and_a_header(tmp_path, run_cli):
    t, y = _decay()
    p = tmp_path / "scope.dat"
    p.write_text("# oscilloscope export\n% channel 1\n  time      disp\n"
                 + "".join(f"  {a:8.2f}  {b:10.4f}\n" for a, b in zip(t, y)))
    doc = _fit(run_cli, p)
    _same_fit(doc, _plain(tmp_path, t, y, run_cli))
    assert doc["signal"] == "disp"


def test_a_headerless_one_column_labview_file_at_10_khz_needs_and_takes_a_sample_rate(tmp_path, run_cli):
    # LabVIEW's "Write To Spreadsheet File": no LabVIEW header, a leading tab on every line
    _, y = _decay(fs=10_000.0, seconds=1.5, f_hz=440.0, zeta=0.002, snr=25.0)
    p = tmp_path / "fork.lvm"
    p.write_text("".join(f"\t{v:.5f}\n" for v in y))
    code, _, err = run_cli("fit", p)
    assert code == 1 and "give its sample rate with --rate" in err, err
    a = _fit(run_cli, p, "--rate", 10_000)
    b = _fit(run_cli, p, "--dt", 1e-4)
    wn = 2 * math.pi * 440.0 / math.sqrt(1 - 0.002 ** 2)
    assert abs(a["params"]["omega_n"]["value"] - wn) < 3 * a["params"]["omega_n"]["stderr"]
    assert b["params"]["omega_n"]["value"] == pytest.approx(a["params"]["omega_n"]["value"], rel=1e-9)
    assert any("no LabVIEW measurement header" in w for w in a["warnings"])


def test_a_labview_tab_file_whose_names_hold_spaces_keeps_them(tmp_path, run_cli):
    # a tab before every field, header included, and names with spaces: the empty first column is
    # no time, and the names are kept (read as runs of spaces they were split apart, and lost)
    t, y = _decay()
    p = tmp_path / "panel.txt"
    p.write_text("\tTime (s)\tForce (N)\n" + "".join(f"\t{a:.2f}\t{b:.4f}\n" for a, b in zip(t, y)))
    doc = _fit(run_cli, p)
    assert doc["time_column"] == "Time (s)" and doc["signal"] == "Force (N)"
    _same_fit(doc, _plain(tmp_path, t, y, run_cli))


def test_a_units_row_under_the_header_and_a_preamble_of_key_value_lines(tmp_path, run_cli):
    # "Time;Accel" then "s;g": the units go into the names (the time's unit is read from there);
    # a preamble of "key: value" lines (some with commas) is skipped, not taken for the header
    t, y = _decay()
    p = tmp_path / "units.csv"
    p.write_text("Time;Accel\nms;g\n" + "".join(f"{1000 * a:.1f};{b:.4f}\n".replace(".", ",") for a, b in zip(t, y)))
    doc = _fit(run_cli, p)
    assert doc["time_column"] == "Time [ms]" and doc["signal"] == "Accel [g]"
    _same_fit(doc, _plain(tmp_path, t, y, run_cli))
    q = tmp_path / "pre.txt"
    q.write_text("Lab: XYZ\nSample rate: 100 Hz\nOperator: Bob, Alice\nDate: 2026-12-22\n\nTime\tAccel\n"
                 + "".join(f"{a:.2f}\t{b:.4f}\n" for a, b in zip(t, y)))
    doc = _fit(run_cli, q)
    assert doc["time_column"] == "Time" and doc["signal"] == "Accel"
    _same_fit(doc, _plain(tmp_path, t, y, run_cli))


def test_headerless_columns_none_of_them_a_time(tmp_path, run_cli):
    t, y = _decay()
    rng = np.random.default_rng(5)
    p = tmp_path / "three.csv"      # three channels, none increasing: every column is a signal
    p.write_text("".join(f"{rng.normal():.4f},{b:.4f},{rng.normal():.4f}\n" for b in y))
    code, _, err = run_cli("fit", p)
    assert code == 1 and "--rate" in err and "--signal" in err and "no column is a time" in err, err
    code, _, err = run_cli("fit", p, "--rate", 100)
    assert code == 1 and "choose the signal with --signal" in err, err
    doc = _fit(run_cli, p, "--rate", 100, "--signal", 1)
    _same_fit(doc, _plain(tmp_path, t, y, run_cli))


def test_the_layout_options_override_what_the_head_suggests(tmp_path, run_cli):
    t, y = _decay()
    p = tmp_path / "plain-sc.txt"
    p.write_text("".join(f"{a:.2f};{b:.4f}\n" for a, b in zip(t, y)))
    ref = _fit(run_cli, p)
    assert _fit(run_cli, p, "--sep", ";", "--decimal", ".", "--no-header")["params"] == ref["params"]
    code, _, err = run_cli("fit", p, "--sep", "tab")            # the wrong separator: one column, no time
    assert code == 1 and "one column" in err, err
    code, _, err = run_cli("fit", p, "--sep", ";", "--decimal", ";")
    assert code == 2 and "--decimal" in err                      # not a decimal mark at all
    code, _, err = run_cli("fit", p, "--sep", "|")
    assert code == 2 and "choose , ; tab or space" in err
    code, _, err = run_cli("fit", p, "--rate", 100, "--time", 0)
    assert code == 1 and "not both" in err, err
    code, _, err = run_cli("fit", p, "--rate", -5)
    assert code == 1 and "--rate must be a positive number" in err, err


def test_a_sample_rate_for_another_format_and_for_a_long_log(tmp_path, run_cli):
    import pyarrow as pa
    import pyarrow.parquet as pq
    t, y = _decay()
    pq.write_table(pa.table({"y": y}), tmp_path / "one.parquet")
    doc = _fit(run_cli, tmp_path / "one.parquet", "--rate", 100)
    assert abs(doc["params"]["omega_n"]["value"] - WN) < 3 * doc["params"]["omega_n"]["stderr"]
    # a monitoring log of one headerless column: two plucks found with the time from --rate
    quiet = np.random.default_rng(9).normal(0, 0.01, 2000)
    log = np.concatenate([quiet, y, quiet, y, quiet])
    p = tmp_path / "log.txt"
    p.write_text("".join(f"{v:.4f}\n" for v in log))
    code, out, err = run_cli("fit", p, "--events", "--rate", 100, "--json")
    assert code == 0, err
    docs = json.loads(out)                 # one document per log
    starts = [e["start_s"] for e in docs[0]["events"]]
    assert len(starts) == 2 and abs(starts[0] - 20.0) < 1.0 and abs(starts[1] - (40.0 + t.size / 100)) < 1.0


def _options() -> set[str]:
    p = build_parser()
    opts = {o for a in p._actions for o in a.option_strings}
    sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    for sp in sub.choices.values():
        opts |= {o for a in sp._actions for o in a.option_strings}
    return opts


def test_every_flag_a_message_suggests_exists():
    """Every ``--flag`` written in olident's strings (messages, hints, help) is an option of the
    command line, and so is every flag the messages' parameter names are turned into: no message
    suggests an option that does not exist (one once said "pass the separator explicitly")."""
    from olident.commands.common import FLAGS, KEYWORDS, LITERALS
    opts = _options()
    written = {}
    for f in (ROOT / "olident").rglob("*.py"):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                for m in re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", node.value):
                    written.setdefault(m, f.name)
    assert len(written) > 40          # the scan sees the messages at all
    missing = {k: v for k, v in written.items() if k not in opts}
    assert not missing, missing
    assert not {v for v in (*FLAGS.values(), *KEYWORDS.values(), *LITERALS.values())} - opts


def test_what_a_hostile_review_found_reads_right_or_is_refused(tmp_path, run_cli):
    """Each of these gave a wrong answer with exit 0, or could not be read at all, before."""
    t, y = _decay()
    ref = _plain(tmp_path, t, y, run_cli)
    # a decimal comma's thousands mark is a point: 1.234,5 mg; it was read as 1.2345
    p = tmp_path / "thousands.csv"
    p.write_text("t_s;acc_mg\n" + "".join(f"{a:.2f};{1000 * b:,.2f}\n".replace(",", "_").replace(".", ",")
                                        .replace("_", ".") for a, b in zip(t, y)))
    same = tmp_path / "mg.csv"            # the same digits, plainly written
    same.write_text("t_s,acc_mg\n" + "".join(f"{a:.2f},{1000 * b:.2f}\n" for a, b in zip(t, y)))
    _same_fit(_fit(run_cli, p, "--decimal", ","), _fit(run_cli, same))
    # a rate never replaces the times a file holds: refused when it disagrees, the file's own when not
    plain = tmp_path / "plain.csv"
    code, _, err = run_cli("fit", plain, "--rate", 50)
    assert code == 1 and "steps by 0.01 s (100 Hz), not the --rate given (50 Hz)" in err, err
    assert _fit(run_cli, plain, "--rate", 100)["params"] == ref["params"]
    # one column of decimal-comma numbers, under a one-word header or none: not two integer columns
    (tmp_path / "pt.csv").write_text("acc\n" + "".join(f"{b + 20:.6f}\n" for b in y))
    points = _fit(run_cli, tmp_path / "pt.csv", "--rate", 100)
    for name, head in (("dc1.csv", "acc\n"), ("dc0.csv", "")):
        q = tmp_path / name
        q.write_text(head + "".join(f"{b + 20:.6f}\n".replace(".", ",") for b in y))
        _same_fit(_fit(run_cli, q, "--rate", 100), points)
    # a blank line among samples timed by the rate is a lost sample, not a shift of all that follow
    lines = [f"{b:.4f}\n" for b in y]
    (tmp_path / "gap.txt").write_text("acc\n" + "".join(lines[:300]) + "\n" + "".join(lines[301:]))
    (tmp_path / "nan.txt").write_text("acc\n" + "".join(lines[:300]) + "nan\n" + "".join(lines[301:]))
    a, b = _fit(run_cli, tmp_path / "gap.txt", "--rate", 100), _fit(run_cli, tmp_path / "nan.txt", "--rate", 100)
    assert a["params"] == b["params"]
    # Excel's quoted cells may share the comma as separator and decimal mark
    q = tmp_path / "excel.csv"
    q.write_text('"t_s","y"\n' + "".join(f'"{a:.2f}","{b:.4f}"\n'.replace(".", ",") for a, b in zip(t, y)))
    _same_fit(_fit(run_cli, q, "--decimal", ","), ref)
    # --format lvm on a spreadsheet .lvm: said, and how to read it
    (tmp_path / "s.lvm").write_text("".join(f"\t{b:.4f}\n" for b in y))
    code, _, err = run_cli("fit", tmp_path / "s.lvm", "--format", "lvm", "--rate", 100)
    assert code == 1 and "no LabVIEW measurement header" in err and "without --format" in err, err


def test_a_second_hostile_review_space_aligned_names_a_wrong_sep_thousands_and_json_flags(tmp_path, run_cli):
    """A header aligned by runs of spaces whose names hold single spaces gives those names (and the
    unit in them), not a headerless read; a --sep that leaves one column says which separator the
    name holds; a thousands separator is named as such; the JSON's warnings say flags, as the text does."""
    t, y = _decay()
    ref = _plain(tmp_path, t, y, run_cli)
    p = tmp_path / "aligned.txt"
    p.write_text(f"{'Time (s)':>12}  {'Disp (mm)':>12}\n" + "".join(f"{a:12.2f}  {b:12.4f}\n" for a, b in zip(t, y)))
    doc = _fit(run_cli, p)
    assert (doc["signal"], doc["time_column"], doc["unit"]) == ("Disp (mm)", "Time (s)", "mm"), doc
    _same_fit(doc, ref)
    semi = tmp_path / "semi.csv"
    semi.write_text("t_s;y\n" + "".join(f"{a:.2f};{b:.4f}\n" for a, b in zip(t, y)))
    code, _, err = run_cli("fit", semi, "--sep", ",")
    assert code == 1 and "--sep ';'" in err and "leave --sep out" in err, err
    th = tmp_path / "th.csv"
    th.write_text("t_s,y\n" + "".join(f'{a:.2f},"{1000 * b:,.1f}"\n' for a, b in zip(t, y)))
    code, _, err = run_cli("fit", th)
    assert code == 1 and "thousands separator (','" in err, err
    # a second mode 19 dB down: its warning says how to fit it, as a flag
    tt = np.arange(0, 10, 0.005)
    yy = np.exp(-0.3 * tt) * (np.cos(2 * np.pi * 3 * tt) + 0.3 * np.cos(2 * np.pi * 7.3 * tt)) \
        + np.random.default_rng(1).normal(0, 0.002, tt.size)
    two = tmp_path / "two.csv"
    two.write_text("t_s,y\n" + "".join(f"{a:.3f},{b:.5f}\n" for a, b in zip(tt, yy)))
    warns = _fit(run_cli, two)["warnings"]
    assert any("--modes 2" in w for w in warns) and not any(re.search(r"\bmodes=|\bstart_s\b", w) for w in warns), warns
