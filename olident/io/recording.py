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

import logging
import os
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from olident.common.checks import within
from olident.errors import InputError, ParameterError, shown
from olident.io import budget
from olident.io import formats as readers
from olident.io.delimited import (
    SEPARATORS,
    Table,
    count_rows,
    numeric,
    open_table,
    read_fast,
    read_strings,
)
from olident.io.coverage import stream_coverage
from olident.io.schemas import RUN, load_json, validate
from olident.io.signal import (
    DEFAULT_SIGNALS,
    TIME_UNIT_CHOICES,
    Signal,
    choose_columns,
    one_column_hint,
    pick_column,
    rate_agrees,
    regular_file,
    time_unit_alias,
    time_unit_of,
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


def read_signal(path: str | Path, time: str | None = None, signal: str | None = None,
                skip_rows: int | None = None, time_unit: str | None = None, fmt: str | None = None, *,
                sep: str | None = None, decimal: str | None = None, header: bool | None = None,
                rate_hz: float | None = None) -> Signal:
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
    sep, decimal, header : optional
        A delimited file's separator (``,`` ``;`` ``tab`` or ``space`` for runs of spaces), decimal
        mark (``.`` or ``,``) and whether a header row names its columns: found from the file's head
        when None.
    rate_hz : float, optional
        The sample rate, for a record without a time column (one column, or no header and no column
        that increases evenly) or whose time to replace: the time is then i / rate_hz seconds.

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
    sep, rate_hz = _layout_options(sep, decimal, header, rate_hz, time)
    if not p.exists():
        raise InputError(f"{path}: no such file or folder")
    if p.is_dir():
        if sep is not None or decimal is not None or header is not None or rate_hz is not None:
            raise InputError(f"{path}: a Recording folder has its own layout and time stamps; sep=, decimal=, "
                             "header= and rate_hz are for a single file")
        return _read_recording(p, str(path), time, signal, time_unit)
    kind = readers.format_of(p, fmt)
    warnings = []
    if kind == "lvm" and fmt is None and not readers.is_labview_measurement(p):
        kind = "csv"      # LabVIEW's spreadsheet files (.lvm, no LabVIEW header): tab-separated text
        warnings.append(f"{path}: no LabVIEW measurement header: read as delimited text")
    if kind != "csv":
        if sep is not None or decimal is not None or header is not None:
            raise InputError(f"{path}: sep=, decimal= and header= are for delimited text, not a {kind} file")
        return readers.read(p, kind, time, signal, time_unit, rate_hz)
    table = open_table(p, skip_rows, sep, decimal, header)
    return _signal(table, str(path), time, signal, warnings + list(table.warnings), None, time_unit, rate_hz)


def _layout_options(sep, decimal, header, rate_hz, time) -> tuple[str | None, float | None]:
    """The layout options checked; ``sep`` as a character, ``rate_hz`` as a float."""
    if sep is not None:
        if sep not in SEPARATORS and sep not in SEPARATORS.values():
            raise ParameterError(f"sep must be one of {', '.join(map(repr, SEPARATORS))}, not {shown(sep)}")
        sep = SEPARATORS.get(sep, sep)
    if decimal is not None and decimal not in (".", ","):
        raise ParameterError(f"decimal must be '.' or ',', not {shown(decimal)}")
    if sep is not None and sep == decimal:
        raise ParameterError(f"the separator and the decimal mark cannot both be {decimal!r}")
    if header is not None and not isinstance(header, bool):
        raise ParameterError(f"header must be True, False or None, not {shown(header)}")
    if rate_hz is not None:
        within("rate_hz", rate_hz, 1e-6, 1e9, "Hz")
        if time is not None:
            raise ParameterError("give either a time column (time=) or a sample rate (rate_hz), not both")
        rate_hz = float(rate_hz)
    return sep, rate_hz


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


def read_table(path: Path, skip_rows: int | None = None) -> tuple[pd.DataFrame, int, list[str]]:
    """Read a delimited file into a DataFrame of strings; returns (frame, line of first data row, warnings).

    Every column, as text: the slow reader, kept for inspection and for exact error messages.
    """
    table = open_table(path, skip_rows)
    return read_strings(table), table.first_line, list(table.warnings)


def _time_and_signal(table: Table, label: str, time, signal) -> tuple[str, str]:
    cols = table.columns
    if len(cols) == 1:
        raise InputError(f"{label}: one column ({shown(cols[0])}) and no time beside it: give its sample rate "
                         f"with rate_hz{one_column_hint(cols[0])}")
    if not table.header and time is None and table.first_is_time is False:
        raise InputError(f"{label}: no header row, and the first column does not increase evenly, so no column is "
                         f"a time: every column is a signal; give the sample rate with rate_hz and the signal with "
                         f"signal= (a column from 0 to {len(cols) - 1})")
    return choose_columns(cols, label, time, signal)


_TIME_NAME = re.compile(r"(?i)^\s*(t|time|zeit|temps|tiempo|timestamp|x_value|sec|seconds)\b")


def signal_column(table: Table, label: str, signal, rate_hz: float) -> tuple[str | None, str]:
    """(the file's own time column or None, the signal) of a file given a sample rate: the signal
    asked, the only one, or the one beside a time column (a named time, or a headerless first
    column that increases evenly), whose steps the rate must then agree with."""
    cols = table.columns
    if len(cols) == 1:
        return None, pick_column(cols, signal, label) if signal is not None else cols[0]
    if table.header:
        tcol = next((c for c in cols if _TIME_NAME.match(str(c)) or time_unit_of(str(c))), None)
    else:
        tcol = cols[0] if table.first_is_time else None
    if signal is not None:
        ycol = pick_column(cols, signal, label)
        return (tcol if tcol != ycol else None), ycol
    if tcol is not None:
        return choose_columns(cols, label, tcol, None)
    named = [c for c in cols if not re.fullmatch(r"(Unnamed: \d+)?", str(c).strip())]
    if len(named) == 1:
        return None, named[0]
    raise InputError(f"{label}: {len(cols)} columns and none of them a time: choose the signal with signal= "
                     f"(a column from 0 to {len(cols) - 1})")


def _agrees_with_rate(sig: Signal, rate_hz: float, label: str) -> Signal:
    """The file's own time, when the sample rate given agrees with its steps (to 1 %); else refused:
    a rate never silently replaces the times a file holds."""
    step = float(np.median(np.diff(sig.t))) if sig.t.size > 1 else 0.0
    if not rate_agrees(step, rate_hz):
        raise InputError(f"{label}: its time column {shown(sig.time_column)} steps by {step:.6g} s "
                         f"({1 / step if step > 0 else float('nan'):.6g} Hz), not the rate_hz given ({rate_hz:g} Hz); "
                         "the rate is for a record without a time: leave it out")
    return sig


def _signal(table: Table, label, time, signal, warnings, meta=None, time_unit=None, rate_hz=None) -> Signal:
    if rate_hz is None:
        tcol, ycol = _time_and_signal(table, label, time, signal)
        wanted = [tcol, ycol]
    else:
        own, ycol = signal_column(table, label, signal, rate_hz)
        if own is not None:   # the file has its time: the rate must agree with it
            return _agrees_with_rate(_signal(table, label, own, ycol, warnings, meta, time_unit), rate_hz, label)
        # every line a sample, blank ones too (an empty cell, dropped with a warning): the times stay right
        tcol, wanted, time_unit, table = "t_s", [ycol], "s", replace(table, keep_blank=True)
    budget.check(label, "the file", count_rows(table.path, stop_after=budget.max_samples()))   # before pandas allocates
    cols = read_fast(table, [table.columns.index(c) for c in wanted])
    if cols is None:   # the slow reader: every cell as text, errors with line and column
        frame = read_strings(table)
        cols = [numeric(frame, c, label, table) for c in wanted]
    t, y = cols if rate_hz is None else (np.arange(cols[0].size) / rate_hz, cols[0])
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
