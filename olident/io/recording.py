"""Reading measured signals: Recording folders (docs/formats.md) and plain delimited text files.

This is the only module that knows file names and formats. Everything it returns is validated:
times in seconds (from the unit the header names, ``t_ms``, ``Time (s)``, ``time [us]``, or the
caller gives) and strictly increasing, values numeric, a few empty cells dropped with a warning.
What it cannot accept raises ``InputError`` with a message that says what is wrong and where.

Reading is fast and O(N) in memory: the delimiter, preamble and header are sniffed from the file's
head, the two columns wanted are parsed as float64 by pandas' C parser, and only when that fails
(a non-numeric cell, a ragged row, undecodable bytes) is the file read again as text, slowly, to
say which line and column are at fault.
"""
from __future__ import annotations

import csv
import logging
import os
import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd

from olident.errors import InputError, ParameterError, shown
from olident.io import budget
from olident.io import formats as readers
from olident.io.coverage import stream_coverage
from olident.io.schemas import RUN, load_json, validate
from olident.io.signal import (
    DEFAULT_SIGNALS,
    TIME_UNIT_CHOICES,
    Signal,
    choose_columns,
    regular_file,
    time_unit_alias,
    validated_signal,
)

log = logging.getLogger(__name__)

# The Recording format (docs/formats.md), its only home: the recorder writes these, the readers read them.
RUN_JSON = "run.json"
IMU_CSV, LASER_X_CSV, LASER_Y_CSV, JOINTS_CSV = "imu.csv", "laser_x.csv", "laser_y.csv", "joints.csv"
CAN_CSV = "can.csv"                                # every CAN frame, python-can's CSV logger
PLAN_CSV, DESIRED_CSV = "plan.csv", "desired.csv"  # trajectory trials: the commanded plan, the desired path
STREAMS = (IMU_CSV, LASER_Y_CSV, LASER_X_CSV, JOINTS_CSV)
EXTRA_IMU = re.compile(r"^imu-WT5[35][0-9]{8}\.csv$")   # further sensors on one listener, by device ID


def imu_stream_of(device_id: str) -> str:
    """The stream of a second (third …) WT901WIFI on one listener: ``imu-<ID>.csv``."""
    return f"imu-{device_id}.csv"
IMU_COLUMNS = ("t_s", "device_time_s", "acc_x_g", "acc_y_g", "acc_z_g", "gyro_x_dps", "gyro_y_dps",
               "gyro_z_dps", "roll_deg", "pitch_deg", "yaw_deg", "temp_c")
LASER_COLUMNS = ("t_s", "distance_mm")
JOINT_COLUMNS = ("t_s", "theta2_deg", "theta3_deg")
# when olident drives the joints: t_s is the instant each command went out, beside the measured angles
JOINT_DRIVE_COLUMNS = ("t_s", "theta2_deg", "theta3_deg", "theta2_cmd_deg", "theta3_cmd_deg")
PLAN_COLUMNS = ("t_s", "theta2_deg", "theta3_deg")


DESIRED_COLUMNS = ("t_s", "x_mm", "y_mm")
DELIMITERS = (",", "\t", ";")
MISSING = {"", "nan", "na", "n/a", "null", "none"}
# The fast reader's spelling of MISSING (pandas matches na_values exactly); other cases fall back.
NA_VALUES = sorted({v for m in MISSING for v in (m, m.upper(), m.capitalize(), m.title())} | {"NaN"})
HEAD_BYTES = 64 * 1024   # the delimiter, preamble and header are sniffed from the file's head only
HEAD_LINES = 200
SCAN_BLOCK = 1 << 22     # bytes per block when checking every row's field count


def read_signal(path: str | Path, time: str | None = None, signal: str | None = None,
                skip_rows: int | None = None, time_unit: str | None = None, fmt: str | None = None) -> Signal:
    """Read one signal from a Recording folder, a delimited text file or a file of another format.

    Parameters
    ----------
    path : str or Path
        A Recording folder, a CSV/TSV/semicolon file with a header row, or a LabVIEW ``.lvm``, NI
        ``.tdms``, MATLAB ``.mat``, HDF5 (``.h5``), Parquet, Feather or WAV file (``olident.io.formats``).
    time, signal : str, optional
        Column names or 0-based indices; in a Recording ``signal`` may be ``STREAM:COLUMN``
        (``laser_x:distance_mm``); in a TDMS file ``GROUP/CHANNEL``, in HDF5 ``/path/to/dataset``.
    skip_rows : int, optional
        Preamble lines before the header; found automatically when None.
    time_unit : str, optional
        The time column's unit (s, ms, us, µs, ns, min, h), overriding the one its header names
        (``t_ms``, ``Time (s)``, ``time [us]``). Times are returned in seconds.
    fmt : str, optional
        The file's format (``olident.io.formats.FORMATS``), overriding its extension.

    Returns
    -------
    Signal

    Raises
    ------
    InputError
        The file cannot be read as a signal; the message names the file, line and column.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise ParameterError(f"path must be a file or folder path, not {type(path).__name__}")
    p = Path(path)
    if skip_rows is not None and skip_rows < 0:
        raise InputError(f"skip_rows must be 0 or more, not {skip_rows}")
    if time_unit is not None and time_unit_alias(time_unit) is None:
        raise InputError(f"time unit {shown(time_unit)} is not one of {', '.join(TIME_UNIT_CHOICES)}")
    if not p.exists():
        raise InputError(f"{path}: no such file or folder")
    if p.is_dir():
        return _read_recording(p, str(path), time, signal, time_unit)
    kind = readers.format_of(p, fmt)
    if kind != "csv":
        return readers.read(p, kind, time, signal, time_unit)
    table = open_table(p, skip_rows)
    return _signal(table, str(path), time, signal, list(table.warnings), None, time_unit)


# -- Recording folders ---------------------------------------------------------------------

MAX_RUN_JSON_BYTES = 16 << 20


def inside(folder: Path, name: str, what: str = "file") -> Path:
    """The file ``name`` of a Recording, refused unless it resolves inside ``folder`` (run.json is
    input like any other: it must not point a reader at /etc or ../../ anything)."""
    p = (folder / name)
    try:
        real, root = p.resolve(strict=True), folder.resolve(strict=True)
    except FileNotFoundError:
        raise InputError(f"{folder}: run.json names {shown(name)}, which does not exist") from None
    if root != real.parent and root not in real.parents:
        raise InputError(f"{folder}: run.json names {shown(name)}, which is outside the Recording folder")
    return regular_file(real, what)


def read_run_json(folder: Path) -> dict:
    """A Recording's run.json, validated: an object whose fields readers use have the right types and
    ranges (finite, positive lengths and masses, plain file names inside the folder)."""
    f = folder / RUN_JSON
    if not f.exists() and not f.is_symlink():
        return {}
    inside(folder, RUN_JSON, "run.json")   # a run.json linked from elsewhere is not this Recording's
    doc = load_json(f, "run.json", MAX_RUN_JSON_BYTES)
    validate(doc, RUN, str(f))
    return doc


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


RECORDED_GAPS = ("the recording lost them (a device out of range, or a recorder that fell behind on a busy "
                 "machine): record it again")


def recorded(exc: InputError) -> InputError:
    """A reader's refusal of a Recording's stream, said as what happened in the recording: the user
    cannot "fix" a file the recorder wrote."""
    return InputError(str(exc).replace("fix the file", RECORDED_GAPS))


def _held_to_the_rule(sig: Signal, run: dict, stream: str, table, time) -> Signal:
    """The recorder's rule for "enough" (io/coverage.py) on the stream as read: a short stream is
    said in the Signal's warnings (a fit may still use what it holds)."""
    dev = None
    if "device_time_s" in table.columns and sig.time_column == "t_s" and time in (None, "t_s"):
        try:
            clock = _signal(table, sig.source, "t_s", "device_time_s", [], None, None)
            dev = clock.y if clock.t.size == sig.t.size else None
        except InputError:
            dev = None
    why = stream_coverage(run, stream, sig.t, dev, sig.dropped_rows).shortfall()
    if not why:
        return sig
    return replace(sig, warnings=(*sig.warnings, f"{sig.source}: {why} (the recorder's rule for a complete "
                                  "stream); the fit uses the samples it holds"))


def _read_recording(folder: Path, label: str, time, signal, time_unit=None) -> Signal:
    run = read_run_json(folder)
    meta = recording_meta(run)
    warnings = []
    if meta.get("status") and meta["status"] != "complete":
        reason = run.get("reason")
        warnings.append(f"{label}: run.json says the recording is '{meta['status']}'"
                        + (f" ({reason})" if reason else "") + "; using the samples it holds")
    streams = [s for s in STREAMS if (folder / s).exists()]
    listed = run.get("streams") if isinstance(run.get("streams"), dict) else None
    if listed is not None:   # only this run's streams: a file left from an earlier run is not one of them
        streams = [s for s in streams if s in listed]
        streams += sorted(s for s in listed if isinstance(s, str) and EXTRA_IMU.match(s) and (folder / s).exists())
    if not streams:
        if meta.get("status") == "failed" and not listed:
            reason = run.get("reason")
            raise InputError(f"{label}: the recording failed before any row was written"
                             + (f" ({reason})" if isinstance(reason, str) else ""))
        raise InputError(f"{label}: a folder, but it holds none of {', '.join(STREAMS)}"
                         + (" that its run.json lists" if listed is not None else ""))
    stream, column = None, signal
    if signal and ":" in signal:
        stream, column = signal.split(":", 1)
        stream = stream if stream.endswith(".csv") else stream + ".csv"
        if stream not in streams:
            raise InputError(f"{label}: no stream {stream}; it has {', '.join(streams)}")
    candidates = [stream] if stream else streams
    wanted = [column] if column else list(DEFAULT_SIGNALS)
    tables = {}
    for want in wanted:
        for s in candidates:
            if s not in tables:
                tables[s] = open_table(inside(folder, s), 0)   # the header only: streams are read when chosen
            table = tables[s]
            if want in table.columns:
                try:
                    sig = _signal(table, f"{label}/{s}", time, want, warnings + list(table.warnings), meta,
                                  time_unit)
                except InputError as exc:
                    # frames that came in one TCP or serial read share a host time; the sensor's own
                    # clock still tells them apart
                    if time is not None or "must increase strictly" not in str(exc) or \
                            "device_time_s" not in table.columns:
                        raise recorded(exc) from None
                    note = (f"{label}/{s}: host times t_s repeat (frames that arrived in one read); the "
                            "sensor's clock device_time_s is used instead (seconds since its midnight)")
                    sig = _signal(table, f"{label}/{s}", "device_time_s", want,
                                  warnings + list(table.warnings) + [note], meta, "s")
                return _held_to_the_rule(sig, run, s, table, time)
    raise InputError(f"{label}: no column {' or '.join(wanted)} in {', '.join(candidates)}; "
                     f"name one with signal=STREAM:COLUMN")


# -- Delimited text ------------------------------------------------------------------------

def _split(line: str, delim: str) -> list[str]:
    """Fields of one line, quotes respected (a header cell "time, ms" is one field)."""
    if '"' not in line:
        return [x.strip() for x in line.split(delim)]
    return [x.strip() for x in next(csv.reader([line], delimiter=delim, skipinitialspace=True), [""])]


def _is_number(x: str) -> bool:
    try:
        float(x)
        return True
    except ValueError:
        return False


def _sniff(lines: list[str], skip_rows: int | None) -> tuple[str, int, bool]:
    """Delimiter, lines to skip, and whether a header row follows them."""
    def delim_of(line):
        counts = {d: len(_split(line, d)) - 1 for d in DELIMITERS}
        d = max(counts, key=counts.get)
        return d if counts[d] else None

    if skip_rows is not None:
        if skip_rows >= len(lines):
            raise InputError(f"skip_rows {skip_rows} skips the whole file ({len(lines)} lines)")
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


@dataclass(frozen=True)
class Table:
    """A delimited file as sniffed from its head: where the rows start, how they split, their columns."""
    path: Path
    delim: str
    skip: int                  # lines before the header (or before the first row when there is none)
    header: bool
    columns: tuple[str, ...]
    first_line: int            # 1-based line of the first data row
    warnings: tuple[str, ...] = ()


def _head(path: Path, skip_rows: int | None) -> list[str]:
    """The file's first lines: about HEAD_BYTES of them, HEAD_LINES at most (past ``skip_rows``), not the rest.

    Blank lines do not count until a line with text is seen, so an empty file reads to its end.
    """
    need = HEAD_LINES if skip_rows is None else skip_rows + HEAD_LINES
    least = 40 if skip_rows is None else skip_rows + 40   # _sniff looks at 34 lines at most
    lines: list[str] = []
    size, text = 0, False
    try:
        with path.open(encoding="utf-8-sig", errors="strict", newline=None) as f:
            for ln in f:
                lines.append(ln.rstrip("\n"))
                size += len(ln)
                text = text or bool(ln.strip())
                if text and (len(lines) >= need or (size >= HEAD_BYTES and len(lines) >= least)):
                    break
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text file (undecodable bytes)") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    return lines


def _pandas_args(delim: str, skip: int) -> dict:
    return dict(sep=delim, skiprows=skip, keep_default_na=False, skipinitialspace=True, skip_blank_lines=True,
                engine="c", encoding="utf-8")


def _pandas_errors(path: Path, call):
    try:
        return call()
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text file (undecodable bytes)") from None
    except pd.errors.ParserError as exc:
        raise InputError(f"{path}: malformed table ({str(exc).strip()})") from None
    except pd.errors.EmptyDataError:
        raise InputError(f"{path}: no data rows") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None


def open_table(path: Path, skip_rows: int | None = None) -> Table:
    """Sniff a delimited file from its head: delimiter, preamble, header and column names; no rows are read."""
    path = regular_file(Path(path))
    lines = _head(path, skip_rows)
    if not any(ln.strip() for ln in lines):
        raise InputError(f"{path}: the file is empty")
    try:
        delim, skip, header = _sniff(lines, skip_rows)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    kw = _pandas_args(delim, skip)
    if header:   # pandas names the columns, as the full read would (quotes, duplicates as a.1)
        names = _pandas_errors(path, lambda: pd.read_csv(path, header=0, nrows=0, dtype=str, **kw)).columns
        columns = tuple(str(c).strip() for c in names)
    else:
        width = _pandas_errors(path, lambda: pd.read_csv(path, header=None, nrows=1, dtype=str, **kw)).shape[1]
        columns = tuple(str(i) for i in range(width))
    first_data_line = skip + (2 if header else 1)
    warnings = (f"{path}: skipped {skip} preamble line(s)",) if skip and skip_rows is None else ()
    return Table(path, delim, skip, header, columns, first_data_line, warnings)


def read_table(path: Path, skip_rows: int | None = None) -> tuple[pd.DataFrame, int, list[str]]:
    """Read a delimited file into a DataFrame of strings; returns (frame, line of first data row, warnings).

    Every column, as text: the slow reader, kept for inspection and for exact error messages.
    """
    table = open_table(path, skip_rows)
    return _read_strings(table), table.first_line, list(table.warnings)


def _read_strings(table: Table) -> pd.DataFrame:
    frame = _pandas_errors(table.path, lambda: pd.read_csv(
        table.path, header=0 if table.header else None, dtype=str, **_pandas_args(table.delim, table.skip)))
    if not table.header:
        frame.columns = [str(i) for i in range(frame.shape[1])]
    frame.columns = [str(c).strip() for c in frame.columns]
    return frame


def _scan_rows(table: Table) -> tuple[int | None, bool]:
    """(most fields in a data row, whether the file holds quotes), in blocks; None when it cannot tell.

    The C parser does not check the width of rows when it reads selected columns only, so this does:
    a row wider than the header is refused by the slow reader with its line number.
    """
    d, widest, line, carry = ord(table.delim), 0, 0, b""
    first = table.skip + (1 if table.header else 0)   # 0-based index of the first data line
    with table.path.open("rb") as f:
        while True:
            block = f.read(SCAN_BLOCK)
            if not block:
                break
            if b'"' in block:
                return None, True      # a quoted field may hold a delimiter or a line break
            block = carry + block
            cut = block.rfind(b"\n") + 1
            if cut == 0:
                if len(block) > SCAN_BLOCK:
                    return None, False  # a line longer than a block (or \r line ends): let pandas judge
                carry = block
                continue
            carry, block = block[cut:], block[:cut]
            a = np.frombuffer(block, np.uint8)
            nl = np.flatnonzero(a == 10)
            counts = np.diff(np.searchsorted(np.flatnonzero(a == d), nl), prepend=0)
            lo = first - line
            if lo < counts.size:
                widest = max(widest, int(counts[max(lo, 0):].max()) + 1)
            line += nl.size
            if widest > len(table.columns):
                return widest, False
    if carry and line >= first:
        widest = max(widest, carry.count(table.delim.encode()) + 1)
    return widest, False


def _read_fast(table: Table, ti: int, yi: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Columns ti and yi as float64 by pandas' C parser, or None when the slow reader must judge."""
    widest, quoted = _scan_rows(table)
    if not quoted and (widest is None or widest > len(table.columns)):
        return None
    kw = _pandas_args(table.delim, table.skip)
    kw.update(header=0 if table.header else None, dtype="float64", na_values=NA_VALUES)
    try:
        if quoted:   # all columns, so that the parser checks every row's width itself
            frame = pd.read_csv(table.path, **kw)
            if frame.shape[1] != len(table.columns):
                return None
        else:        # the two columns only; the frame keeps them in file order
            frame = pd.read_csv(table.path, usecols=sorted((ti, yi)), **kw)
            ti, yi = (0, 1) if ti < yi else (1, 0)
    except (ValueError, pd.errors.ParserError, pd.errors.EmptyDataError, OSError):
        return None   # a non-numeric cell, undecodable bytes…: the slow reader says which and where
    # copies: pandas hands out read-only views, and the caller owns what it gets
    return np.array(frame.iloc[:, ti].to_numpy(float)), np.array(frame.iloc[:, yi].to_numpy(float))


def _numeric(frame: pd.DataFrame, col: str, label: str, first_line: int) -> np.ndarray:
    raw = frame[col].astype(str).str.strip()
    missing = raw.str.lower().isin(MISSING)
    vals = pd.to_numeric(raw.where(~missing), errors="coerce")
    bad = vals.isna() & ~missing
    if bad.any():
        idx = np.flatnonzero(bad.to_numpy())
        cells = ", ".join(f"line {first_line + i}: {shown(raw.iloc[i])}" for i in idx[:5])
        more = f" and {idx.size - 5:,} more" if idx.size > 5 else ""
        raise InputError(f"{label}: column {shown(col)} holds non-numeric values ({cells}{more})")
    return vals.to_numpy(float)


def count_rows(path: Path, stop_after: int | None = None, block: int = 1 << 20) -> int:
    """Lines a text file holds, counted in blocks of ``block`` bytes before it is parsed (memory O(1));
    counting stops once past ``stop_after`` (so a hostile file costs at most that many rows' reading).

    Exact, not extrapolated from the head: a file whose first kilobytes are one long line would
    otherwise hide a hundred million short rows behind it. A file with bare CR line ends counts those.
    """
    nl = cr = 0
    last = b""
    with Path(path).open("rb") as f:
        while chunk := f.read(block):
            nl += chunk.count(b"\n")
            cr += chunk.count(b"\r")
            last = chunk[-1:]
            if stop_after is not None and max(nl, cr) > stop_after:
                break
    rows = nl if nl else cr
    return rows + (1 if last not in (b"", b"\n", b"\r") else 0)   # a last row without its line end


def _signal(table: Table, label, time, signal, warnings, meta=None, time_unit=None) -> Signal:
    tcol, ycol = choose_columns(table.columns, label, time, signal)
    budget.check(label, "the file", count_rows(table.path, stop_after=budget.max_samples()))   # before pandas allocates
    fast = _read_fast(table, table.columns.index(tcol), table.columns.index(ycol))
    if fast is None:   # the slow reader: every cell as text, errors with line and column
        frame = _read_strings(table)
        t, y = _numeric(frame, tcol, label, table.first_line), _numeric(frame, ycol, label, table.first_line)
    else:
        t, y = fast
    return validated_signal(label, table.first_line, t, y, (tcol, ycol), warnings, meta, time_unit)


def output_folder(out: str | Path, error: type[Exception] = InputError) -> Path:
    """An output folder, created; a file in its place or an unwritable parent raises ``error``."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise error(f"{out} exists and is not a folder; give a folder for the outputs")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise error(f"{out}: cannot create the folder ({exc.strerror or exc})") from None
    return out


def write_csv(path: str | Path, columns: dict[str, np.ndarray], float_format: str = "%.6f") -> Path:
    """Write columns (first one the time) as a plain comma-separated file with a header row."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(columns).to_csv(p, index=False, float_format=float_format)
    return p
