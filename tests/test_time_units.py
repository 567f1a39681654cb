"""Time units: read from the header (t_ms, 'Time ( s )', 'time [us]'…), given with --time-unit, or refused
as ambiguous; and the fit options that are refused before anything is read."""
import json

import numpy as np
import pytest

from olident.errors import InputError
from olident.io.recording import read_signal
from olident.io.signal import time_unit_of

from .conftest import SAMPLES

FS = 1000.0     # Hz
F_N = 5.0       # Hz, the decay below
ZETA = 0.02


def decay(n=4000, seed=0):
    """A 5 Hz damped cosine sampled at 1 kHz, with a little noise: (time in s, signal)."""
    t = np.arange(n) / FS
    wn = 2 * np.pi * F_N
    y = np.exp(-ZETA * wn * t) * np.cos(wn * np.sqrt(1 - ZETA ** 2) * t)
    return t, y + np.random.default_rng(seed).normal(0, 0.005, n)


def write(tmp_path, header, stamps, y, name="d.csv", fmt="{:.10g}", delim=","):
    p = tmp_path / name
    p.write_text(delim.join(header) + "\n"
                 + "".join(f"{fmt.format(a)}{delim}{b:.6f}\n" for a, b in zip(stamps, y)))
    return p


@pytest.mark.parametrize("column,unit", [
    ("t_s", "s"), ("t_ms", "ms"), ("t_us", "us"), ("time_ns", "ns"), ("device_time_s", "s"),
    ("Time (s)", "s"), ("Time ( ms )", "ms"), ("time [us]", "us"), ("t[µs]", "us"), ("t [μs]", "us"),
    ("Time (sec)", "s"), ("t_min", "min"), ("elapsed [h]", "h"), ("TIME_MS", "ms"),
    ("time", None), ("t", None), ("0", None), ("t_foo", None), ("time (V)", None), ("time_m", None)])
def test_time_unit_of_a_header(column, unit):
    assert time_unit_of(column) == unit


SCALES = {"s": 1.0, "ms": 1e3, "us": 1e6, "ns": 1e9, "min": 1 / 60, "h": 1 / 3600}


@pytest.mark.parametrize("column,unit", [("t_ms", "ms"), ("time [us]", "us"), ("Time (s)", "s"),
                                         ("Time ( ms )", "ms"), ("t[µs]", "us"), ("time_ns", "ns"),
                                         ("t_min", "min")])
def test_header_unit_gives_seconds(tmp_path, column, unit):
    t, y = decay(n=500)
    stamps = t * SCALES[unit] if unit in ("min", "h") else np.arange(t.size) * (SCALES[unit] / FS)
    s = read_signal(write(tmp_path, (column, "acc_z_g"), stamps, y, fmt="{:.17g}"))
    assert s.time_unit == unit and s.time_column == column
    np.testing.assert_allclose(np.diff(s.t), 1 / FS, rtol=1e-6)
    np.testing.assert_allclose(s.t, t, atol=1e-9)
    assert not s.warnings   # a unit the header names is explicit: nothing to warn about


def test_integer_milliseconds_are_exact_seconds(tmp_path):
    t, y = decay(n=2000)
    s = read_signal(write(tmp_path, ("t_ms", "distance_mm"), np.arange(t.size), y, fmt="{:d}"))
    np.testing.assert_array_equal(s.t, np.arange(t.size) / 1000.0)   # 1 ms is exactly 0.001 s
    assert s.unit == "mm"


def test_fit_of_a_millisecond_record_finds_5_hz(run_cli, tmp_path):
    t, y = decay()
    p = write(tmp_path, ("t_ms", "acc_z_g"), np.arange(t.size), 1 + y, fmt="{:d}")
    code, out, err = run_cli("fit", p, "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["params"]["f_n"]["value"] == pytest.approx(F_N, rel=0.01)
    assert d["time_column"] == "t_ms" and d["time_unit"] == "ms"
    assert not any("unit" in w for w in d["warnings"])


def test_seconds_are_recorded_in_the_json(run_cli):
    code, out, err = run_cli("fit", SAMPLES[0], "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["time_column"] == "t_s" and d["time_unit"] == "s"
    keys = list(d)
    assert keys.index("time_unit") == keys.index("time_column") + 1


def test_a_unitless_counter_is_refused_as_ambiguous(tmp_path, run_cli):
    t, y = decay()
    p = write(tmp_path, ("time", "acc_z_g"), np.arange(t.size), y, fmt="{:d}")
    with pytest.raises(InputError, match=r"time column 'time' names no unit.*time_unit"):
        read_signal(p)
    code, _, err = run_cli("fit", p)
    assert code == 1 and "--time-unit" in err and "'time'" in err and "Traceback" not in err
    # the same counter without a header (column "0"), and one under a name that is no unit
    headerless = tmp_path / "h.csv"
    headerless.write_text("".join(f"{i},{v:.6f}\n" for i, v in enumerate(y)))
    with pytest.raises(InputError, match=r"time column '0' names no unit.*time_unit"):
        read_signal(headerless)
    with pytest.raises(InputError, match="time_unit"):
        read_signal(write(tmp_path, ("t_foo", "acc_z_g"), np.arange(t.size), y, "f.csv", fmt="{:d}"))


def test_unitless_fractional_seconds_and_named_whole_seconds_are_accepted(tmp_path):
    t, y = decay(n=300)
    s = read_signal(write(tmp_path, ("time", "acc_z_g"), t, y))
    assert s.time_unit == "s" and not s.warnings
    np.testing.assert_allclose(s.t, t, atol=1e-12)
    whole = read_signal(write(tmp_path, ("t_s", "acc_z_g"), np.arange(300), y, "w.csv", fmt="{:d}"))
    assert whole.time_unit == "s" and whole.t[-1] == 299.0   # the header says seconds: no doubt


def test_time_unit_overrides_the_header(tmp_path, run_cli):
    t, y = decay()
    p = write(tmp_path, ("time", "acc_z_g"), np.arange(t.size), 1 + y, fmt="{:d}")
    s = read_signal(p, time_unit="ms")
    assert s.time_unit == "ms" and not s.warnings
    np.testing.assert_allclose(np.diff(s.t), 0.001, rtol=1e-9)
    assert read_signal(p, time_unit="µs").time_unit == "us"
    np.testing.assert_allclose(read_signal(p, time_unit="µs").t[1], 1e-6)
    code, out, err = run_cli("fit", p, "--time-unit", "ms", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["time_unit"] == "ms" and d["params"]["f_n"]["value"] == pytest.approx(F_N, rel=0.01)
    # against a header that names another unit: the option wins, and the disagreement is noted
    q = write(tmp_path, ("t_s", "acc_z_g"), np.arange(t.size), 1 + y, "q.csv", fmt="{:d}")
    s = read_signal(q, time_unit="ms")
    assert s.t[1] == 0.001 and any("'t_s' names s, read as ms" in w for w in s.warnings)
    with pytest.raises(InputError, match="time unit 'fortnight' is not one of"):
        read_signal(q, time_unit="fortnight")


def test_monotonic_check_speaks_seconds_after_conversion(tmp_path):
    t, y = decay(n=100)
    stamps = np.arange(100)
    stamps[50] = stamps[49]
    with pytest.raises(InputError, match=r"duplicated time stamp\(s\), first at line 52 \(t = 0.049 s"):
        read_signal(write(tmp_path, ("t_ms", "acc_z_g"), stamps, y, fmt="{:d}"))


@pytest.mark.parametrize("option,value", [
    ("--mass", "0"), ("--mass", "nan"), ("--mass", "inf"), ("--mass", "-3"), ("--sag", "0"), ("--sag", "nan"),
    ("--mass-sd", "nan"), ("--mass-sd", "inf"), ("--mass-sd", "-0.1"), ("--skip-rows", "-5"),
    ("--start", "nan"), ("--start", "inf"), ("--end", "nan"), ("--end", "-inf"), ("--time-unit", "fortnight")])
def test_bad_fit_options_exit_2(run_cli, option, value):
    code, out, err = run_cli("fit", SAMPLES[0], f"{option}={value}")
    assert code == 2, (code, err)
    assert option in err and not out and "Traceback" not in err


def test_edge_values_of_the_options_are_accepted(run_cli):
    code, out, err = run_cli("fit", SAMPLES[0], "--mass", 6.6, "--mass-sd", 0, "--skip-rows", 0,
                             "--start", 1.5, "--end", 4.0, "--time-unit", "s", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["mass_kg"] == 6.6 and d["window"]["start_s"] == 1.5 and d["time_unit"] == "s"


def test_unitless_fractional_steps_of_one_or_more_are_refused(tmp_path):
    # 0.5, 1.5, 2.5 …: milliseconds with half-sample stamps, not seconds (a 1 s step resolves no line)
    from olident.io.recording import InputError, read_signal
    p = tmp_path / "half.csv"
    t = np.arange(2000) + 0.5
    p.write_text("time,y\n" + "".join(f"{a},{np.sin(a / 50):.5f}\n" for a in t))
    with pytest.raises(InputError, match="time_unit"):
        read_signal(p)
    assert read_signal(p, time_unit="ms").t[1] - read_signal(p, time_unit="ms").t[0] == pytest.approx(1e-3)


def test_a_trailing_delimiter_names_no_signal(tmp_path):
    from olident.io.recording import read_signal
    p = tmp_path / "trail.csv"
    p.write_text("t_s,y_mm,\n" + "".join(f"{i / 100},{np.sin(i / 10):.5f},\n" for i in range(500)))
    s = read_signal(p)
    assert s.signal_column == "y_mm" and s.t.size == 500


def test_a_quoted_header_with_the_delimiter_inside_is_one_column(tmp_path):
    # "time, s" holds a comma inside quotes: a header cell, not a preamble line (no sample lost)
    p = tmp_path / "q.csv"
    p.write_text('"time, s",y\n' + "".join(f"{i / 100},{np.sin(i / 10):.5f}\n" for i in range(400)))
    s = read_signal(p)
    assert s.time_column == "time, s" and s.t.size == 400 and s.t[0] == 0.0
