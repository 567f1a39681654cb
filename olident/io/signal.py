"""A signal as olident reads it: one time series with its columns, units and source, and the checks every reader makes before handing one out (units of time named in a header, empty cells, time stamps that repeat or go back)."""
from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from olident.common.deprecation import RenamedReport
from olident.common.figures import signal_figure
from olident.errors import InputError, shown

# Signals tried, in order, when none is named: the IMU's vertical axis, then the lasers.
DEFAULT_SIGNALS = ("acc_z_g", "distance_mm")

MAX_COLUMNS_SHOWN = 40     # a message lists at most this many column names


def _listing(cols) -> str:
    """The columns as a message lists them: numbered, quoted short, at most MAX_COLUMNS_SHOWN."""
    out = ", ".join(f"{j}: {shown(c)}" for j, c in enumerate(cols[:MAX_COLUMNS_SHOWN]))
    return out + (f" … ({len(cols):,} columns)" if len(cols) > MAX_COLUMNS_SHOWN else "")


MAX_MISSING_FRACTION = 0.02   # more empty/NaN rows than this is refused, not silently dropped


UNIT_SUFFIXES = {"g": "g", "mm": "mm", "m": "m", "s": "s", "deg": "deg", "dps": "deg/s", "v": "V",
                 "mv": "mV", "c": "degC", "n": "N", "hz": "Hz"}


@dataclass(frozen=True)
class Signal(RenamedReport):
    """One time series picked from an input, with what is known about the test: what ``olident.read`` returns.

    Attributes
    ----------
    source : str
        The file (or ``folder/stream.csv``) it was read from.
    t : numpy.ndarray
        Times [s], strictly increasing, whatever unit the file used.
    y : numpy.ndarray
        Samples, in ``unit``.
    time_column, signal_column, unit, time_unit : str
        The columns read, the samples' unit (from the header) and the time column's unit.
    meta : dict
        From a Recording's run.json: ``mass_kg``, ``sag_m``, ``status``.
    warnings : tuple of str
        What the reader had to do (skipped a preamble, dropped empty cells …).
    """
    source: str
    t: np.ndarray
    y: np.ndarray
    time_column: str
    signal_column: str
    unit: str
    meta: dict = field(default_factory=dict)   # mass_kg, sag_m, status… from run.json
    warnings: tuple[str, ...] = ()
    time_unit: str = "s"    # the unit the time column was written in; ``t`` is always in seconds
    dropped_rows: int = 0   # rows left out for an empty, NaN or infinite cell (said in ``warnings``)

    def summary(self) -> dict:
        """Where the signal came from and what it holds, as plain data (no samples)."""
        n = int(self.t.size)
        return {"source": self.source, "time_column": self.time_column, "signal": self.signal_column,
                "unit": self.unit, "time_unit": self.time_unit, "n_samples": n,
                "start_s": float(self.t[0]) if n else None, "end_s": float(self.t[-1]) if n else None,
                "median_rate_hz": float(1 / np.median(np.diff(self.t))) if n > 1 else None,
                "meta": dict(self.meta), "warnings": list(self.warnings)}

    def text_report(self) -> str:
        """A few lines saying what was read."""
        d = self.summary()
        lines = [f"{d['source']}: {d['signal']} [{d['unit'] or '?'}] against {d['time_column']} "
                 f"(read as {d['time_unit']}), {d['n_samples']} samples"]
        if d["n_samples"] > 1:
            lines.append(f"  {d['start_s']:.6g} … {d['end_s']:.6g} s, median rate {d['median_rate_hz']:.6g} Hz")
        lines += [f"  ! {w}" for w in self.warnings]
        return "\n".join(lines)

    def plot(self, ax=None):
        """The signal against time. Returns a matplotlib Figure."""
        return signal_figure(self, ax)

    def _repr_html_(self) -> str:
        import html
        return "<pre>" + html.escape(self.text_report()) + "</pre>"


def unit_of(column: str) -> str:
    """Unit from a snake_case suffix (``distance_mm`` → mm) or a parenthesised one (``Voltage ( V )``)."""
    m = re.search(r"\(\s*([^()]+?)\s*\)\s*$", column)
    if m:
        return m.group(1)
    suffix = column.rsplit("_", 1)[-1].lower() if "_" in column else ""
    return UNIT_SUFFIXES.get(suffix, "")


# Time units: the canonical name, what it is in seconds, and the spellings a header may use.
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9, "min": 60.0, "h": 3600.0}


TIME_UNIT_CHOICES = ("s", "ms", "us", "µs", "ns", "min", "h")


_TIME_ALIASES = {
    **dict.fromkeys(("s", "sec", "secs", "second", "seconds"), "s"),
    **dict.fromkeys(("ms", "msec", "msecs", "millisecond", "milliseconds"), "ms"),
    **dict.fromkeys(("us", "µs", "μs", "usec", "usecs", "microsecond", "microseconds"), "us"),
    **dict.fromkeys(("ns", "nsec", "nsecs", "nanosecond", "nanoseconds"), "ns"),
    **dict.fromkeys(("min", "mins", "minute", "minutes"), "min"),
    **dict.fromkeys(("h", "hr", "hrs", "hour", "hours"), "h"),
}


def time_unit_alias(name: str) -> str | None:
    """The canonical time unit (s, ms, us, ns, min, h) for a spelling of one, else None."""
    return _TIME_ALIASES.get(name.strip().lower())


def time_unit_of(column: str) -> str | None:
    """Time unit a column header names: ``t_ms``, ``time_ns``, ``Time ( s )``, ``time [us]``, ``t[µs]``.

    None when the header names none (``time``, ``t``, ``0``) or one that is no time unit (``t_foo``).
    """
    m = re.search(r"\(\s*([^()]+?)\s*\)\s*$", column) or re.search(r"\[\s*([^\[\]]+?)\s*\]\s*$", column)
    if m:
        return time_unit_alias(m.group(1))
    if "_" in column:
        return time_unit_alias(column.rsplit("_", 1)[-1])
    return None


_PER_SECOND = {"ms": 1e3, "us": 1e6, "ns": 1e9}


def to_seconds(t: np.ndarray, unit: str) -> np.ndarray:
    """Times in ``unit`` (canonical) to seconds; dividing by 10³ⁿ keeps 1 ms exactly 0.001 s."""
    if unit == "s":
        return t
    return t / _PER_SECOND[unit] if unit in _PER_SECOND else t * TIME_UNITS[unit]


def regular_file(p: Path, what: str = "file") -> Path:
    """``p`` if it is a regular file; a FIFO, a device or a folder is refused (reading one could hang
    or never end)."""
    import stat
    try:
        mode = os.stat(p).st_mode
    except FileNotFoundError:
        raise InputError(f"{p}: no such {what}") from None
    except OSError as exc:
        raise InputError(f"{p}: cannot read ({exc.strerror})") from None
    if not stat.S_ISREG(mode):
        kind = "a folder" if stat.S_ISDIR(mode) else "not a regular file (a FIFO, a device or a socket)"
        raise InputError(f"{p}: {kind}; give a {what}")
    return p


def _column(columns, key: str | None, label: str) -> str:
    cols = list(columns)
    if key in cols:
        return key
    if key is not None and re.fullmatch(r"\d+", key):
        i = int(key)
        if i < len(cols):
            return cols[i]
        raise InputError(f"{label}: column index {i} out of range; the columns are "
                         + _listing(cols))
    raise InputError(f"{label}: no column {shown(key)}; the columns are " + _listing(cols))


RATE_TOLERANCE = 0.01   # a sample rate given for a file with its own times must match their step to 1 %


def rate_agrees(step_s: float, rate_hz: float) -> bool:
    """Does a file's own time step agree with the sample rate given (to RATE_TOLERANCE)?"""
    return abs(step_s * rate_hz - 1.0) <= RATE_TOLERANCE


def pick_column(columns, key: str, label: str) -> str:
    """The column named ``key``, or at 0-based index ``key``; else an error listing the columns."""
    return _column(columns, key, label)


def one_column_hint(name) -> str:
    """For a file read as one column whose name holds another separator (a wrong ``sep``): say so."""
    found = [c for c in (";", ",", "\t", "|") if c in str(name)]
    if found:
        what, sep = f"{found[0]!r} in its name {shown(name)} separates", repr(found[0])
    elif re.search(r"\S\s{2,}\S", str(name)):
        what, sep = f"the runs of spaces in its name {shown(name)} separate", "space"
    else:
        return ""
    return f" (or, if {what} the columns, read it with sep={sep}, or leave sep= out to detect it)"


def choose_columns(columns, label, time, signal) -> tuple[str, str]:
    cols = list(columns)
    if len(cols) < 2:
        raise InputError(f"{label}: only one column ({shown(cols[0])}) and no time beside it: give its sample "
                         f"rate with rate_hz{one_column_hint(cols[0])}")
    # the default time: t_s, else the first column with a name (a leading delimiter's is empty)
    named = [c for c in cols if not re.fullmatch(r"(Unnamed: \d+)?", str(c).strip())] or cols
    tcol = _column(cols, time, label) if time is not None else ("t_s" if "t_s" in cols else named[0])
    if signal is not None:
        ycol = _column(cols, signal, label)
    else:
        # a header cell left empty (a trailing delimiter, "t_s,y,") names no signal
        others = [c for c in cols if c != tcol and not re.fullmatch(r"(Unnamed: \d+)?", str(c).strip())]
        pref = [c for c in DEFAULT_SIGNALS if c in others]
        if pref:
            ycol = pref[0]
        elif len(others) == 1:
            ycol = others[0]
        else:
            raise InputError(f"{label}: several signal columns and none named; choose one with signal= "
                             "from " + ", ".join(f"{j}: {shown(c)}" for j, c in enumerate(cols[:MAX_COLUMNS_SHOWN]) if c != tcol)
                             + (f" … ({len(cols)} columns)" if len(cols) > MAX_COLUMNS_SHOWN else ""))
    if ycol == tcol:
        raise InputError(f"{label}: the time and the signal are the same column {shown(tcol)}")
    return tcol, ycol


def validated_signal(label, first_line, t, y, columns: tuple[str, str], warnings, meta, time_unit) -> Signal:
    """The Signal of samples ``t``, ``y`` read from ``columns`` (time, signal) of ``label``, whose first
    data row is line ``first_line``: times converted to seconds, a few empty rows dropped (with a
    warning), repeated or backward time stamps refused with the line they are on."""
    tcol, ycol = columns
    if t.size == 0:
        raise InputError(f"{label}: no data rows")
    named = time_unit_of(tcol)
    unit = time_unit_alias(time_unit) if time_unit is not None else (named or "s")
    if time_unit is not None and named is not None and named != unit:
        warnings.append(f"{label}: column {shown(tcol)} names {named}, read as {unit} as asked (time_unit)")
    t = to_seconds(t, unit)
    gone = ~(np.isfinite(t) & np.isfinite(y))
    if gone.any():
        idx = np.flatnonzero(gone)
        where = ", ".join(str(first_line + i) for i in idx[:5]) + (" …" if idx.size > 5 else "")
        if idx.size > max(MAX_MISSING_FRACTION * t.size, 1):
            raise InputError(f"{label}: {idx.size} of {t.size} rows have empty, NaN or infinite cells in {shown(tcol)} or "
                             f"{shown(ycol)} (lines {where}); more than {MAX_MISSING_FRACTION:.0%} is not a "
                             "few lost samples: fix the file")
        warnings.append(f"{label}: dropped {idx.size} row(s) with empty, NaN or infinite cells "
                        f"(line{'s' if idx.size > 1 else ''} {where})")
        keep = ~gone
        t, y = t[keep], y[keep]
        lines = first_line + np.flatnonzero(keep)
    else:
        lines = first_line + np.arange(t.size)
    dt = np.diff(t)
    if np.any(dt <= 0):
        dup = np.flatnonzero(dt == 0)
        back = np.flatnonzero(dt < 0)
        parts = []
        if dup.size:
            i = dup[0]
            parts.append(f"{dup.size} duplicated time stamp(s), first at line {lines[i + 1]} "
                         f"(t = {t[i + 1]:g} s repeats line {lines[i]})")
        if back.size:
            i = back[0]
            parts.append(f"time goes backwards {back.size} time(s), first at line {lines[i + 1]} "
                         f"(t = {t[i + 1]:g} s after {t[i]:g} s)")
        raise InputError(f"{label}: column {shown(tcol)} must increase strictly: " + "; ".join(parts))
    if time_unit is None and named is None and dt.size and np.median(dt) >= 1:
        # a second or more per sample resolves no line above 0.5 Hz: a counter or milliseconds?
        kind = "whole numbers" if np.all(t == np.round(t)) else "values"
        raise InputError(f"{label}: time column {shown(tcol)} names no unit and holds {kind} stepping by "
                         f"{np.median(dt):g}: a sample counter or milliseconds rather than seconds? Give "
                         f"the unit with time_unit ({', '.join(TIME_UNITS)}), or name it in the header "
                         f"(t_ms, 'time [us]', 'Time (s)')")
    return Signal(label, t, y, tcol, ycol, unit_of(ycol), dict(meta or {}), tuple(warnings), unit,
                  int(gone.sum()))
