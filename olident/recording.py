"""Reading measured signals: Recording folders (ARCHITECTURE §3) and plain delimited text files.

This is the only module that knows file names and formats. Everything it returns is validated:
times strictly increasing, values numeric, a few empty cells dropped with a warning. What it
cannot accept raises :class:`InputError` with a message that says what is wrong and where.
"""
from __future__ import annotations

import json
import logging
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

log = logging.getLogger(__name__)

SCHEMA = "olident.recording/1"
RUN_JSON = "run.json"
STREAMS = ("imu.csv", "laser_y.csv", "laser_x.csv", "joints.csv")
IMU_COLUMNS = ("t_s", "device_time_s", "acc_x_g", "acc_y_g", "acc_z_g", "gyro_x_dps", "gyro_y_dps",
               "gyro_z_dps", "roll_deg", "pitch_deg", "yaw_deg", "temp_c")
# Signals tried, in order, when none is named: the IMU's vertical axis, then the lasers.
DEFAULT_SIGNALS = ("acc_z_g", "distance_mm")
MAX_MISSING_FRACTION = 0.02   # more empty/NaN rows than this is refused, not silently dropped
DELIMITERS = (",", "\t", ";")
MISSING = {"", "nan", "na", "n/a", "null", "none"}
UNIT_SUFFIXES = {"g": "g", "mm": "mm", "m": "m", "s": "s", "deg": "deg", "dps": "deg/s", "v": "V",
                 "mv": "mV", "c": "degC", "n": "N", "hz": "Hz"}


class InputError(ValueError):
    """An input that cannot be processed; the message names the file, row and column."""


@dataclass(frozen=True)
class Signal:
    """One time series picked from an input, with what is known about the test."""
    source: str
    t: np.ndarray
    y: np.ndarray
    time_column: str
    signal_column: str
    unit: str
    meta: dict = field(default_factory=dict)   # mass_kg, sag_m, status… from run.json
    warnings: tuple[str, ...] = ()


def unit_of(column: str) -> str:
    """Unit from a snake_case suffix (``distance_mm`` → mm) or a parenthesised one (``Voltage ( V )``)."""
    m = re.search(r"\(\s*([^()]+?)\s*\)\s*$", column)
    if m:
        return m.group(1)
    suffix = column.rsplit("_", 1)[-1].lower() if "_" in column else ""
    return UNIT_SUFFIXES.get(suffix, "")


def read_signal(path: str | Path, time: str | None = None, signal: str | None = None,
                skip_rows: int | None = None) -> Signal:
    """Read one signal from a Recording folder or a delimited text file.

    Parameters
    ----------
    path : a Recording folder or a CSV/TSV/semicolon file with a header row.
    time, signal : column names or 0-based indices; in a Recording ``signal`` may be
        ``STREAM:COLUMN`` (``laser_x:distance_mm``).
    skip_rows : preamble lines before the header; found automatically when None.
    """
    p = Path(path)
    if not p.exists():
        raise InputError(f"{path}: no such file or folder")
    if p.is_dir():
        return _read_recording(p, str(path), time, signal)
    frame, header_line, warn = read_table(p, skip_rows)
    sig = _pick(frame, str(path), header_line, time, signal, list(warn))
    return sig


# -- Recording folders ---------------------------------------------------------------------

def read_run_json(folder: Path) -> dict:
    f = folder / RUN_JSON
    if not f.exists():
        return {}
    try:
        return json.loads(f.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{f}: not valid JSON ({exc})") from None


def recording_meta(run: dict) -> dict:
    """Mass, sag and status of a Recording from its run.json."""
    meta: dict = {}
    exp = run.get("experiment") or {}
    masses = (run.get("rig") or {}).get("masses") or {}
    mass = exp.get("load_kg", masses.get("m0_kg"))
    if mass is not None:
        meta["mass_kg"] = float(mass)
    if exp.get("sag_m") is not None:
        meta["sag_m"] = float(exp["sag_m"])
    if run.get("status"):
        meta["status"] = run["status"]
        if run["status"] == "recording" and run.get("pid") and not _alive(int(run["pid"])):
            # the recorder was killed before it could close the run: say so, keep the samples
            meta["status"] = "recording, but its recorder is gone (killed or crashed)"
    return meta


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _read_recording(folder: Path, label: str, time, signal) -> Signal:
    run = read_run_json(folder)
    meta = recording_meta(run)
    warnings = []
    if meta.get("status") and meta["status"] != "complete":
        reason = run.get("reason")
        warnings.append(f"{label}: run.json says the recording is '{meta['status']}'"
                        + (f" ({reason})" if reason else "") + "; using the samples it holds")
    streams = [s for s in STREAMS if (folder / s).exists()]
    if not streams:
        raise InputError(f"{label}: a folder, but it holds none of {', '.join(STREAMS)}")
    stream, column = None, signal
    if signal and ":" in signal:
        stream, column = signal.split(":", 1)
        stream = stream if stream.endswith(".csv") else stream + ".csv"
        if stream not in streams:
            raise InputError(f"{label}: no stream {stream}; it has {', '.join(streams)}")
    candidates = [stream] if stream else streams
    wanted = [column] if column else list(DEFAULT_SIGNALS)
    for want in wanted:
        for s in candidates:
            frame, header_line, warn = read_table(folder / s, 0)
            if want in frame.columns:
                return _pick(frame, f"{label}/{s}", header_line, time, want, warnings + list(warn), meta)
    raise InputError(f"{label}: no column {' or '.join(wanted)} in {', '.join(candidates)}; "
                     f"name one with --signal STREAM:COLUMN")


# -- Delimited text ------------------------------------------------------------------------

def _split(line: str, delim: str) -> list[str]:
    return [x.strip() for x in line.split(delim)]


def _is_number(x: str) -> bool:
    try:
        float(x)
        return True
    except ValueError:
        return False


def _sniff(lines: list[str], skip_rows: int | None) -> tuple[str, int, bool]:
    """Delimiter, lines to skip, and whether a header row follows them."""
    def delim_of(line):
        counts = {d: line.count(d) for d in DELIMITERS}
        d = max(counts, key=counts.get)
        return d if counts[d] else None

    if skip_rows is not None:
        if skip_rows >= len(lines):
            raise InputError(f"--skip-rows {skip_rows} skips the whole file ({len(lines)} lines)")
        first = lines[skip_rows]
        d = delim_of(first) or delim_of(lines[min(skip_rows + 1, len(lines) - 1)])
        if d is None:
            raise InputError(f"line {skip_rows + 1} has a single column; a time and a signal column are "
                             "needed (comma, tab or semicolon separated)")
        return d, skip_rows, not all(_is_number(x) for x in _split(first, d))
    # A header on the first line, with rows of its width below it (a bad cell is reported later).
    d0 = delim_of(lines[0])
    if d0 is not None:
        n0 = len(_split(lines[0], d0))
        below = [ln for ln in lines[1:11] if ln.strip()]
        if below and sum(len(_split(ln, d0)) == n0 for ln in below) >= 0.8 * len(below):
            return d0, 0, not all(_is_number(x) for x in _split(lines[0], d0))
    # Else a preamble: the table starts at the first line with ≥ 2 fields and numeric rows below.
    for i in range(min(len(lines), 30)):
        d = delim_of(lines[i])
        if d is None:
            continue
        n = len(_split(lines[i], d))
        nxt = [ln for ln in lines[i + 1:i + 4] if ln.strip()]
        if nxt and all(len(_split(ln, d)) == n and all(_is_number(x) or x.lower() in MISSING
                                                       for x in _split(ln, d)) for ln in nxt):
            return d, i, not all(_is_number(x) for x in _split(lines[i], d))
    d = delim_of(lines[0]) if lines else None
    if d is None:
        raise InputError("no table found: expected a header row and columns separated by comma, tab or "
                         "semicolon")
    return d, 0, True


def read_table(path: Path, skip_rows: int | None = None) -> tuple[pd.DataFrame, int, list[str]]:
    """Read a delimited file into a DataFrame of strings; returns (frame, line of first data row, warnings)."""
    try:
        text = path.read_text(errors="strict")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text file (undecodable bytes)") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    lines = text.splitlines()
    if not any(ln.strip() for ln in lines):
        raise InputError(f"{path}: the file is empty")
    try:
        delim, skip, header = _sniff(lines, skip_rows)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    try:
        frame = pd.read_csv(path, sep=delim, skiprows=skip, header=0 if header else None, dtype=str,
                            keep_default_na=False, skipinitialspace=True, skip_blank_lines=True,
                            engine="c")
    except pd.errors.ParserError as exc:
        raise InputError(f"{path}: malformed table ({exc})") from None
    except pd.errors.EmptyDataError:
        raise InputError(f"{path}: no data rows") from None
    if not header:
        frame.columns = [str(i) for i in range(frame.shape[1])]
    frame.columns = [str(c).strip() for c in frame.columns]
    first_data_line = skip + (2 if header else 1)
    warnings = [f"{path}: skipped {skip} preamble line(s)"] if skip and skip_rows is None else []
    return frame, first_data_line, warnings


def _column(frame: pd.DataFrame, key: str | None, label: str) -> str:
    cols = list(frame.columns)
    if key in cols:
        return key
    if key is not None and re.fullmatch(r"\d+", key):
        i = int(key)
        if i < len(cols):
            return cols[i]
        raise InputError(f"{label}: column index {i} out of range; the columns are "
                         + ", ".join(f"{j}: {c!r}" for j, c in enumerate(cols)))
    raise InputError(f"{label}: no column {key!r}; the columns are "
                     + ", ".join(f"{j}: {c!r}" for j, c in enumerate(cols)))


def _numeric(frame: pd.DataFrame, col: str, label: str, first_line: int) -> np.ndarray:
    raw = frame[col].astype(str).str.strip()
    missing = raw.str.lower().isin(MISSING)
    vals = pd.to_numeric(raw.where(~missing), errors="coerce")
    bad = vals.isna() & ~missing
    if bad.any():
        idx = np.flatnonzero(bad.to_numpy())
        shown = ", ".join(f"line {first_line + i}: {raw.iloc[i]!r}" for i in idx[:5])
        more = f" and {idx.size - 5} more" if idx.size > 5 else ""
        raise InputError(f"{label}: column {col!r} holds non-numeric values ({shown}{more})")
    return vals.to_numpy(float)


def _pick(frame, label, first_line, time, signal, warnings, meta=None) -> Signal:
    cols = list(frame.columns)
    if len(cols) < 2:
        raise InputError(f"{label}: only one column ({cols[0]!r}); a time and a signal column are needed")
    tcol = _column(frame, time, label) if time is not None else ("t_s" if "t_s" in cols else cols[0])
    if signal is not None:
        ycol = _column(frame, signal, label)
    else:
        others = [c for c in cols if c != tcol]
        pref = [c for c in DEFAULT_SIGNALS if c in others]
        if pref:
            ycol = pref[0]
        elif len(others) == 1:
            ycol = others[0]
        else:
            raise InputError(f"{label}: several signal columns and none named; choose one with --signal "
                             "from " + ", ".join(f"{j}: {c!r}" for j, c in enumerate(cols) if c != tcol))
    if ycol == tcol:
        raise InputError(f"{label}: the time and the signal are the same column {tcol!r}")
    t = _numeric(frame, tcol, label, first_line)
    y = _numeric(frame, ycol, label, first_line)
    if t.size == 0:
        raise InputError(f"{label}: no data rows")
    gone = ~(np.isfinite(t) & np.isfinite(y))
    if gone.any():
        idx = np.flatnonzero(gone)
        where = ", ".join(str(first_line + i) for i in idx[:5]) + (" …" if idx.size > 5 else "")
        if idx.size > max(MAX_MISSING_FRACTION * t.size, 1):
            raise InputError(f"{label}: {idx.size} of {t.size} rows have empty or NaN cells in {tcol!r} or "
                             f"{ycol!r} (lines {where}); more than {MAX_MISSING_FRACTION:.0%} is not a "
                             "few lost samples: fix the file")
        warnings.append(f"{label}: dropped {idx.size} row(s) with empty or NaN cells "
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
        raise InputError(f"{label}: column {tcol!r} must increase strictly: " + "; ".join(parts))
    return Signal(label, t, y, tcol, ycol, unit_of(ycol), dict(meta or {}), tuple(warnings))


def write_csv(path: str | Path, columns: dict[str, np.ndarray], float_format: str = "%.6f") -> Path:
    """Write columns (first one the time) as a plain comma-separated file with a header row."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(columns).to_csv(p, index=False, float_format=float_format)
    return p
