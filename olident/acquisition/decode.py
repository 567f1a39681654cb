"""Raw WitMotion captures into the imu.csv of a Recording (``olident decode``)."""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from ..errors import DecodeError, ParameterError
from ..recording import IMU_COLUMNS
from . import witmotion


CHUNK = 1 << 20   # bytes read at a time: memory stays flat whatever the capture's size
HALF_DAY = 43200.0


def _check(raw, fmt, rate_hz) -> Path:
    if fmt not in witmotion.PARSERS:
        raise ParameterError(f"fmt must be one of {', '.join(sorted(witmotion.PARSERS))}, not {fmt!r}")
    if rate_hz is not None and not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0):
        raise ParameterError(f"rate_hz must be a positive number of samples per second, not {rate_hz!r}")
    raw = Path(raw)
    if not raw.exists():
        raise DecodeError(f"{raw}: no such file")
    if raw.is_dir():
        raise DecodeError(f"{raw}: a folder, not a capture file")
    from ..recording import regular_file
    from ..errors import InputError
    try:
        regular_file(raw, "capture file")
    except InputError as exc:
        raise DecodeError(str(exc)) from None
    return raw


def _chunks(raw: Path, fmt: str):
    """(parser, samples) per CHUNK of the capture, fed as a stream the way the driver sees it."""
    parser = witmotion.PARSERS[fmt]()
    with open(raw, "rb") as fh:
        while True:
            data = fh.read(CHUNK)
            if not data:
                if hasattr(parser, "flush"):
                    yield parser, parser.flush()   # the capture's end: its last whole frame counts
                return
            yield parser, parser.feed(data)


class _Clock:
    """The device clock (time of day, s) unwrapped across midnights, one sample at a time; ``ok``
    stays true while every stamp is finite and later than the one before."""

    def __init__(self):
        self.first = self.last = self.prev = None
        self.days = 0
        self.ok = True

    def __call__(self, dev):
        if dev is None or not math.isfinite(dev):
            self.ok = False
            return math.nan
        return float(self.block(np.array([dev]))[0])

    def block(self, dev: np.ndarray) -> np.ndarray:
        """``__call__`` for a whole array of stamps at once."""
        if dev.size == 0:
            return dev
        if not np.all(np.isfinite(dev)):
            self.ok = False
        prev = dev[0] if self.prev is None else self.prev
        wraps = np.diff(dev, prepend=prev) < -HALF_DAY   # a step back by more than half a day is a midnight
        days = self.days + np.cumsum(wraps)
        u = dev + 86400.0 * days
        if self.first is None:
            self.first = float(u[0])
        seq = u if self.last is None else np.concatenate([[self.last], u])
        if np.any(np.diff(seq) <= 0):
            self.ok = False
        self.days, self.prev, self.last = int(days[-1]), float(dev[-1]), float(u[-1])
        return u - self.first



def _columns(samples, t) -> dict:
    arr = lambda get: np.array([get(s) for s in samples], float)  # noqa: E731
    cols = {"t_s": t, "device_time_s": arr(lambda s: np.nan if s.device_time_s is None else s.device_time_s)}
    for i, ax in enumerate("xyz"):
        cols[f"acc_{ax}_g"] = arr(lambda s: s.acc_g[i])
    for i, ax in enumerate("xyz"):
        cols[f"gyro_{ax}_dps"] = arr(lambda s: s.gyro_dps[i])
    for i, name in enumerate(("roll", "pitch", "yaw")):
        cols[f"{name}_deg"] = arr(lambda s: s.angle_deg[i])
    cols["temp_c"] = arr(lambda s: math.nan if s.temp_c is None else s.temp_c)
    return {k: cols[k] for k in IMU_COLUMNS}


def _survey(raw: Path, fmt: str) -> tuple[int, bool, int, int]:
    """First pass: how many samples, whether the device clock is usable, rejected bytes, size."""
    n, clock, rejected = 0, _Clock(), 0
    if fmt == "wt901wifi":
        for vals, dev, rejected in _wifi_blocks(raw):
            clock.block(dev)
            n += len(dev)
        return n, clock.ok and n > 1 and clock.last > clock.first, rejected, raw.stat().st_size
    for parser, samples in _chunks(raw, fmt):
        for s in samples:
            clock(s.device_time_s)
        n += len(samples)
        rejected = parser.rejected_bytes
    usable = clock.ok and n > 1 and clock.last > clock.first
    return n, usable, rejected, raw.stat().st_size


# -- the WT901WIFI, vectorised: whole chunks of frames at once ---------------------------------------
_WIFI_HEAD = re.compile(rb"WT5[35][0-9]{8}")   # prefix and the 8 digits of the device ID
_WIFI_SCALES = np.array([witmotion.ACC_G] * 3 + [witmotion.GYRO_DPS] * 3 + [witmotion.ANGLE_DEG] * 3)


def _wifi_blocks(raw: Path):
    """(values, device_time_s, rejected_bytes) per CHUNK of a WT901WIFI capture, decoded with numpy.

    The same frames as ``Wt901WifiParser`` (every header position tried in order, a valid frame
    taken whole, the search going on after it), at numpy speed: candidates are found by one regex
    pass, checked (trailer, clock ranges) and decoded as arrays; only the choice between
    overlapping candidates, which real streams never have, is a Python loop over valid ones.
    """
    L = witmotion.WIFI_LEN
    tail, rejected = b"", 0
    with open(raw, "rb") as fh:
        while True:
            data = fh.read(CHUNK)
            buf = tail + data
            if not buf:
                return
            a = np.frombuffer(buf, np.uint8)
            limit = len(buf) - L   # a candidate must be whole
            starts = np.fromiter((m.start() for m in _WIFI_HEAD.finditer(buf) if m.start() <= limit), np.int64)
            if starts.size:
                f = a[starts[:, None] + np.arange(L)]
                ms = f[:, 18].astype(np.int64) | (f[:, 19].astype(np.int64) << 8)
                ok = ((f[:, 52] == 13) & (f[:, 53] == 10) & (f[:, 13] <= 12) & (f[:, 14] <= 31) & (f[:, 15] <= 23)
                      & (f[:, 16] <= 59) & (f[:, 17] <= 59) & (ms <= 999))
                keep, end = [], -1
                for i in np.flatnonzero(ok):   # greedy, in order, never overlapping
                    if starts[i] >= end:
                        keep.append(i)
                        end = starts[i] + L
                keep = np.array(keep, np.int64)
            else:
                keep, end = np.zeros(0, np.int64), -1
            # bytes before nxt are settled; the rest could still begin a frame the next read completes
            nxt = max(end, len(buf) - (L - 1), 0) if data else len(buf)
            rejected += nxt - L * keep.size
            tail = buf[nxt:]
            if keep.size:
                fk = f[keep]
                words = fk[:, 20:52].copy().view("<i2").astype(np.float64)
                vals = np.empty((keep.size, 10))
                vals[:, :3] = words[:, 0:3] * _WIFI_SCALES[0:3]
                vals[:, 3:6] = words[:, 3:6] * _WIFI_SCALES[3:6]
                vals[:, 6:9] = words[:, 9:12] * _WIFI_SCALES[6:9]
                vals[:, 9] = words[:, 12] / 100.0
                dev = fk[:, 15] * 3600.0 + fk[:, 16] * 60.0 + fk[:, 17] + ms[keep] / 1000.0
                yield vals, dev, rejected
            elif not data:
                yield np.zeros((0, 10)), np.zeros(0), rejected
            if not data:
                return


def decode_capture(raw: str | Path, fmt: str, rate_hz: float | None = None) -> tuple[dict, dict]:
    """Decode a raw WitMotion byte capture into the columns of a Recording's imu.csv, in memory.

    For captures of any size, :func:`decode_to_csv` streams to a file with flat memory.

    Parameters
    ----------
    raw : path
        The captured bytes (e.g. ``nc -u -l 1399 > capture.bin``).
    fmt : str
        The sensor's framing: one of ``witmotion.PARSERS``.
    rate_hz : float, optional
        The sample rate [Hz] for ``t_s`` when the capture carries no usable device clock.

    Returns
    -------
    (dict, dict)
        The columns (``IMU_COLUMNS``) and counts: ``samples``, ``bytes``, ``rejected_bytes``.
    """
    parts, counts = [], None
    for cols, counts in _decode(raw, fmt, rate_hz):
        parts.append(cols)
    return {k: np.concatenate([c[k] for c in parts]) for k in IMU_COLUMNS}, counts


def _decode(raw, fmt, rate_hz):
    """(columns, counts) per chunk, times from the device clock (unwrapped) or from ``rate_hz``."""
    raw = _check(raw, fmt, rate_hz)
    n, clock_ok, rejected, size = _survey(raw, fmt)
    counts = {"samples": n, "bytes": size, "rejected_bytes": rejected, "clock": "device" if clock_ok else "rate"}
    if n == 0:
        raise DecodeError(f"{raw}: no {fmt} frame in {size} bytes ({rejected} rejected); is fmt right?")
    if not clock_ok and not rate_hz:
        raise DecodeError("the capture has no usable device clock (not set, or not streamed): "
                          "give the sample rate as rate_hz")
    clock, k = _Clock(), 0
    if fmt == "wt901wifi":
        for vals, dev, _ in _wifi_blocks(raw):
            if not len(dev):
                continue
            t = clock.block(dev) if clock_ok else (k + np.arange(len(dev))) / rate_hz
            k += len(dev)
            cols = {"t_s": t, "device_time_s": dev if clock_ok else np.full(len(dev), np.nan)}
            cols.update(zip(IMU_COLUMNS[2:], vals.T))
            yield cols, counts
        return
    for _, samples in _chunks(raw, fmt):
        if not samples:
            continue
        if clock_ok:
            t = np.array([clock(s.device_time_s) for s in samples])
        else:
            t = (k + np.arange(len(samples))) / rate_hz
        k += len(samples)
        cols = _columns(samples, t)
        if not clock_ok:
            cols["device_time_s"] = np.full(len(samples), np.nan)
        yield cols, counts


def decode_to_csv(raw: str | Path, fmt: str, out: str | Path, rate_hz: float | None = None) -> dict:
    """Decode a capture into ``out`` (imu.csv columns), streaming: memory does not grow with its size.

    Returns the counts of :func:`decode_capture`.
    """
    import os
    import stat
    import tempfile
    out = Path(out)
    if out.is_dir():
        raise DecodeError(f"{out} is a folder; give the imu.csv file to write")
    if out.exists() and not stat.S_ISREG(out.stat().st_mode):
        raise DecodeError(f"{out} is not a regular file (a device or a FIFO); give the imu.csv file to write")
    counts, first = None, True
    try:
        fd, name = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".part", dir=out.parent if str(out.parent) else ".")
    except OSError as exc:
        raise DecodeError(f"{out}: cannot write there ({exc.strerror or exc})") from None
    tmp = Path(name)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            line = ",".join(["%.6f"] * len(IMU_COLUMNS))
            for cols, counts in _decode(raw, fmt, rate_hz):
                if first:
                    fh.write(",".join(IMU_COLUMNS) + "\n")
                    first = False
                rows = np.column_stack([cols[k] for k in IMU_COLUMNS]).tolist()
                text = "\n".join([line % tuple(r) for r in rows]) + "\n"
                fh.write(text.replace(",nan", ","))   # an unknown value is an empty cell
        tmp.replace(out)    # a failed decode leaves no half-written imu.csv behind
    except OSError as exc:
        raise DecodeError(f"{out}: cannot write ({exc.strerror or exc})") from None
    finally:
        if tmp.exists():
            tmp.unlink()
    return counts
