"""``olident demo``: the whole chain on the simulated rig, ending in a PDF."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from olident.commands.common import describe

EXAMPLES = """\
examples:
  olident demo                         # about a minute and a half; ends by printing where the PDF is
  olident demo --out reports/demo.pdf --work demo-work   # keep the recordings and plans in ./demo-work
"""


def add_parser(sub) -> None:
    d = sub.add_parser("demo", help="the whole chain on the simulated rig, ending in a PDF",
                       description=describe(EXAMPLES, "Five free-vibration recordings, fit, simulate, three trajectory "
                       "trials, analyze and report, all on the simulated rig: no hardware needed."),
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    d.add_argument("--out", type=Path, default=Path("reports/demo.pdf"), metavar="FILE.pdf",
                   help="the PDF to write (default reports/demo.pdf)")
    d.add_argument("--work", type=Path, default=Path("reports/demo-work"), metavar="DIR",
                   help="where the recordings and JSON go (a folder the demo made is replaced on each run; "
                        "another non-empty folder is refused)")
    d.add_argument("--rig", default="sim", metavar="NAME|FILE.toml", help="a simulated rig profile (default sim)")
    d.set_defaults(func=cmd_demo)


def cmd_demo(args) -> int:
    from olident.reporting.demo import demo  # start-up: loaded only when the command runs

    rep = demo(args.out, args.work, args.rig, progress=lambda msg: print(f"olident demo {msg}", file=sys.stderr))
    (args.work / "sections.json").write_text(json.dumps(rep.summary()))
    print(rep.path)
    return 0
