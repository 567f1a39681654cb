"""The files labs already have: LabVIEW .lvm, NI .tdms, MATLAB .mat (v5 and v7.3), HDF5, Parquet,
Feather and WAV, read into the same ``Signal`` as a CSV (``recording.read_signal`` dispatches here).

Each format is read by its own maintained library (lvm_read, npTDMS, scipy.io, h5py, pyarrow,
scipy.io.wavfile); this module only finds the signal and its time in what they return:

- tables (Parquet, Feather): columns, chosen as in a CSV (``signal``/``time`` by name or index);
- named channels (TDMS ``GROUP/CHANNEL``, MAT variables, HDF5 ``/path/to/dataset``, LVM channel
  names, WAV ``ch0``…): ``signal`` names one; the time is a channel named by ``time``, else one
  named like a time (``t``, ``time``, ``t_s``…) beside it, else the waveform's own sampling
  (TDMS ``wf_increment``, an HDF5 ``dt``/``fs`` attribute, MAT ``fs``/``dt`` scalars, LVM
  ``Delta_X``, the WAV sample rate).

A file with several channels lists them in the error when ``signal`` is missing or wrong.
"""
from __future__ import annotations

import re
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from olident.choices import FORMATS  # noqa: F401 - their home is olident.choices; re-exported here
from olident.errors import InputError, ParameterError, shown
from olident.io import budget
from olident.io.signal import choose_columns, pick_column, rate_agrees, regular_file, validated_signal

_TIME_NAMES = re.compile(r"(?i)^(t|time|t_s|time_s|t_ms|t_us|time_ms|x_value|timestamp|zeit)$")
_RATE_NAMES = ("fs", "Fs", "FS", "sample_rate", "sample_rate_hz", "sampling_rate", "rate_hz", "sr")
_STEP_NAMES = ("dt", "Dt", "dt_s", "wf_increment", "sample_interval", "Delta_X")
_START_NAMES = ("t0", "t0_s", "wf_start_offset", "X0", "start_s")
MAX_LISTED = 40


def format_of(path: Path, fmt: str | None = None) -> str:
    """The format of ``path``: ``fmt`` when given, else from the extension (CSV for unknown ones)."""
    if fmt is not None:
        if fmt not in FORMATS:
            raise ParameterError(f"format must be one of {', '.join(FORMATS)}, not {shown(fmt)}")
        return fmt
    ext = path.suffix.lower()
    return next((f for f, exts in FORMATS.items() if ext in exts), "csv")


@dataclass
class Channels:
    """What a file offers: named 1-D channels, and for each, how to find its time."""
    label: str
    names: list[str]
    get: Callable[[str], np.ndarray]
    sampling: Callable[[str], tuple[float, float] | None] = lambda name: None   # (t0, dt) of a channel
    siblings: Callable[[str], list[str]] | None = None   # channels that could be its time (same group)
    timebase: Callable[[str, int], np.ndarray | None] | None = None   # overrides sampling (LVM segments)
    warnings: list = field(default_factory=list)
    declared: Callable[[str], int] | None = None   # values a channel's header declares, before reading it

    def get_checked(self, name: str) -> np.ndarray:
        """The channel's values, after its declared size is checked against the budget."""
        if self.declared is not None:
            budget.check(self.label, f"channel {shown(name)}", int(self.declared(name)))
        return self.get(name)

    def listing(self) -> str:
        shown = ", ".join(repr(n) for n in self.names[:MAX_LISTED])
        return shown + (f" … ({len(self.names)} in all)" if len(self.names) > MAX_LISTED else "")

    def pick(self, name: str | None, what: str = "signal") -> str:
        if not self.names:
            raise InputError(f"{self.label}: holds no channel of numbers (is it the format its name says?)")
        if name is None:
            data = [n for n in self.names if not _TIME_NAMES.match(n.rsplit("/", 1)[-1])]
            if len(data) == 1:
                return data[0]
            raise InputError(f"{self.label}: {len(self.names)} channels and none chosen; choose one with "
                             f"{what}= from {self.listing()}")
        if name in self.names:
            return name
        if re.fullmatch(r"\d+", str(name)) and int(name) < len(self.names):
            return self.names[int(name)]
        raise InputError(f"{self.label}: no channel {shown(name)}; the file holds {self.listing()}")


def is_labview_measurement(path: Path) -> bool:
    """Does the file start as a LabVIEW measurement file (its "LabVIEW Measurement" header)?"""
    try:
        with open(path, "rb") as f:
            return f.read(64).lstrip(b"\xef\xbb\xbf").startswith(b"LabVIEW Measurement")
    except OSError:
        return False


def read(path: Path, fmt: str, time: str | None, signal: str | None, time_unit: str | None,
         rate_hz: float | None = None):
    """The Signal of ``signal`` in a file of format ``fmt`` (not CSV); with ``rate_hz`` its time is
    i / rate_hz, whatever sampling the file gives."""
    regular_file(path, f"{fmt} file")
    label = str(path)
    if fmt in ("parquet", "feather"):
        table = _arrow(path, fmt, label)
        cols = list(table.column_names)
        if rate_hz is not None:
            ycol = pick_column(cols, signal, label) if signal is not None or len(cols) != 1 else cols[0]
            y = _as_float(table.column(ycol).to_numpy(zero_copy_only=False), label, ycol)
            return validated_signal(label, 2, np.arange(y.size) / rate_hz, y, ("t_s", ycol), [], None, "s")
        tcol, ycol = choose_columns(cols, label, time, signal)
        t, y = (_as_float(table.column(c).to_numpy(zero_copy_only=False), label, c) for c in (tcol, ycol))
        return validated_signal(label, 2, t, y, (tcol, ycol), [], None, time_unit)
    ch = {"lvm": _lvm, "tdms": _tdms, "mat": _mat, "hdf5": _hdf5, "wav": _wav}[fmt](path, label)
    ycol = ch.pick(signal)
    with _guard(label, fmt.upper() + " data"):    # the data itself (a corrupt chunk, a truncated segment)
        y = _as_float(ch.get_checked(ycol), label, ycol)
    if rate_hz is not None:
        with _guard(label, fmt.upper() + " metadata"):
            own = ch.timebase(ycol, y.size) if ch.timebase else _regular(ch, ycol, y.size, label)
        if own is not None:       # the file says its sampling: the rate given must agree with it
            step = float(np.median(np.diff(own))) if own.size > 1 else 0.0
            if not rate_agrees(step, rate_hz):
                raise InputError(f"{label}: channel {shown(ycol)} is sampled every {step:.6g} s by the file, not at "
                                 f"the rate_hz given ({rate_hz:g} Hz); the rate is for a record without a time: "
                                 "leave it out")
        t = own if own is not None else np.arange(y.size) / rate_hz
        return validated_signal(label, 1, t, y, ("t_s", ycol), list(ch.warnings), None, "s")
    if time is not None:
        tcol = ch.pick(time, "time")
        with _guard(label, fmt.upper() + " data"):
            t = _as_float(ch.get_checked(tcol), label, tcol)
    else:
        # the channel's own sampling first (wf_increment, a dt/fs attribute), then a time channel beside it
        with _guard(label, fmt.upper() + " metadata"):   # attributes a corrupt header breaks
            t = ch.timebase(ycol, y.size) if ch.timebase else _regular(ch, ycol, y.size, label)
        tcol = "t_s"
        if t is None:
            tcol = next((n for n in (ch.siblings(ycol) if ch.siblings else [])
                         if _TIME_NAMES.match(n.rsplit("/", 1)[-1])), None)
            if tcol is None:
                raise InputError(f"{label}: channel {shown(ycol)} carries no sampling interval and no time channel "
                                 f"lies beside it; give the time channel with time= (from {ch.listing()})")
            with _guard(label, fmt.upper() + " data"):
                t = _as_float(ch.get_checked(tcol), label, tcol)
        else:
            time_unit = time_unit or "s"
    if t.shape != y.shape:
        raise InputError(f"{label}: time {shown(tcol)} has {t.size} samples and {shown(ycol)} {y.size}: they must match")
    return validated_signal(label, 1, t, y, (tcol, ycol), list(ch.warnings), None, time_unit)


def _regular(ch: Channels, name: str, n: int, label: str) -> np.ndarray | None:
    samp = ch.sampling(name)
    if samp is None:
        return None
    t0, dt = samp
    if not (np.isfinite(dt) and dt > 0 and np.isfinite(t0)):
        raise InputError(f"{label}: channel {shown(name)} gives a sampling interval of {shown(dt)} s from t0 {shown(t0)}; "
                         "a positive, finite interval is needed (or give a time channel with time=)")
    return t0 + dt * np.arange(n)


def _as_float(a, label, name) -> np.ndarray:
    a = np.asarray(a)
    if a.ndim > 1:
        a = np.squeeze(a)
    if a.ndim != 1:
        raise InputError(f"{label}: {shown(name)} is not one channel (shape {np.shape(a)}); choose a 1-D one")
    if a.dtype.kind == "M" and a.size:   # time stamps (NI's DateTime, pandas' timestamps): seconds from the first
        return (a - a[0]) / np.timedelta64(1, "s")
    if a.dtype.kind not in "biuf":
        raise InputError(f"{label}: {shown(name)} holds {a.dtype} values, not numbers")
    return a.astype(np.float64, copy=False)


@contextmanager
def _guard(label, what):
    """Turn a library's failure on a bad file into an InputError naming the file."""
    try:
        yield
    except (InputError, KeyboardInterrupt):
        raise
    except MemoryError:   # the library believed a size in the file's own structure
        raise InputError(f"{label}: cannot read it as {what}: its header asks for more memory than this machine "
                         "has (a corrupt or hostile header?)") from None
    except Exception as exc:  # noqa: BLE001 - each library raises its own kinds on a bad file
        raise InputError(f"{label}: cannot read it as {what} ({type(exc).__name__}: {exc})") from None


# -- tables ----------------------------------------------------------------------------------------

def _arrow(path, fmt, label):
    with _guard(label, fmt.capitalize()):
        if fmt == "parquet":
            import pyarrow.parquet as pq
            return pq.read_table(path)
        import pyarrow.feather as pf
        return pf.read_table(path)


# -- WAV -------------------------------------------------------------------------------------------

# sample formats the WAV standard defines: integer PCM (tag 1) in whole bytes, IEEE float (tag 3)
WAV_PCM_BITS, WAV_FLOAT_BITS = (8, 16, 24, 32, 64), (32, 64)
WAV_EXTENSIBLE = 0xFFFE


def _wav_header(path, label) -> None:
    """Refuse a WAV whose 'fmt ' chunk describes no sample format of the standard (7 bits per
    sample, a block size that is not channels × bytes per sample): a reader would guess, and a
    guessed format gives confident nonsense (a 5 Hz line read at 2.5 Hz)."""
    import struct
    with open(path, "rb") as f:
        head = f.read(1 << 16)
    i = head.find(b"fmt ", 12)
    if head[:4] not in (b"RIFF", b"RIFX") or head[8:12] != b"WAVE" or i < 0 or len(head) < i + 24:
        return    # not a RIFF WAVE header olident can check: scipy's reader judges it
    tag, channels, _, _, block, bits = struct.unpack("<HHIIHH", head[i + 8:i + 24])
    valid = bits
    if tag == WAV_EXTENSIBLE and len(head) >= i + 34:   # the container's bits, its valid bits and sub-format
        valid, = struct.unpack("<H", head[i + 26:i + 28])
        tag, = struct.unpack("<H", head[i + 32:i + 34])
    allowed = WAV_PCM_BITS if tag == 1 else WAV_FLOAT_BITS if tag == 3 else None
    if allowed is None:
        raise InputError(f"{label}: WAV sample format {tag} is neither integer PCM (1) nor IEEE float (3)")
    if bits not in allowed or not 0 < valid <= bits or channels < 1 or block != channels * bits // 8:
        raise InputError(f"{label}: the WAV header says {bits} bits per sample ({valid} valid), {channels} "
                         f"channel(s) and {block}-byte frames: not a sample format of the WAV standard "
                         f"({'/'.join(map(str, allowed))}-bit {'integer' if tag == 1 else 'float'} samples)")


def _wav(path, label):
    from scipy.io import wavfile
    import warnings as pywarnings
    _wav_header(path, label)
    with _guard(label, "WAV"), pywarnings.catch_warnings(record=True) as said:
        pywarnings.simplefilter("always", wavfile.WavFileWarning)
        rate, data = wavfile.read(path, mmap=True)
    notes = [f"{label}: {shown(str(w.message), 160)}; what the file holds was read" for w in said
             if issubclass(w.category, wavfile.WavFileWarning)]
    if data.size == 0:
        raise InputError(f"{label}: the WAV file holds no samples")
    if not rate > 0:
        raise InputError(f"{label}: the WAV header gives a sample rate of {rate} Hz")
    data = data.reshape(len(data), -1)
    names = [f"ch{i}" for i in range(data.shape[1])]
    return Channels(label, names, lambda n: np.asarray(data[:, names.index(n)]), lambda n: (0.0, 1.0 / rate),
                    warnings=notes)


# -- LabVIEW .lvm ----------------------------------------------------------------------------------

def _lvm(path, label):
    """Channels of every segment, concatenated; the time is the X_Value column where the file has one,
    else each segment's X0 + i·Delta_X (LabVIEW's "X_Columns No")."""
    import lvm_read
    with open(path, "rb") as f:
        empty = not f.read(1 << 12).strip()
    if empty:
        raise InputError(f"{label}: the LabVIEW measurement file is empty")
    if not is_labview_measurement(path):
        raise InputError(f"{label}: no LabVIEW measurement header (a spreadsheet file LabVIEW wrote): read it as "
                         "delimited text, without fmt='lvm'")
    with _guard(label, "a LabVIEW measurement file"):
        lvm = lvm_read.read(str(path), read_from_pickle=False, dump_file=False)   # no cache file beside it
    segs = [lvm[i] for i in range(lvm.get("Segments", 0)) if isinstance(lvm.get(i), dict) and "data" in lvm[i]]
    if not segs:
        raise InputError(f"{label}: no data segment in the LabVIEW measurement file")
    cols = [n for n in segs[0]["Channel names"] if n != "Comment"]
    for k, seg in enumerate(segs[1:], 2):
        if [n for n in seg["Channel names"] if n != "Comment"] != cols:
            raise InputError(f"{label}: segment {k} holds other channels than segment 1 ({cols}); the segments "
                             "of one record must hold the same channels")
    unique = _unique(cols)
    has_x = bool(unique) and unique[0] == "X_Value"
    data_names = unique[1:] if has_x else unique

    def column(name):
        j = unique.index(name)
        return np.concatenate([seg["data"][:, j] for seg in segs])

    def timebase(name, n):
        if has_x:
            x = column("X_Value")
            if np.isfinite(x).all():
                return x
        j = data_names.index(name)
        parts = []
        for k, seg in enumerate(segs, 1):
            try:
                t0, dt = float(seg["X0"][j]), float(seg["Delta_X"][j])
            except (KeyError, IndexError, TypeError, ValueError):
                raise InputError(f"{label}: segment {k} gives no X0 and Delta_X for {shown(name)} and the file has no "
                                 "X_Value column: its time is unknown") from None
            if not (np.isfinite(dt) and dt > 0 and np.isfinite(t0)):
                raise InputError(f"{label}: segment {k} gives Delta_X = {shown(dt)} s, X0 = {shown(t0)} s for {shown(name)}")
            parts.append(t0 + dt * np.arange(len(seg["data"])))
        return np.concatenate(parts)

    return Channels(label, data_names, column, timebase=timebase)


def _unique(names: list[str]) -> list[str]:
    """LabVIEW repeats names ("Untitled"): the second becomes "Untitled (2)"."""
    seen: dict = {}
    out = []
    for n in names:
        seen[n] = seen.get(n, 0) + 1
        out.append(n if seen[n] == 1 else f"{n} ({seen[n]})")
    return out


# -- NI .tdms --------------------------------------------------------------------------------------

@contextmanager
def _library_warnings(logger_name: str, into: list):
    """A library's logged warnings (npTDMS says so when a file is truncated) collected as the
    Signal's warnings instead of lines on stderr."""
    import logging

    class Collect(logging.Handler):
        def emit(self, record):
            into.append(record.getMessage())
    handler = Collect(logging.WARNING)
    # the library's modules log through loggers of their own, each with its own handler
    names = [logger_name] + [n for n in logging.Logger.manager.loggerDict if n.startswith(logger_name + ".")]
    saved = []
    for name in names:
        log = logging.getLogger(name)
        saved.append((log, list(log.handlers), log.propagate))
        log.handlers, log.propagate = [handler], False
    try:
        yield
    finally:
        for log, handlers, propagate in saved:
            log.handlers, log.propagate = handlers, propagate


def _tdms(path, label):
    from nptdms import TdmsFile
    said: list[str] = []
    with _guard(label, "a TDMS file"), _library_warnings("nptdms", said):
        meta = TdmsFile.read_metadata(path)
    for g in meta.groups():   # the value counts the segments declare, before any is read
        for c in g.channels():
            budget.check(label, f"channel {shown(g.name + '/' + c.name)}", len(c))
    with _guard(label, "a TDMS file"), _library_warnings("nptdms", said):
        f = TdmsFile.read(path)
    chans = {f"{g.name}/{c.name}": c for g in f.groups() for c in g.channels()}
    warnings = [f"{label}: the TDMS file is truncated or inconsistent (npTDMS: {shown(m, 160)}); what it holds "
                "was read" for m in dict.fromkeys(said)]

    def sampling(name):
        props = chans[name].properties
        if "wf_increment" not in props:
            return None
        try:
            return float(props.get("wf_start_offset", 0.0)), float(props["wf_increment"])
        except (TypeError, ValueError):
            raise InputError(f"{label}: channel {shown(name)}'s wf_increment {shown(props['wf_increment'])} or "
                             f"wf_start_offset {shown(props.get('wf_start_offset'))} is not a number") from None

    def siblings(name):
        group = name.split("/", 1)[0]
        return [n for n in chans if n.split("/", 1)[0] == group and n != name]

    return Channels(label, list(chans), lambda n: chans[n][:], sampling, siblings, warnings=warnings)


# -- MATLAB .mat (v5 via scipy, v7.3 = HDF5 via h5py) ----------------------------------------------

def _mat(path, label):
    import h5py
    import scipy.io
    try:
        # the variables' shapes from their headers, before loadmat allocates them all
        for name, shape, _ in scipy.io.whosmat(path):
            budget.check(label, f"variable {shown(name)}", int(np.prod(shape, dtype=float)))
    except InputError:
        raise
    except Exception:  # noqa: BLE001 - not a v5 file (v7.3 is HDF5) or unreadable: the reader below says which
        pass
    try:
        data = scipy.io.loadmat(path, squeeze_me=True)
    except Exception as exc:  # noqa: BLE001 - scipy raises many kinds on a bad file
        if h5py.is_hdf5(path):   # v7.3 (scipy says NotImplementedError): an HDF5 file
            return _hdf5(path, label, root_only=True)
        raise InputError(f"{label}: cannot read it as a MATLAB file ({type(exc).__name__}: {exc})") from None
    arrays = {k: np.asarray(v) for k, v in data.items() if not k.startswith("__")
              and isinstance(v, (np.ndarray, np.generic, int, float))}
    names = [k for k, v in arrays.items() if v.size > 1 and v.dtype.kind in "biuf"]
    scalars = {k: float(v.reshape(-1)[0]) for k, v in arrays.items() if v.size == 1 and v.dtype.kind in "biuf"}
    others = [k for k, v in data.items() if not k.startswith("__") and k not in arrays]
    others += [k for k, v in arrays.items() if v.dtype.kind in "OV"]
    if not names and others:
        raise InputError(f"{label}: no numeric variable at the top level; {', '.join(map(repr, others))} "
                         "is a struct or cell, which olident does not open: save its fields as variables")
    return Channels(label, names, lambda n: arrays[n], lambda n: _from_scalars(scalars), lambda n: names)


def _from_scalars(attrs: dict) -> tuple[float, float] | None:
    """(t0, dt) from a rate or a step among scalar attributes or variables."""
    t0 = next((float(attrs[k]) for k in _START_NAMES if k in attrs), 0.0)
    for k in _STEP_NAMES:
        if k in attrs:
            return t0, float(attrs[k])
    for k in _RATE_NAMES:
        if k in attrs and float(attrs[k]) != 0:
            return t0, 1.0 / float(attrs[k])
    return None


# -- HDF5 ------------------------------------------------------------------------------------------

def _hdf5(path, label, root_only=False):
    import h5py
    with _guard(label, "HDF5"):
        f = h5py.File(path, "r")
    found: dict = {}

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset) and obj.ndim >= 1 and obj.size > 1 and obj.dtype.kind in "biuf":
            found["/" + name] = obj
    with _guard(label, "HDF5"):
        f.visititems(visit)
    if root_only:   # a v7.3 MAT file: its variables are the root's datasets, named without the slash
        found = {k[1:]: v for k, v in found.items() if k.count("/") == 1}

    def group_of(n):
        return n.rsplit("/", 1)[0] if "/" in n else ""

    def sampling(name):
        ds = found[name]
        attrs = {k: _scalar(v) for k, v in ds.attrs.items()}
        attrs = {k: v for k, v in attrs.items() if v is not None}
        got = _from_scalars(attrs)
        if got is None and ds.parent is not None:   # the group's attributes describe its datasets
            pattrs = {k: _scalar(v) for k, v in ds.parent.attrs.items()}
            got = _from_scalars({k: v for k, v in pattrs.items() if v is not None})
        if got is None and root_only:
            scalars = {k.lstrip("/"): _scalar(v[()]) for k, v in f.items() if isinstance(v, h5py.Dataset) and v.size == 1}
            got = _from_scalars({k: v for k, v in scalars.items() if v is not None})
        return got

    return Channels(label, list(found), lambda n: found[n][()], sampling,
                    lambda n: [m for m in found if group_of(m) == group_of(n) and m != n],
                    declared=lambda n: found[n].size)   # its shape: what decompressing it would allocate


def _scalar(v):
    try:
        a = np.asarray(v)
        return float(a.reshape(-1)[0]) if a.size == 1 and a.dtype.kind in "biuf" else None
    except (TypeError, ValueError):
        return None
