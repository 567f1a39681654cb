"""Raw WitMotion captures into the imu.csv of a Recording (``olident decode``)."""
from __future__ import annotations

import math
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
        if self.prev is not None and dev - self.prev < -HALF_DAY:
            self.days += 1      # a step back by more than half a day is a midnight
        u = dev + 86400.0 * self.days
        if self.first is None:
            self.first = u
        elif u <= self.last:
            self.ok = False
        self.last, self.prev = u, dev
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
    for parser, samples in _chunks(raw, fmt):
        for s in samples:
            clock(s.device_time_s)
        n += len(samples)
        rejected = parser.rejected_bytes
    usable = clock.ok and n > 1 and clock.last > clock.first
    return n, usable, rejected, raw.stat().st_size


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
    import pandas as pd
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
            for cols, counts in _decode(raw, fmt, rate_hz):
                pd.DataFrame(cols).to_csv(fh, index=False, header=first, float_format="%.6f")
                first = False
        tmp.replace(out)    # a failed decode leaves no half-written imu.csv behind
    except OSError as exc:
        raise DecodeError(f"{out}: cannot write ({exc.strerror or exc})") from None
    finally:
        if tmp.exists():
            tmp.unlink()
    return counts
