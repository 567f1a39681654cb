"""Repeated runs of one test (the paper repeats it five times): mean, sd and a 95 % interval."""
from __future__ import annotations

import numpy as np
from scipy.special import stdtrit  # Student-t quantile; scipy.stats costs half a second to import

from olident.common.jsonsafe import plain
from olident.identify.result import FitResult


def aggregate(results: list[FitResult], mass_kg: float | None = None, mass_sd_kg: float = 0.0) -> dict:
    """Across-run statistics per parameter.

    The interval is mean ± t(0.975, n−1)·sd/√n (Student). For k and c a mass uncertainty is shared
    by every run, so it does not average away: its part, value·σm/m, is added in quadrature.
    With one run the interval falls back to that run's own ±1.96 stderr.
    """
    names = [n for n in results[0].params if all(n in r.params for r in results)]
    out = {}
    for name in names:
        # runs that could not determine a quantity (ζ, c of a too-short decay) do not count for it
        runs = [r for r in results if r.params[name].determined]
        n = len(runs)
        if n == 0:
            out[name] = {"value": None, "stderr": None, "sd": None, "ci95": [None, None], "n": 0,
                         "unit": results[0].params[name].unit, "determined": False}
            continue
        v = np.array([r.params[name].value for r in runs])
        mean = float(v.mean())
        if n > 1:
            sd = float(v.std(ddof=1))
            half = float(stdtrit(n - 1, 0.975) * sd / np.sqrt(n))
            se = sd / np.sqrt(n)
        else:
            sd = float("nan")
            se = float(runs[0].params[name].stderr)
            half = 1.96 * se
        if name in ("k", "c") and mass_kg and mass_sd_kg and n > 1:
            sys_ = abs(mean) * mass_sd_kg / mass_kg
            half = float(np.hypot(half, 1.96 * sys_))
            se = float(np.hypot(se, sys_))
        out[name] = {"value": mean, "stderr": se, "sd": sd, "ci95": [mean - half, mean + half],
                     "n": n, "unit": results[0].params[name].unit}
    return plain(out)
