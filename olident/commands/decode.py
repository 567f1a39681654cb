"""``olident decode``: a raw WitMotion capture (``nc -u -l 1399 > capture.bin``) into imu.csv."""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from ..acquisition import witmotion
from ..errors import DecodeError
from ..recording import IMU_COLUMNS, write_csv

EXAMPLES = """\
examples:
  nc -u -l 1399 > capture.bin        # record the WT901WIFI's UDP stream, then:
  olident decode --format wt901wifi capture.bin --out imu.csv
  olident decode --format wt901 serial.bin --rate 100 --out imu.csv
"""




def add_parser(sub) -> None:
    p = sub.add_parser("decode", help="turn a raw WitMotion capture into imu.csv",
                       description=EXAMPLES + "\nParse a raw byte capture of a WitMotion sensor and write the "
                       "samples in the imu.csv schema of a Recording.",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("raw", type=Path, metavar="RAW", help="the captured bytes")
    p.add_argument("--format", required=True, choices=sorted(witmotion.PARSERS), help="the sensor's framing")
    p.add_argument("--out", type=Path, required=True, metavar="imu.csv")
    p.add_argument("--rate", type=float, metavar="HZ",
                   help="sample rate for t_s when the capture carries no usable device clock")
    p.set_defaults(func=cmd_decode)


def cmd_decode(args) -> int:
    try:
        data = args.raw.read_bytes()
    except FileNotFoundError:
        raise DecodeError(f"{args.raw}: no such file") from None
    parser = witmotion.PARSERS[args.format]()
    samples = []
    for i in range(0, len(data), 4096):  # as a stream, the way the driver sees it
        samples += parser.feed(data[i:i + 4096])
    if not samples:
        raise DecodeError(f"{args.raw}: no {args.format} frame in {len(data)} bytes "
                          f"({parser.rejected_bytes} rejected); is --format right?")
    dev = np.array([np.nan if s.device_time_s is None else s.device_time_s for s in samples])
    clock_ok = np.all(np.isfinite(dev)) and np.ptp(dev) > 0
    if clock_ok:
        dev = np.where(np.diff(dev, prepend=dev[0]) < -43200, dev + 86400, dev)  # midnight wrap
        t = dev - dev[0]
        if np.any(np.diff(t) <= 0):
            clock_ok = False
    if not clock_ok:
        if not args.rate:
            raise DecodeError("the capture has no usable device clock (not set, or not streamed): "
                              "give the sample rate with --rate HZ")
        t = np.arange(len(samples)) / args.rate
    cols = {"t_s": t, "device_time_s": dev if clock_ok else np.full(len(samples), np.nan)}
    arr = lambda get: np.array([get(s) for s in samples], float)  # noqa: E731
    for i, ax in enumerate("xyz"):
        cols[f"acc_{ax}_g"] = arr(lambda s: s.acc_g[i])
    for i, ax in enumerate("xyz"):
        cols[f"gyro_{ax}_dps"] = arr(lambda s: s.gyro_dps[i])
    for i, name in enumerate(("roll", "pitch", "yaw")):
        cols[f"{name}_deg"] = arr(lambda s: s.angle_deg[i])
    cols["temp_c"] = arr(lambda s: math.nan if s.temp_c is None else s.temp_c)
    write_csv(args.out, {k: cols[k] for k in IMU_COLUMNS})
    print(f"olident decode: {len(samples)} samples from {len(data)} bytes "
          f"({parser.rejected_bytes} rejected) written to {args.out}", file=sys.stderr)
    return 0
