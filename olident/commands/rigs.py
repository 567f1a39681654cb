"""``olident rigs``: list the bundled rig profiles, or copy one to edit for a lab's own bench."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from olident import rigs
from olident.commands.common import describe
from olident.errors import ProfileError

EXAMPLES = """\
examples:
  olident rigs                                   # the bundled profiles
  olident rigs --copy bench-2m my-rig.toml       # an editable copy: set the ports, geometry, masses
  olident rigs --show sim                        # print a profile
  olident record --rig my-rig.toml --duration 60 --out runs/fv1   # (hardware)
"""


def add_parser(sub) -> None:
    p = sub.add_parser("rigs", help="list the bundled rig profiles, or copy one to edit",
                       description=describe(EXAMPLES, "Rig profiles are TOML files naming a bench's devices, their "
                       "ports and the geometry. The bundled ones are used by name (--rig sim); a lab's own by path."),
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    g = p.add_mutually_exclusive_group()
    g.add_argument("--copy", nargs=2, metavar=("NAME", "DEST.toml"), help="write an editable copy of a bundled profile")
    g.add_argument("--show", metavar="NAME", help="print a bundled profile")
    p.add_argument("--force", action="store_true", help="with --copy: overwrite DEST")
    p.set_defaults(func=cmd_rigs)


def cmd_rigs(args) -> int:

    if args.copy:
        name, dest = args.copy
        out = rigs.copy(name, Path(dest), overwrite=args.force)
        print(f"olident rigs: {name} copied to {out}; edit it, then: olident record --rig {out}", file=sys.stderr)
        print(out)
        return 0
    if args.show:
        if not rigs.is_name(args.show):
            raise ProfileError(f"{args.show!r}: --show takes the name of a bundled profile ({', '.join(rigs.names())})")
        print(rigs.text(args.show)[0], end="")
        return 0
    width = max(len(n) for n in rigs.names())
    for info in rigs.describe():
        kind = "simulated, no hardware" if info.simulated else "real hardware"
        print(f"{info.name:<{width}}  {info.title} ({kind})")
    return 0
