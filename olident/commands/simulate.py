"""``olident simulate``: the coupled model over the paper's strategies, as a table, JSON, CSV and figures."""
from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from .. import __version__
from ..model import coupled, forcing, kinematics, span as span_mod
from ..model.params import Arm, Line
from .common import load_toml

SCHEMA = "olident.simulate/1"
NODE_S = {2: 4.3, 10: 3.5}   # the paper's node times (§4.1, §4.2)
SPAN10_SAG_M = 0.02          # placeholder mid-span sag of the 10 m line: the paper gives none; more
                             # than ~24 mm puts the compensated end out of the forearm's reach

EXAMPLES = """\
examples:
  olident simulate                                   # the paper's 2 m case, all strategies, paper forcing
  olident simulate --forcing newton                  # the physically consistent forcing
  olident simulate --line fit.json --strategy adjust2 --json
  olident simulate --k 6468 --c 12.54 --mass 6.6 --out sim/   # CSV plans and PNG figures
  olident simulate --span 10 --forcing newton
"""


class SimulateError(ValueError):
    """Bad simulation input: the message says which."""


def add_parser(sub) -> None:
    p = sub.add_parser(
        "simulate", help="the rigid–flexible coupled model: trajectories, line response, compensation",
        description=EXAMPLES + "\nPredict the line's motion under the robot and the end effector's path for "
        "the original cubic plan and the compensation strategies (docs/model.md §2–§7).",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", type=Path, metavar="FILE.toml",
                   help="[arm] m0_kg m2_kg m3_kg l2_m l3_m; [line] k_N_m c_Ns_m mass_kg; [plan] start_deg "
                        "end_deg duration_s node_s; [span] support_to_robot_m dH_max_m; [simulation] dt_s tail_s")
    p.add_argument("--span", type=int, choices=(2, 10), default=2, help="line span in m (default 2, the bench)")
    p.add_argument("--span-sag", type=float, metavar="M",
                   help=f"with --span 10: mid-span static sag under the robot, calibrates EI (default {SPAN10_SAG_M} m, "
                        "a placeholder)")
    p.add_argument("--line", type=Path, metavar="FIT.json", help="k, c, mass from `olident fit --json` (its aggregate)")
    p.add_argument("--k", type=float, metavar="N/m", help="line stiffness (default 6468)")
    p.add_argument("--c", type=float, metavar="N*s/m", help="line damping (default 12.54)")
    p.add_argument("--mass", type=float, metavar="KG", help="vibrating mass (default 6.6)")
    p.add_argument("--strategy", default="all", choices=coupled.STRATEGIES + ("all",),
                   help="original: the cubic plan; adjust1/adjust2: the paper's strategies 1 and 2; zv/zvd: "
                        "shaped cubic to the compensated end; period: strategy 1 lasting whole line periods")
    p.add_argument("--forcing", choices=forcing.MODELS, default="paper",
                   help="paper: Eq. (10) as published; newton: the physically consistent reaction (docs/model.md §4)")
    p.add_argument("--duration", type=float, metavar="S", help="motion duration T (default 5 s)")
    p.add_argument("--node", type=float, metavar="S",
                   help="strategy 2's node time (default the paper's: 4.3 s on 2 m, 3.5 s on 10 m, scaled with T)")
    p.add_argument("--out", type=Path, metavar="DIR", help="write a CSV per strategy and PNG figures there")
    p.add_argument("--json", action="store_true", help=f"print JSON ({SCHEMA})")
    p.set_defaults(func=cmd_simulate)


def _positive(name, v):
    if v is not None and not (v > 0 and math.isfinite(v)):
        raise SimulateError(f"{name} must be a positive number, not {v:g}")
    return v


def line_from_fit(path: Path) -> dict:
    """k, c and mass from the JSON of `olident fit` (its aggregate when there are several runs)."""
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise SimulateError(f"{path}: no such file") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SimulateError(f"{path}: not valid JSON ({exc})") from None
    if isinstance(doc, list):
        aggs = [d for d in doc if isinstance(d, dict) and d.get("kind") == "aggregate"]
        runs = [d for d in doc if isinstance(d, dict) and d.get("kind") == "run"]
        doc = aggs[0] if aggs else (runs[0] if runs else None)
    if not isinstance(doc, dict) or doc.get("schema") != "olident.fit/1":
        raise SimulateError(f"{path}: not the output of `olident fit --json` (schema olident.fit/1)")
    params = doc.get("params", {})
    if "k" not in params or "c" not in params:
        raise SimulateError(f"{path}: holds no k and c; run `olident fit` with --mass")
    mass = doc.get("mass_kg")
    if mass is None:
        # k = m·ωn² gives the mass back
        mass = params["k"]["value"] / params["omega_n"]["value"] ** 2
    return {"k": params["k"]["value"], "c": params["c"]["value"], "mass": float(mass), "source": str(path)}


def load_config(path: Path) -> dict:
    return load_toml(path, SimulateError)


def make_setup(args) -> tuple[coupled.Setup, dict]:
    cfg = load_config(args.config) if args.config else {}
    known = {"arm", "line", "plan", "span", "simulation"}
    unknown = set(cfg) - known
    if unknown:
        raise SimulateError(f"{args.config}: unknown section(s) {', '.join(sorted(unknown))}; "
                            f"known: {', '.join(sorted(known))}")
    a, ln, pl, sp, sim = (cfg.get(k, {}) for k in ("arm", "line", "plan", "span", "simulation"))
    arm = Arm(m0=a.get("m0_kg", 6.6), m2=a.get("m2_kg", 0.7), m3=a.get("m3_kg", 0.7),
              l2=a.get("l2_m", 0.2), l3=a.get("l3_m", 0.2))
    line = {"k": ln.get("k_N_m", 6468.0), "c": ln.get("c_Ns_m", 12.54), "mass": ln.get("mass_kg", arm.m0),
            "source": "paper" if not ln else str(args.config)}
    if args.line:
        line = line_from_fit(args.line)
    for name in ("k", "c", "mass"):
        v = _positive(f"--{name}", getattr(args, name))
        if v is not None:
            line[name] = v
            line["source"] = "flags"
    bench = Line(line["k"], line["c"], line["mass"])
    info = {"source": line["source"], "span_m": args.span}
    if args.span == 10:
        # EI calibrated from the long line's mid-span sag under the robot (docs/model.md §7); the line
        # under the robot is then the SDOF of the beam's mid-span stiffness, with the bench's ζ
        sag = _positive("--span-sag", args.span_sag) or SPAN10_SAG_M
        P = arm.m0 * arm.g
        EI = span_mod.ei_from_sag(sag, 10.0, P)
        k10 = span_mod.stiffness_at(5.0, 10.0, EI)
        c10 = 2 * bench.zeta * math.sqrt(k10 * bench.mass)
        bench = Line(k10, c10, bench.mass)
        a_pos = np.linspace(0.5, 9.5, 19)
        info.update({"EI_N_m2": EI, "sag_m": sag,
                     "assumption": ("EI from --span-sag" if args.span_sag else
                                    f"placeholder sag {SPAN10_SAG_M} m (the paper gives none): pass --span-sag")
                     + "; the bench's damping ratio kept",
                     "sag_profile": {"a_m": a_pos.tolist(),
                                     "sag_mm": (1e3 * span_mod.under_load(a_pos, 10.0, EI, arm.m0 * arm.g)).tolist()}})
    T = _positive("--duration", args.duration if args.duration is not None else pl.get("duration_s", 5.0))
    start = tuple(math.radians(v) for v in pl.get("start_deg", (0.0, 90.0)))
    end = tuple(math.radians(v) for v in pl.get("end_deg", (18.0, 30.0)))
    node = args.node if args.node is not None else pl.get("node_s", NODE_S[args.span] * T / 5.0)
    setup = coupled.Setup(arm=arm, line=bench, start=start, end=end, T=T, node_s=node, forcing=args.forcing,
                          span_m=float(args.span), support_to_robot_m=sp.get("support_to_robot_m"),
                          dH_max_m=sp.get("dH_max_m"), tail_s=sim.get("tail_s", 3.0), dt=sim.get("dt_s", 1e-3))
    return setup, info


def cmd_simulate(args) -> int:
    setup, info = make_setup(args)
    names = list(coupled.STRATEGIES) if args.strategy == "all" else [args.strategy]
    runs = {}
    for i, name in enumerate(names, 1):
        print(f"olident simulate: {name} ({i}/{len(names)})", file=sys.stderr) if sys.stderr.isatty() else None
        try:
            runs[name] = coupled.run_strategy(setup, name)
        except (kinematics.Unreachable, ValueError) as exc:
            raise SimulateError(f"strategy {name}: {exc}") from None
    ln = setup.line
    doc = {"schema": SCHEMA, "olident_version": __version__, "forcing": setup.forcing,
           "line": {"k": ln.k, "c": ln.c, "mass": ln.mass, "omega_n": ln.omega_n, "zeta": ln.zeta,
                    "source": info["source"]},
           "plan": {"duration_s": setup.T, "start_deg": [math.degrees(v) for v in setup.start],
                    "end_deg": [math.degrees(v) for v in setup.end], "node_s": setup.node_s},
           "compensation": {"dH_max_mm": 1e3 * setup.dH_max, "support_to_robot_m": setup.L,
                            "dH_end_mm": 1e3 * coupled.sag_correction(
                                setup, kinematics.forward(*setup.end, setup.arm.l2, setup.arm.l3)[0])},
           "span": {k: v for k, v in info.items() if k != "source"},
           "strategies": {n: r.metrics for n, r in runs.items()}}
    if args.out:
        write_outputs(args.out, runs, setup)
        print(f"olident simulate: CSV and figures written to {args.out}", file=sys.stderr)
    if args.json:
        print(json.dumps(doc, indent=2, ensure_ascii=False))
    else:
        print(format_table(doc))
    return 0


def format_table(doc: dict) -> str:
    ln = doc["line"]
    head = (f"olident simulate — {doc['forcing']} forcing, line k = {ln['k']:.1f} N/m, c = {ln['c']:.3g} N·s/m, "
            f"m = {ln['mass']:.3g} kg (ωn = {ln['omega_n']:.3f} rad/s, ζ = {ln['zeta']:.4f}); "
            f"T = {doc['plan']['duration_s']:g} s, span {doc['span']['span_m']} m")
    cols = ("strategy", "peak|f0| N", "max|I| N·s", "min y0 mm", "final y0 mm", "p2p y0 mm", "residual mm",
            "e max mm", "e mean mm", "e RMSE mm", "resid −10%/+10% ωn mm")
    lines = [head, "", f"{cols[0]:<10}" + "".join(f"{c:>12}" for c in cols[1:-1]) + f"  {cols[-1]}"]
    for name, m in doc["strategies"].items():
        e = m["end_error"]
        pm = (f"{m['residual_mm_wn_minus10']:.3g} / {m['residual_mm_wn_plus10']:.3g}"
              if "residual_mm_wn_minus10" in m else "—")
        imp = max((abs(i) for i in m["impulses_Ns"]), default=0.0)
        vals = (m["f0_peak_N"], imp, m["y0_min_mm"], m["y0_final_mm"], m["y0_p2p_mm"], m["residual_mm"],
                e["max_mm"], e["mean_mm"], e["rmse_mm"])
        lines.append(f"{name:<10}" + "".join(f"{v:>12.4g}" for v in vals) + f"  {pm}")
    lines.append("\ny0: the line under the robot, from the unloaded line (mm, negative = down); e: end "
                 "error against the original plan's rigid path, over the motion; residual: vibration "
                 "amplitude after the motion ends")
    return "\n".join(lines)


def write_outputs(out: Path, runs: dict, setup: coupled.Setup) -> None:
    from ..recording import write_csv
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    for name, r in runs.items():
        step = max(1, int(round(0.005 / setup.dt)))  # 200 Hz is plenty for a motor controller's plan
        s = slice(None, None, step)
        write_csv(out / f"{name}.csv", {
            "t_s": r.t[s], "theta2_deg": np.degrees(r.theta2[s]), "theta3_deg": np.degrees(r.theta3[s]),
            "dtheta2_dps": np.degrees(r.rates[0][s]), "dtheta3_dps": np.degrees(r.rates[1][s]),
            "ddtheta2_dps2": np.degrees(r.accels[0][s]), "ddtheta3_dps2": np.degrees(r.accels[1][s]),
            "f0_N": r.f0[s], "y0_mm": 1e3 * r.y_base[s], "x_rigid_mm": 1e3 * r.x_rigid[s],
            "y_rigid_mm": 1e3 * r.y_rigid[s], "x_flex_mm": 1e3 * r.x_rigid[s], "y_flex_mm": 1e3 * r.y_flex[s],
            "y_desired_mm": 1e3 * r.y_des[s]})
    figs = {
        "end_trajectories.png": ("end effector Y, flexible line, against the desired rigid path",
                                 lambda r: 1e3 * r.y_flex, "y [mm]", True),
        "joints.png": ("joint 2 (solid) and joint 3 (dashed) plans", None, "angle [deg]", False),
        "forcing.png": (f"force on the line f0 ({setup.forcing} model)", lambda r: r.f0, "f0 [N]", False),
        "line_response.png": ("line under the robot y0", lambda r: 1e3 * r.y_base, "y0 [mm]", False),
    }
    for fname, (title, fn, ylabel, with_desired) in figs.items():
        fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
        for i, (name, r) in enumerate(runs.items()):
            if fn is None:
                ax.plot(r.t, np.degrees(r.theta2), color=f"C{i}", label=name)
                ax.plot(r.t, np.degrees(r.theta3), color=f"C{i}", ls="--")
            else:
                ax.plot(r.t, fn(r), color=f"C{i}", lw=1, label=name)
        if with_desired:
            r0 = next(iter(runs.values()))
            ax.plot(r0.t, 1e3 * r0.y_des, "k:", lw=1.5, label="desired (rigid, original)")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=8)
        fig.savefig(out / fname, dpi=110)
        plt.close(fig)
    if setup.span_m > 2:  # the static sag under the robot along the span (the paper's Figure 20)
        from ..model import span as span_mod
        a = np.linspace(0.02, 0.98, 97) * setup.span_m
        EI = setup.line.k * (setup.span_m / 2) ** 2 * (setup.span_m / 2) ** 2 / (3 * setup.span_m)
        fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
        ax.plot(a, -1e3 * span_mod.under_load(a, setup.span_m, EI, setup.arm.m0 * setup.arm.g))
        ax.set_xlabel("robot position along the span [m]")
        ax.set_ylabel("static sag under the robot [mm]")
        ax.set_title(f"{setup.span_m:g} m span, EI = {EI:.4g} N·m²", fontsize=10)
        fig.savefig(out / "sag_profile.png", dpi=110)
        plt.close(fig)
