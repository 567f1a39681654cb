"""The fast reader on long files: the values it returns, and the errors of the slow reader behind it
(line and column of a bad cell, ragged rows, dropped empty cells) wherever in the file they are."""
import numpy as np
import pytest

from olident.io import delimited, recording
from olident.io.recording import InputError, read_signal

N = 200_000
FIRST = 2   # the line of the first data row under a one-line header


@pytest.fixture(scope="module")
def columns():
    rng = np.random.default_rng(42)
    t = np.arange(N) / 500.0 + rng.uniform(0, 1e-4, N)        # uneven stamps, strictly increasing
    return {"t_s": t, "acc_x_g": rng.normal(0, 0.01, N), "acc_z_g": 1 + rng.normal(0, 0.2, N),
            "temp_c": rng.uniform(20, 30, N)}


@pytest.fixture(scope="module")
def base_rows(columns):
    """The file's cells as strings, row by row (formatted once: tests spoil copies of single rows)."""
    return [tuple("%.9g" % v for v in row) for row in zip(*columns.values())]


def cells(base_rows, spoil=None):
    """A copy of the rows with some cells replaced: spoil = {(row, column): text}."""
    rows = list(base_rows)
    for (i, j), v in (spoil or {}).items():
        r = list(rows[i])
        r[j] = v
        rows[i] = tuple(r)
    return rows


def write(path, header, rows, delim=","):
    path.write_text(delim.join(header) + "\n" + "".join(delim.join(r) + "\n" for r in rows))
    return path


def parsed(rows, j):
    return np.array([float(r[j]) for r in rows])


def test_long_file_values_are_what_was_written(tmp_path, columns, base_rows):
    rows = base_rows
    p = write(tmp_path / "long.csv", list(columns), rows)
    s = read_signal(p)
    assert (s.time_column, s.signal_column, s.t.size) == ("t_s", "acc_z_g", N)
    np.testing.assert_allclose(s.t, parsed(rows, 0), rtol=1e-15, atol=0)
    np.testing.assert_allclose(s.y, parsed(rows, 2), rtol=1e-15, atol=0)
    np.testing.assert_allclose(s.y, columns["acc_z_g"], rtol=1e-8)     # %.9g: nine digits kept
    assert s.t.flags.writeable and s.y.flags.writeable and not s.warnings
    # another column picked by index, not next to the time
    r = read_signal(p, time="0", signal="3")
    assert r.signal_column == "temp_c" and r.unit == "degC"
    np.testing.assert_allclose(r.y, parsed(rows, 3), rtol=1e-15)


def test_time_column_after_the_signal_column(tmp_path, base_rows):
    rows = [(r[2], r[0]) for r in base_rows]
    s = read_signal(write(tmp_path / "swap.csv", ["acc_z_g", "t_s"], rows))
    assert s.time_column == "t_s" and s.signal_column == "acc_z_g"
    np.testing.assert_allclose(s.t, parsed(rows, 1), rtol=1e-15)
    np.testing.assert_allclose(s.y, parsed(rows, 0), rtol=1e-15)


@pytest.mark.parametrize("delim", ["\t", ";"])
def test_long_file_with_preamble_and_other_delimiters(tmp_path, base_rows, delim):
    rows = [(r[0], r[2]) for r in base_rows]
    p = tmp_path / "pre.txt"
    p.write_text("Logger 7, channel A\nstarted 2025-05-01\n" + f"t_s{delim}acc_z_g\n"
                 + "".join(delim.join(r) + "\n" for r in rows))
    s = read_signal(p)
    assert s.t.size == N and any("skipped 2 preamble line(s)" in w for w in s.warnings)
    np.testing.assert_allclose(s.y, parsed(rows, 1), rtol=1e-15)


@pytest.mark.parametrize("where,column", [(150_000, 2), (N - 1, 0), (3, 2)])
def test_a_bad_cell_anywhere_names_its_line_and_column(tmp_path, columns, base_rows, where, column):
    rows = cells(base_rows, {(where, column): "0.5x"})
    name = list(columns)[column]
    with pytest.raises(InputError, match=rf"column '{name}' holds non-numeric values "
                                         rf"\(line {FIRST + where}: '0.5x'\)"):
        read_signal(write(tmp_path / "bad.csv", list(columns), rows))


def test_a_bad_cell_in_a_column_not_read_is_no_error(tmp_path, columns, base_rows):
    rows = cells(base_rows, {(1234, 3): "sensor fault"})
    s = read_signal(write(tmp_path / "unused.csv", list(columns), rows))
    np.testing.assert_allclose(s.y, parsed(rows, 2), rtol=1e-15)


@pytest.mark.parametrize("extra", [",9.9", ",", ",1,2"])
def test_a_ragged_row_deep_in_the_file_is_reported_with_its_line(tmp_path, columns, base_rows, extra):
    where = 190_000                        # past the first block the row widths are checked in
    rows = cells(base_rows, {(where, 3): base_rows[where][3] + extra})
    with pytest.raises(InputError, match=rf"malformed table .*line {FIRST + where}\b"):
        read_signal(write(tmp_path / "ragged.csv", list(columns), rows))


def test_a_ragged_row_in_a_quoted_file_is_reported(tmp_path, columns, base_rows):
    rows = [[f'"{c}"' for c in r] for r in base_rows[:5000]]
    p = write(tmp_path / "q.csv", [f'"{c}"' for c in columns], rows)
    s = read_signal(p)
    assert s.t.size == 5000 and s.signal_column == "acc_z_g"
    rows[4000][-1] += ',"1"'
    with pytest.raises(InputError, match=rf"malformed table .*line {FIRST + 4000}\b"):
        read_signal(write(tmp_path / "q.csv", [f'"{c}"' for c in columns], rows))


def test_missing_cells_are_dropped_with_a_warning_naming_the_lines(tmp_path, columns, base_rows):
    expected = parsed(base_rows, 2)
    spoilt = {1000: "", 50_000: "NaN", 120_000: "n/a", 199_000: "null"}
    rows = cells(base_rows, {**{(i, 2): v for i, v in spoilt.items()}, (77_000, 0): "nan"})
    p = write(tmp_path / "gaps.csv", list(columns), rows)
    s = read_signal(p)
    lines = sorted(FIRST + i for i in [*spoilt, 77_000])
    assert s.t.size == N - 5
    assert [w for w in s.warnings if "dropped 5 row(s)" in w and "lines " + ", ".join(map(str, lines)) in w]
    keep = np.setdiff1d(np.arange(N), [*spoilt, 77_000])
    np.testing.assert_allclose(s.y, expected[keep], rtol=1e-15)


def test_spellings_only_the_slow_reader_knows_give_the_same_result(tmp_path, base_rows, monkeypatch):
    rows = [[r[0], r[2]] for r in base_rows[:20_000]]
    rows[500][1] = "nAn"        # MISSING is case-blind; the fast reader's na_values are not
    rows[900][1] = " NULL "
    p = write(tmp_path / "odd.csv", ["t_s", "acc_z_g"], rows)
    calls = []
    slow = delimited.read_strings
    monkeypatch.setattr(recording, "read_strings", lambda table: calls.append(1) or slow(table))
    s = read_signal(p)
    assert calls and s.t.size == 20_000 - 2 and any("lines 502, 902" in w for w in s.warnings)
    calls.clear()
    rows[500][1], rows[900][1] = "", "nan"
    f = read_signal(write(tmp_path / "even.csv", ["t_s", "acc_z_g"], rows))
    assert not calls   # the plain file never reads its cells as text
    np.testing.assert_array_equal(s.t, f.t)
    np.testing.assert_array_equal(s.y, f.y)


def test_a_recording_stream_reads_its_column_fast(tmp_path, columns, base_rows):
    d = tmp_path / "rec"
    d.mkdir()
    write(d / "imu.csv", list(columns), base_rows)
    s = read_signal(d)
    assert s.source.endswith("imu.csv") and s.signal_column == "acc_z_g" and s.t.size == N
    np.testing.assert_allclose(s.y, parsed(base_rows, 2), rtol=1e-15)
    write(d / "imu.csv", list(columns), cells(base_rows, {(600, 2): "?"}))
    with pytest.raises(InputError, match=r"imu.csv: column 'acc_z_g' holds non-numeric values \(line 602: '\?'\)"):
        read_signal(d)


def test_sniffing_reads_the_head_only(tmp_path, base_rows, monkeypatch):
    rows = [(r[0], r[2]) for r in base_rows]
    p = write(tmp_path / "h.csv", ["t_s", "acc_z_g"], rows)
    seen = []
    head = delimited._head
    monkeypatch.setattr(delimited, "_head", lambda path, skip: seen.append(head(path, skip)) or seen[-1])
    assert read_signal(p).t.size == N
    assert len(seen[0]) <= delimited.HEAD_LINES
    # a preamble longer than the head, given with --skip-rows, is still skipped
    q = tmp_path / "longpre.csv"
    q.write_text("".join(f"note {i}\n" for i in range(300)) + "t_s,acc_z_g\n"
                 + "".join(",".join(r) + "\n" for r in rows[:1000]))
    assert read_signal(q, skip_rows=300).t.size == 1000
    with pytest.raises(InputError, match=r"skip_rows 5000 skips the whole file \(1301 lines\)"):
        read_signal(q, skip_rows=5000)


def test_text_then_binary_bytes_is_not_a_text_file(tmp_path, base_rows):
    rows = [(r[0], r[2]) for r in base_rows[:10_000]]
    p = tmp_path / "tail.csv"
    p.write_bytes((("t_s,acc_z_g\n" + "".join(",".join(r) + "\n" for r in rows)).encode()
                   + b"\xff\xfe\x00\x81" * 50))
    with pytest.raises(InputError, match="not a text file"):
        read_signal(p)


def test_many_blank_lines_are_an_empty_file(tmp_path):
    p = tmp_path / "blank.csv"
    p.write_text("\n" * 5000 + "  \n")
    with pytest.raises(InputError, match="the file is empty"):
        read_signal(p)


def test_old_mac_line_ends(tmp_path, base_rows):
    rows = [(r[0], r[2]) for r in base_rows[:3000]]
    p = tmp_path / "cr.csv"
    p.write_bytes(("t_s,acc_z_g\r" + "".join(",".join(r) + "\r" for r in rows)).encode())
    s = read_signal(p)
    np.testing.assert_allclose(s.y, parsed(rows, 1), rtol=1e-15)
