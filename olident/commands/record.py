"""``olident record``: log the bench's devices into a Recording folder (ARCHITECTURE §3)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .common import load_toml

EXAMPLES = """\
examples:
  olident record --rig acquisition/sim.toml --experiment free-vibration --duration 10 --out data/run1
  olident record --rig acquisition/bench-2m.toml --duration 60 --load-kg 6.6 --sag-m 0.09 --out runs/fv1
  olident fit data/run1                # then identify the line from it
"""
DEFAULT_RIG = Path("acquisition/sim.toml")


class RecordError(ValueError):
    pass


def add_parser(sub) -> None:
    p = sub.add_parser("record", help="log the IMU, lasers and joints (or the simulated rig) into a Recording",
                       description=EXAMPLES + "\nRecord every device of a rig profile into one Recording folder: "
                       "one CSV per stream on one clock, run.json saying how the run went. Ctrl-C ends cleanly.",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--rig", type=Path, default=DEFAULT_RIG, help=f"rig profile (default {DEFAULT_RIG}, the simulated rig)")
    p.add_argument("--experiment", choices=("free-vibration",), default="free-vibration",
                   help="free-vibration (trajectory trials follow with issue 5)")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds (default: until Ctrl-C)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="the Recording folder to create")
    p.add_argument("--load-kg", type=float, help="test weight (default the rig's m0)")
    p.add_argument("--sag-m", type=float, help="static mid-span sag of the test weight")
    p.add_argument("--force", action="store_true", help="write into a non-empty folder")
    p.set_defaults(func=cmd_record)


def load_profile(path: Path) -> dict:
    return load_toml(path, RecordError, "rig profile")


def build_devices(cfg: dict, folder: Path):
    """Devices of the profile, with the simulated rig started when the profile says so."""
    from ..acquisition.laser import LaserProfile
    from ..acquisition.recorder import ImuUdp, JointsCan, LaserPoll

    sim = None
    devices = []
    imu = cfg.get("imu")
    if imu:
        if imu.get("transport", "udp") != "udp":
            raise RecordError("only the UDP transport of the WT901WIFI is wired into the recorder yet")
        devices.append(ImuUdp("imu", imu.get("host", "0.0.0.0"), int(imu.get("port", 1399))))
    if cfg.get("rig", {}).get("simulated"):
        from ..acquisition.sim.rig import SimRig
        sim = SimRig(cfg, imu_port=devices[0].listener.port if imu else 9)
    for axis in ("laser_x", "laser_y"):
        lc = cfg.get(axis)
        if not lc:
            continue
        fields = {k: v for k, v in lc.items() if k in LaserProfile.__dataclass_fields__ and k != "port"}
        port = sim.lasers[axis].port if sim and lc.get("port") == "sim" else lc["port"]
        try:
            devices.append(LaserPoll(axis, LaserProfile(port=port, **fields)))
        except OSError as exc:
            raise RecordError(f"{axis}: cannot open {port} ({exc})") from None
    jc = cfg.get("joints")
    if jc:
        channel = sim.can_channel if sim and jc.get("channel") == "sim" else jc["channel"]
        devices.append(JointsCan("joints", jc.get("interface", "socketcan"), channel, dict(jc["motors"]),
                                 float(jc.get("rate_hz", 100)), folder, int(jc.get("protocol_version", 4))))
    return devices, sim


def cmd_record(args) -> int:
    from ..acquisition.recorder import Recorder

    cfg = load_profile(args.rig)
    if args.out.exists() and any(args.out.iterdir()) and not args.force:
        raise RecordError(f"{args.out} is not empty; choose a new folder (or --force)")
    args.out.mkdir(parents=True, exist_ok=True)
    devices, sim = build_devices(cfg, args.out)
    rig = cfg.get("rig", {})
    masses = rig.get("masses", {})
    info = {"rig": {"profile": str(args.rig), **rig,
                    "devices": {k: cfg[k] for k in ("imu", "laser_x", "laser_y", "joints") if k in cfg}},
            "experiment": {"kind": args.experiment, "load_kg": args.load_kg or masses.get("m0_kg"),
                           "sag_m": args.sag_m}}
    if sim:
        info["simulation"] = {k: cfg.get(k) for k in ("line", "free_vibration", "noise")}
    try:
        status = Recorder(args.out, devices, info).run(args.duration)
    finally:
        if sim:
            sim.stop()
    if sim:  # what the fakes delivered, so a reader can check that nothing delivered was lost
        import json
        import os
        run_json = args.out / "run.json"
        doc = json.loads(run_json.read_text())
        doc["simulated_devices"] = {"imu_frames_sent": sim.imu.sent, "imu_frames_dropped": sim.imu.dropped,
                                    "motor_replies": sim.motors.answered}
        tmp = args.out / "run.json.tmp"
        tmp.write_text(json.dumps(doc, indent=2, ensure_ascii=False))
        os.replace(tmp, run_json)
    print(f"olident record: {status}; recording in {args.out}", file=sys.stderr)
    return {"complete": 0, "interrupted": 130}.get(status, 1)
