"""Raw WitMotion captures into the imu.csv of a Recording (``olident decode``)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import DecodeError, ParameterError
from ..recording import IMU_COLUMNS
from . import witmotion


def decode_capture(raw: str | Path, fmt: str, rate_hz: float | None = None) -> tuple[dict, dict]:
    """Decode a raw WitMotion byte capture into the columns of a Recording's imu.csv.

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
    if fmt not in witmotion.PARSERS:
        raise ParameterError(f"fmt must be one of {', '.join(sorted(witmotion.PARSERS))}, not {fmt!r}")
    if rate_hz is not None and not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ParameterError(f"rate_hz must be a positive number of samples per second, not {rate_hz!r}")
    raw = Path(raw)
    try:
        data = raw.read_bytes()
    except FileNotFoundError:
        raise DecodeError(f"{raw}: no such file") from None
    except IsADirectoryError:
        raise DecodeError(f"{raw}: a folder, not a capture file") from None
    parser = witmotion.PARSERS[fmt]()
    samples = []
    for i in range(0, len(data), 4096):  # as a stream, the way the driver sees it
        samples += parser.feed(data[i:i + 4096])
    if not samples:
        raise DecodeError(f"{raw}: no {fmt} frame in {len(data)} bytes "
                          f"({parser.rejected_bytes} rejected); is fmt right?")
    dev = np.array([np.nan if s.device_time_s is None else s.device_time_s for s in samples])
    clock_ok = np.all(np.isfinite(dev)) and np.ptp(dev) > 0
    if clock_ok:
        # the device clock is the time of day: every step back by more than half a day is a midnight
        dev = dev + 86400 * np.cumsum(np.diff(dev, prepend=dev[0]) < -43200)
        t = dev - dev[0]
        if np.any(np.diff(t) <= 0):
            clock_ok = False
    if not clock_ok:
        if not rate_hz:
            raise DecodeError("the capture has no usable device clock (not set, or not streamed): "
                              "give the sample rate as rate_hz")
        t = np.arange(len(samples)) / rate_hz
    cols = {"t_s": t, "device_time_s": dev if clock_ok else np.full(len(samples), np.nan)}
    arr = lambda get: np.array([get(s) for s in samples], float)  # noqa: E731
    for i, ax in enumerate("xyz"):
        cols[f"acc_{ax}_g"] = arr(lambda s: s.acc_g[i])
    for i, ax in enumerate("xyz"):
        cols[f"gyro_{ax}_dps"] = arr(lambda s: s.gyro_dps[i])
    for i, name in enumerate(("roll", "pitch", "yaw")):
        cols[f"{name}_deg"] = arr(lambda s: s.angle_deg[i])
    cols["temp_c"] = arr(lambda s: math.nan if s.temp_c is None else s.temp_c)
    return {k: cols[k] for k in IMU_COLUMNS}, {"samples": len(samples), "bytes": len(data),
                                                "rejected_bytes": parser.rejected_bytes}
