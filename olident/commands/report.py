"""``olident report``: one PDF from Recordings and stage JSON."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .common import describe

EXAMPLES = """\
examples:
  olident report data/trajectory/* --out reports/bench.pdf            # computes fit/simulate/analyze as needed
  olident report runs/fv1 runs/fv2 fit.json analyze.json --out reports/lab.pdf
"""


def add_parser(sub) -> None:
    p = sub.add_parser("report", help="one PDF: identification, model, experiment",
                       description=describe(EXAMPLES, "INPUTS are Recording folders (free-vibration or trajectory) and "
                       "the JSON of `olident fit`, `simulate` and `analyze`; missing stages are computed."),
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("inputs", nargs="+", type=Path, metavar="INPUT")
    p.add_argument("--out", type=Path, default=Path("reports/report.pdf"), metavar="FILE.pdf",
                   help="the PDF to write (default reports/report.pdf)")
    p.set_defaults(func=cmd_report)


def cmd_report(args) -> int:
    from ..report.build import report

    rep = report(args.inputs, args.out)
    print(f"olident report: {', '.join(rep.sections)} written to {rep.path}", file=sys.stderr)
    print(rep.path)
    return 0
