"""One trial against the desired path and against the coupled model (Tables 3 and 4), with an
error budget: how much of the mean error the joints, the pitch β1, the static sag and the
vibration of the line each explain."""
from __future__ import annotations

import numpy as np

from olident.analysis import geometry as gm
from olident.analysis.metrics import across_trials, error_metrics, improvement
from olident.analysis.trial import Trial
from olident.errors import AnalysisError
from olident.model import forcing as forcing_mod, line as line_mod, trajectory
from olident.model.params import Arm, Line


def desired_y(trial: Trial):
    return np.interp(trial.tau, trial.desired_t, trial.desired_y)


def model_prediction(trial: Trial, line: Line, forcing: str = "newton", dt: float = 1e-3) -> dict:
    """The commanded plan through the rigid kinematics plus the line's response y0(t).

    The plan's samples are joined linearly, so every sample is a small velocity step: its impulse
    is treated exactly (the first-order-hold view of a sampled plan). y0 is the base relative to the
    unloaded line, as in olident.model.coupled: the static sag −m0·g/k plus the motion about it
    (newton), or the paper's step response.
    """
    geo = trial.geometry
    m = trial.masses
    arm = Arm(m0=m.get("m0_kg", Arm.m0), m2=m.get("m2_kg", Arm.m2), m3=m.get("m3_kg", Arm.m3), l2=geo.l2, l3=geo.l3)
    plan = trajectory.Plan("commanded", trajectory.JointPath(trajectory.linear_path(trial.plan_t, trial.plan_th2)),
                           trajectory.JointPath(trajectory.linear_path(trial.plan_t, trial.plan_th3)),
                           float(trial.plan_t[-1]))
    grid = np.arange(0.0, plan.duration + 1.0, dt)
    f, impulses = forcing_mod.force(forcing, plan, arm, grid)
    y0 = forcing_mod.base_equilibrium(forcing, arm, line.k) + line_mod.response(grid, f, line, impulses=impulses)
    tau = trial.tau
    th2, th3 = plan.theta2(tau), plan.theta3(tau)
    _, ey_rigid = gm.forearm_end(geo, 0.0, th2, th3)
    y0_t = np.interp(tau, grid, y0)
    return {"y_end": ey_rigid + y0_t, "y0": y0_t, "y_plan": ey_rigid, "forcing": forcing}


READINGS_RATIO = 3.0   # measured and geometry-implied laser distances further apart than this: a unit error


def check_units(trial: Trial) -> None:
    """Refuse a trial whose laser distances and geometry cannot both be in their units.

    The lasers read the baffles' distances, which the joint and pitch angles and the geometry imply
    up to the base's motion (millimetres on distances of tenths of a metre). Measured and implied
    distances a factor READINGS_RATIO or more apart are no result but a unit error, and the message
    says which input is the likelier suspect: lengths no bench arm has (mm written as m), or the
    lasers' column (m where mm belong)."""
    geo = trial.geometry
    rx, ry = gm.rebuilt_readings(geo, trial.beta1, trial.theta2, trial.theta3)
    for axis, measured, implied in (("X", trial.x2, rx), ("Y", trial.y2, ry)):
        m, i = float(np.median(np.abs(measured))), float(np.median(np.abs(implied)))
        if i > 0 and m > 0 and 1 / READINGS_RATIO <= m / i <= READINGS_RATIO:
            continue
        reach = geo.l1 + geo.l2 + geo.l3 + geo.l4
        suspect = (f"run.json's rig.geometry gives an arm of {reach:.4g} m (l1…l4): lengths in mm written as m?"
                   if reach > 10.0 else
                   "the laser stream's distances (laser_x.csv, laser_y.csv, in mm): metres written in the mm column?")
        raise AnalysisError(f"{trial.recording}: the {axis} laser reads {1e3 * m:.4g} mm where the geometry and the "
                            f"joint and pitch angles put the baffle at {1e3 * i:.4g} mm, a factor "
                            f"{max(m, i) / max(min(m, i), 1e-300):.3g} apart: not a result but a unit error; "
                            f"suspect {suspect}")


def analyze_trial(trial: Trial, line: Line, forcing: str = "newton") -> dict:
    check_units(trial)
    geo = trial.geometry
    b1, t2, t3 = trial.beta1, trial.theta2, trial.theta3
    _, ey = gm.measured_end(geo, b1, t2, t3, trial.x2, trial.y2)
    yd = desired_y(trial)
    e = ey - yd
    _, yb = gm.base_motion(geo, b1, t2, t3, trial.x2, trial.y2)
    model = model_prediction(trial, line, forcing)
    e_model = model["y_end"] - yd
    # error budget: e = (joints) + (pitch) + (static sag) + (vibration), exactly
    _, ey_joints = gm.forearm_end(geo, 0.0, t2, t3)
    _, ey_pitched = gm.forearm_end(geo, b1, t2, t3)
    parts = {"joints": ey_joints - yd, "pitch": ey_pitched - ey_joints, "static_sag": np.full_like(e, yb.mean()),
             "vibration": yb - yb.mean()}
    resid = e - sum(parts.values())
    budget = {k: 1e3 * float(np.mean(np.abs(v))) for k, v in parts.items()}
    budget["closure_mm"] = 1e3 * float(np.max(np.abs(resid)))  # the four parts add up to e
    # what the model leaves out: it moves the joints exactly as planned and keeps the arm level
    omits = {"tracking": 1e3 * float(np.mean(np.abs(ey_joints - model["y_plan"]))), "pitch": budget["pitch"]}
    return {
        "recording": trial.recording, "strategy": trial.strategy,
        "error": error_metrics(trial.t, e),
        "tracking": tracking(trial),
        "model_error": {**error_metrics(trial.t, e_model), "forcing": forcing},
        "base_motion": {"measured_mean_mm": 1e3 * float(yb.mean()), "measured_p2p_mm": 1e3 * float(np.ptp(yb)),
                        "model_mean_mm": 1e3 * float(model["y0"].mean()), "model_p2p_mm": 1e3 * float(np.ptp(model["y0"])),
                        "rms_difference_mm": 1e3 * float(np.sqrt(np.mean((yb - model["y0"]) ** 2)))},
        "budget_mean_abs_mm": budget,
        "model_omits_mm": omits,
        "alignment": trial.alignment,
        "series": {"t_s": trial.t, "tau_s": trial.tau, "y_measured_mm": 1e3 * ey, "y_desired_mm": 1e3 * yd,
                   "y_model_mm": 1e3 * model["y_end"], "base_measured_mm": 1e3 * yb, "base_model_mm": 1e3 * model["y0"],
                   "beta1_deg": np.degrees(b1), "theta2_deg": np.degrees(t2), "theta3_deg": np.degrees(t3)},
    }


def tracking(trial: Trial) -> dict | None:
    """Servo error per joint (measured − the command in force, °) and what it moves the end by (mm),
    beside the end error: the part of the error budget that is the motors', not the line's. None
    when olident did not drive the joints (joints.csv has no commanded angles)."""
    c = trial.commanded
    if c is None:
        return None
    out = {}
    for j, m, cmd in (("theta2", c["th2"], c["cmd2"]), ("theta3", c["th3"], c["cmd3"])):
        err = m - cmd
        out[j] = {"max_abs_deg": float(np.max(np.abs(err))), "rms_deg": float(np.sqrt(np.mean(err ** 2))),
                  "mean_deg": float(np.mean(err))}
    geo = trial.geometry
    _, y_meas = gm.forearm_end(geo, 0.0, np.radians(c["th2"]), np.radians(c["th3"]))
    _, y_cmd = gm.forearm_end(geo, 0.0, np.radians(c["cmd2"]), np.radians(c["cmd3"]))
    d = 1e3 * (y_meas - y_cmd)
    out["end_mm"] = {"mean_abs": float(np.mean(np.abs(d))), "max_abs": float(np.max(np.abs(d)))}
    out["samples"] = int(c["t"].size)
    return out


def summarize(results: list[dict]) -> tuple[dict, dict]:
    """Per strategy: the metrics over its repeated trials (mean ± sd), measured and modelled; and
    each strategy's improvement over the original, as the paper quotes it."""
    by: dict[str, list[dict]] = {}
    for r in results:
        by.setdefault(r["strategy"], []).append(r)
    strategies = {s: {"error": across_trials([r["error"] for r in rs]),
                      "model_error": across_trials([{k: v for k, v in r["model_error"].items() if k != "forcing"}
                                                    for r in rs]),
                      "trials": len(rs)} for s, rs in by.items()}
    improvements = {}
    if "original" in strategies:
        improvements = {s: {src: improvement(strategies["original"][src]["mean_mm"]["mean"],
                                             strategies[s][src]["mean_mm"]["mean"])
                            for src in ("error", "model_error")}
                        for s in strategies if s != "original"}
    return strategies, improvements
