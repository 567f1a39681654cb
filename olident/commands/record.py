"""``olident record``: log the bench's devices into a Recording folder (docs/formats.md)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import RecordError
from .common import load_toml

EXAMPLES = """\
examples:
  olident record --rig acquisition/sim.toml --experiment free-vibration --duration 10 --out data/run1
  olident record --rig acquisition/bench-2m.toml --duration 60 --load-kg 6.6 --sag-m 0.09 --out runs/fv1
  olident fit data/run1                # then identify the line from it
"""
DEFAULT_RIG = Path("acquisition/sim.toml")




def add_parser(sub) -> None:
    p = sub.add_parser("record", help="log the IMU, lasers and joints (or the simulated rig) into a Recording",
                       description=EXAMPLES + "\nRecord every device of a rig profile into one Recording folder: "
                       "one CSV per stream on one clock, run.json saying how the run went. Ctrl-C ends cleanly.",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--rig", type=Path, default=DEFAULT_RIG, help=f"rig profile (default {DEFAULT_RIG}, the simulated rig)")
    p.add_argument("--experiment", choices=("free-vibration", "trajectory"), default="free-vibration")
    p.add_argument("--plan", type=Path, metavar="PLAN.csv",
                   help="trajectory: the commanded plan (t_s, theta2_deg, theta3_deg), e.g. from `olident simulate --out`")
    p.add_argument("--desired-from", type=Path, metavar="ORIGINAL.csv",
                   help="trajectory: the original plan whose rigid path is the desired one (default: original.csv "
                        "beside --plan, else the plan itself)")
    p.add_argument("--strategy", help="trajectory: the strategy's name (default: the plan file's stem)")
    p.add_argument("--plan-start", type=float, default=1.0, metavar="S",
                   help="trajectory: when the plan starts on the recording's clock (default 1 s)")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds (default: until Ctrl-C)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="the Recording folder to create")
    p.add_argument("--load-kg", type=float, help="test weight (default the rig's m0)")
    p.add_argument("--sag-m", type=float, help="static mid-span sag of the test weight")
    p.add_argument("--force", action="store_true", help="write into a non-empty folder")
    p.set_defaults(func=cmd_record)


def load_profile(path: Path) -> dict:
    return load_toml(path, RecordError, "rig profile")


def read_plan(path: Path):
    from ..recording import read_signal
    from ..recording import InputError
    try:
        a = read_signal(path, time="t_s", signal="theta2_deg")
        b = read_signal(path, time="t_s", signal="theta3_deg")
    except InputError as exc:
        raise RecordError(f"plan: {exc}") from None
    return a.t, a.y, b.y


def trajectory_files(args, cfg: dict) -> tuple[dict, tuple]:
    """plan.csv and desired.csv into the Recording (docs/formats.md), and the plan itself."""
    import numpy as np

    from ..recording import write_csv

    if args.plan is None:
        raise RecordError("--experiment trajectory needs --plan PLAN.csv (e.g. from `olident simulate --out`)")
    t, th2, th3 = read_plan(args.plan)
    src = args.desired_from or (args.plan.parent / "original.csv")
    if not src.exists():
        src = args.plan
    dt_, d2, d3 = read_plan(src)
    geo = cfg.get("rig", {}).get("geometry", {})
    l1, l2, l3 = geo.get("l1_m", 0.1), geo.get("l2_m", 0.2), geo.get("l3_m", 0.2)
    r2, r3 = np.radians(d2), np.radians(d3)
    # docs/model.md §9: the ideal rigid path of the original plan with a level, unmoving base
    x = l1 + l2 * np.cos(r2) + l3 * np.cos(r2 + r3)
    y = l2 * np.sin(r2) + l3 * np.sin(r2 + r3)
    write_csv(args.out / "plan.csv", {"t_s": t, "theta2_deg": th2, "theta3_deg": th3})
    write_csv(args.out / "desired.csv", {"t_s": dt_, "x_mm": 1e3 * x, "y_mm": 1e3 * y})
    exp = {"kind": "trajectory", "strategy": args.strategy or args.plan.stem, "plan": "plan.csv",
           "desired": "desired.csv", "plan_start_s": args.plan_start, "plan_source": str(args.plan),
           "desired_source": str(src)}
    return exp, (t, th2, th3)


def build_devices(cfg: dict, folder: Path, trajectory=None):
    """Devices of the profile, with the simulated rig started when the profile says so.

    ``trajectory``: (plan_t, θ2°, θ3°, start_s) for a simulated trajectory trial.
    """
    from ..acquisition.laser import LaserProfile
    from ..acquisition.recorder import ImuStream, JointsCan, LaserPoll

    sim = None
    devices = []
    imu = cfg.get("imu")
    if imu:
        transport = imu.get("transport", "udp")
        try:
            devices.append(ImuStream("imu", transport, imu.get("format", "wt901wifi"), imu.get("host", "0.0.0.0"),
                                     int(imu.get("port", 1399)), imu.get("device"), int(imu.get("baudrate", 115200))))
        except (ValueError, OSError) as exc:
            raise RecordError(f"imu: {exc}") from None
        if transport != "udp" and cfg.get("rig", {}).get("simulated"):
            raise RecordError("the simulated WT901WIFI sends UDP: set [imu] transport = \"udp\"")
    if cfg.get("rig", {}).get("simulated"):
        from ..acquisition.sim.rig import SimRig, TrajectoryMotion
        motion = TrajectoryMotion(cfg, *trajectory) if trajectory is not None else None
        sim = SimRig(cfg, imu_port=devices[0].source.port if imu else 9, trajectory=motion)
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
                                 float(jc.get("rate_hz", 100)), folder, int(jc.get("protocol_version", 4)),
                                 protocol=jc.get("protocol", "rmd"), counts_per_rev=int(jc.get("counts_per_rev", 4096))))
    return devices, sim


def cmd_record(args) -> int:
    from ..acquisition.recorder import Recorder

    cfg = load_profile(args.rig)
    if args.out.exists() and any(args.out.iterdir()) and not args.force:
        raise RecordError(f"{args.out} is not empty; choose a new folder (or --force)")
    args.out.mkdir(parents=True, exist_ok=True)
    rig = cfg.get("rig", {})
    masses = rig.get("masses", {})
    motion = None
    if args.experiment == "trajectory":
        experiment, plan = trajectory_files(args, cfg)
        motion = (*plan, args.plan_start)
    else:
        experiment = {"kind": "free-vibration", "load_kg": args.load_kg or masses.get("m0_kg"), "sag_m": args.sag_m}
    devices, sim = build_devices(cfg, args.out, motion)
    info = {"rig": {"profile": str(args.rig), **rig,
                    "devices": {k: cfg[k] for k in ("imu", "laser_x", "laser_y", "joints") if k in cfg}},
            "experiment": experiment}
    if sim:
        info["simulation"] = {k: cfg.get(k) for k in ("line", "free_vibration", "noise")}
    try:
        status = Recorder(args.out, devices, info).run(args.duration, t0=sim.t0 if sim else None)
    finally:
        if sim:
            sim.stop()
    if sim:  # what the fakes delivered, so a reader can check that nothing delivered was lost
        import json
        import os
        run_json = args.out / "run.json"
        doc = json.loads(run_json.read_text())
        doc["simulated_devices"] = {"imu_frames_sent": sim.imu.sent, "imu_frames_dropped": sim.imu.dropped,
                                    "motor_replies": sim.motors.answered, "noise_seed": sim.seed}
        tmp = args.out / "run.json.tmp"
        tmp.write_text(json.dumps(doc, indent=2, ensure_ascii=False))
        os.replace(tmp, run_json)
    print(f"olident record: {status}; recording in {args.out}", file=sys.stderr)
    return {"complete": 0, "interrupted": 130}.get(status, 1)
