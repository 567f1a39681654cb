"""``olident decode``: a raw WitMotion capture (``nc -u -l 1399 > capture.bin``) into imu.csv."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from olident.commands.common import describe
from olident.protocols import witmotion

EXAMPLES = """\
examples:
  olident data --copy data           # the sample data, with two captures, into ./data
  olident decode --format wt901wifi data/formats/wt901wifi.bin --out imu.csv
  olident decode --format wt901 data/formats/wt901-serial.bin --rate 100 --out imu-serial.csv
  # a capture of your own WT901WIFI's UDP stream: nc -u -l 1399 > capture.bin
"""


def add_parser(sub) -> None:
    p = sub.add_parser("decode", help="turn a raw WitMotion capture into imu.csv",
                       description=describe(EXAMPLES, "Parse a raw byte capture of a WitMotion sensor and write the "
                       "samples in the imu.csv schema of a Recording."),
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("raw", type=Path, metavar="RAW", help="the captured bytes")
    p.add_argument("--format", required=True, choices=sorted(witmotion.PARSERS), help="the sensor's framing")
    p.add_argument("--out", type=Path, required=True, metavar="imu.csv")
    p.add_argument("--rate", type=float, metavar="HZ",
                   help="sample rate for t_s when the capture carries no usable device clock")
    p.set_defaults(func=cmd_decode)


def cmd_decode(args) -> int:
    from olident.acquisition.decode import decode_to_csv  # start-up: loaded only when the command runs

    n = decode_to_csv(args.raw, args.format, args.out, args.rate)
    print(f"olident decode: {n['samples']} samples from {n['bytes']} bytes "
          f"({n['rejected_bytes']} rejected) written to {args.out}", file=sys.stderr)
    return 0
