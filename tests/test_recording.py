"""Reading inputs: delimiters, preambles, columns, Recording folders and every bad input."""
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from olident.errors import InputError
from olident.io.recording import read_signal
from olident.io.signal import unit_of


def write(tmp_path, text, name="x.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def table(rows, delim=",", header=("t_s", "acc_z_g")):
    return delim.join(header) + "\n" + "\n".join(delim.join(str(v) for v in r) for r in rows) + "\n"


ROWS = [(i * 0.01, np.cos(i * 0.3)) for i in range(50)]


@settings(max_examples=30, deadline=None)
@given(delim=st.sampled_from([",", "\t", ";"]),
       values=st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=3, max_size=40))
def test_any_delimiter_round_trips(tmp_path_factory, delim, values):
    rows = [(i * 0.5, v) for i, v in enumerate(values)]
    p = write(tmp_path_factory.mktemp("d"), table(rows, delim, ("time_s", "distance_mm")))
    s = read_signal(p)
    np.testing.assert_array_equal(s.t, [r[0] for r in rows])
    np.testing.assert_allclose(s.y, [r[1] for r in rows], rtol=1e-15)
    assert (s.time_column, s.signal_column, s.unit) == ("time_s", "distance_mm", "mm")


def test_preamble_found_or_given(tmp_path):
    text = "Voltage, ChA, Run #1\nTime ( s )\tVoltage ( V )\n" + "\n".join(f"{10 * t:.1f}\t{v}" for t, v in ROWS)
    p = write(tmp_path, text, "s.txt")
    auto = read_signal(p)
    assert auto.signal_column == "Voltage ( V )" and auto.unit == "V" and auto.t.size == 50
    assert any("preamble" in w for w in auto.warnings)
    given_ = read_signal(p, skip_rows=1)
    np.testing.assert_array_equal(given_.y, auto.y)
    headerless = read_signal(p, skip_rows=2)  # the table without its header: columns by index
    assert headerless.time_column == "0" and headerless.signal_column == "1"
    np.testing.assert_array_equal(headerless.y, auto.y)


def test_columns_by_name_or_index_and_defaults(tmp_path):
    rows = [(r[0], 1.0, r[1], 2.0) for r in ROWS]
    p = write(tmp_path, table(rows, header=("t_s", "acc_x_g", "acc_z_g", "temp_c")))
    assert read_signal(p).signal_column == "acc_z_g"  # the IMU's vertical axis by default
    assert read_signal(p, signal="1").signal_column == "acc_x_g"
    assert read_signal(p, time="t_s", signal="temp_c").unit == "degC"
    with pytest.raises(InputError, match=r"no column 'acc_y_g'; the columns are 0: 't_s', 1: 'acc_x_g'"):
        read_signal(p, signal="acc_y_g")
    with pytest.raises(InputError, match="column index 9 out of range"):
        read_signal(p, signal="9")


def test_ambiguous_signal_lists_the_columns(tmp_path):
    p = write(tmp_path, table([(r[0], 1, 2) for r in ROWS], header=("t", "a", "b")))
    with pytest.raises(InputError, match=r"several signal columns.*1: 'a', 2: 'b'"):
        read_signal(p)


def test_missing_file_and_empty_file(tmp_path):
    with pytest.raises(InputError, match="no such file or folder"):
        read_signal(tmp_path / "nope.csv")
    with pytest.raises(InputError, match="empty"):
        read_signal(write(tmp_path, "\n\n"))
    # one column is a signal alone: refused without a sample rate, read with one
    with pytest.raises(InputError, match=r"one column \('t'\) and no time beside it: give its sample rate"):
        read_signal(write(tmp_path, "t\n1\n2\n3\n"))
    s = read_signal(write(tmp_path, "t\n1\n2\n3\n"), rate_hz=10)
    assert list(s.t) == [0.0, 0.1, 0.2] and list(s.y) == [1, 2, 3]


def test_non_numeric_value_names_line_and_column(tmp_path):
    rows = list(ROWS)
    rows[7] = (rows[7][0], "0.5x")
    with pytest.raises(InputError, match=r"column 'acc_z_g' holds non-numeric values \(line 9: '0.5x'\)"):
        read_signal(write(tmp_path, table(rows)))


def test_a_few_nans_are_dropped_with_a_warning_many_are_refused(tmp_path):
    rows = [(r[0], "" if i == 10 else r[1]) for i, r in enumerate(ROWS * 1)]
    s = read_signal(write(tmp_path, table(rows)))
    assert s.t.size == 49 and any("dropped 1 row" in w and "line 12" in w for w in s.warnings)
    many = [(r[0], "nan" if i % 5 == 0 else r[1]) for i, r in enumerate(ROWS)]
    with pytest.raises(InputError, match=r"10 of 50 rows have empty, NaN or infinite cells"):
        read_signal(write(tmp_path, table(many), "m.csv"))


def test_duplicated_and_backwards_time_stamps(tmp_path):
    dup = list(ROWS)
    dup[20] = (dup[19][0], dup[20][1])
    with pytest.raises(InputError, match=r"duplicated time stamp\(s\), first at line 22"):
        read_signal(write(tmp_path, table(dup)))
    back = list(ROWS)
    back[30], back[31] = back[31], back[30]
    with pytest.raises(InputError, match=r"time goes backwards 1 time\(s\), first at line 33"):
        read_signal(write(tmp_path, table(back), "b.csv"))


def test_ragged_rows_are_a_clear_error(tmp_path):
    text = table(ROWS).replace("\n0.1,", "\n0.1,1,2,", 1)
    with pytest.raises(InputError, match="malformed table"):
        read_signal(write(tmp_path, text))


def test_binary_file_is_refused(tmp_path):
    p = tmp_path / "b.csv"
    p.write_bytes(b"\xff\xfe\x00\x81" * 100)
    with pytest.raises(InputError, match="not a text file"):
        read_signal(p)


def recording(tmp_path, run=None, streams=None):
    d = tmp_path / "rec"
    d.mkdir()
    if run is not None:
        (d / "run.json").write_text(run if isinstance(run, str) else json.dumps(run))
    for name, text in (streams or {}).items():
        (d / name).write_text(text)
    return d


def test_recording_folder_gives_signal_mass_and_sag(tmp_path):
    imu = table([(r[0], 0.0, r[1]) for r in ROWS], header=("t_s", "device_time_s", "acc_z_g"))
    laser = table(ROWS, header=("t_s", "distance_mm"))
    run = {"schema": "olident.recording/1", "status": "complete",
           "experiment": {"kind": "free-vibration", "load_kg": 6.6, "sag_m": 0.09}}
    d = recording(tmp_path, run, {"imu.csv": imu, "laser_y.csv": laser})
    s = read_signal(d)
    assert s.signal_column == "acc_z_g" and s.meta["mass_kg"] == 6.6 and s.meta["sag_m"] == 0.09
    assert s.source.endswith("imu.csv") and not s.warnings
    s2 = read_signal(d, signal="laser_y:distance_mm")
    assert s2.unit == "mm" and s2.source.endswith("laser_y.csv")
    with pytest.raises(InputError, match="no stream laser_x.csv"):
        read_signal(d, signal="laser_x:distance_mm")


def test_recording_status_and_fallback_mass(tmp_path):
    run = {"status": "interrupted", "reason": "Ctrl-C", "rig": {"masses": {"m0_kg": 6.4}}}
    d = recording(tmp_path, run, {"laser_y.csv": table(ROWS, header=("t_s", "distance_mm"))})
    s = read_signal(d)
    assert s.meta["mass_kg"] == 6.4 and s.signal_column == "distance_mm"
    assert any("'interrupted' (Ctrl-C)" in w for w in s.warnings)


def test_bad_recordings(tmp_path):
    with pytest.raises(InputError, match="not valid JSON"):
        read_signal(recording(tmp_path, "{oops", {"imu.csv": table(ROWS)}))
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(InputError, match="holds none of imu.csv"):
        read_signal(empty)


@pytest.mark.parametrize("col,unit", [("distance_mm", "mm"), ("acc_z_g", "g"), ("Voltage ( V )", "V"),
                                      ("gyro_x_dps", "deg/s"), ("signal", "")])
def test_unit_of(col, unit):
    assert unit_of(col) == unit
