"""Error metrics of a trial against the desired path (the paper's Tables 3 and 4).

The paper does not define its "change in velocity"; olident's is the largest difference between
the measured and the desired end velocities over the motion, max |ė(t)| in mm/s, from central
differences of the error series (on a uniform time base).
"""
from __future__ import annotations

import numpy as np


def error_metrics(t, e_m) -> dict:
    """max |e|, mean |e|, RMSE = √(mean e²) in mm and the velocity change in mm/s, for e in metres."""
    t = np.asarray(t, float)
    e = 1e3 * np.asarray(e_m, float)
    de = np.gradient(e, t) if e.size > 2 else np.zeros_like(e)
    return {"max_mm": float(np.max(np.abs(e))), "mean_mm": float(np.mean(np.abs(e))),
            "rmse_mm": float(np.sqrt(np.mean(e ** 2))), "velocity_change_mm_s": float(np.max(np.abs(de)))}


def improvement(mean_original: float, mean_adjusted: float) -> dict:
    """How the paper quotes it: the ratio of mean errors and the % reduction."""
    return {"ratio": mean_original / mean_adjusted,
            "reduction_pct": 100.0 * (mean_original - mean_adjusted) / mean_original}


def across_trials(rows: list[dict]) -> dict:
    """Mean ± sd of each metric over repeated trials of one strategy (sd with n − 1)."""
    out = {}
    for key in rows[0]:
        v = np.array([r[key] for r in rows], float)
        out[key] = {"mean": float(v.mean()), "sd": float(v.std(ddof=1)) if v.size > 1 else float("nan"),
                    "n": int(v.size)}
    return out
