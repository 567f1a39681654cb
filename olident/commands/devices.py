"""``olident devices``: what this computer can reach, to set a rig profile up."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from olident.commands.common import describe

EXAMPLES = """\
examples:
  olident devices                                   # serial ports, CAN interfaces, 3 s of UDP 1399
  olident devices --write-profile my-rig.toml       # a profile drafted from what was found
  olident devices --listen 0 --json                 # no UDP, machine-readable
  olident devices --bind 192.168.4.2 --listen 5     # listen on the sensor's network only (hardware)
"""


def add_parser(sub) -> None:
    p = sub.add_parser("devices", help="list serial ports, CAN interfaces and WT901WIFI senders; draft a profile",
                       description=describe(EXAMPLES, "List the serial ports (with USB vendor and product IDs), the "
                                            "CAN interfaces python-can can open and, for a few seconds, the WT901WIFI "
                                            "sensors sending UDP to this computer (address, device ID, frame rate)."),
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--listen", type=float, default=3.0, metavar="S", help="seconds to listen on UDP (0: none; default 3)")
    p.add_argument("--bind", default="0.0.0.0", metavar="ADDR",
                   help="address to listen on (default every interface, to find the sensor)")
    p.add_argument("--port", type=int, default=1399, help="UDP port the sensor sends to (default 1399)")
    p.add_argument("--write-profile", type=Path, metavar="FILE.toml", help="draft a rig profile from what was found")
    p.add_argument("--force", action="store_true", help="with --write-profile: overwrite FILE")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=cmd_devices)


def cmd_devices(args) -> int:
    from olident.acquisition.discover import bind_address, discover, draft_profile  # start-up: loaded only when it runs

    bind_address(args.bind)   # said before "listening on …" quotes it
    if args.listen and 0 < args.listen <= 60:
        print(f"olident devices: listening {args.listen:g} s on UDP {args.bind}:{args.port} …", file=sys.stderr)
    found = discover(listen_s=args.listen, bind=args.bind, port=args.port)
    print(json.dumps(found.summary(), indent=2) if args.json else found.report())
    if args.write_profile:
        out = draft_profile(found, args.write_profile, overwrite=args.force)
        print(f"olident devices: profile drafted in {out}; check it, then: olident record --rig {out}", file=sys.stderr)
    return 0
