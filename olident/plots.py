"""Figures of an identification: the decay with its fit, the residuals, the envelope."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; never needs a display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .identify import FitResult  # noqa: E402
from .identify.result import format_pm  # noqa: E402

MAX_POINTS = 20_000  # samples drawn per panel


def plot_fit(result: FitResult, title: str, out: Path) -> Path:
    """Three panels: signal and fit over the window, residuals, envelope on a log scale."""
    w = result.window
    t, y = result.t, result.y
    in_win = (t >= w.start_s) & (t <= w.end_s)
    tw = t[in_win]
    fitted = result.fitted
    # a long record is drawn with every k-th sample: a screen shows no more, and it stays fast
    k = max(1, int(np.ceil(t.size / MAX_POINTS)))
    kw = max(1, int(np.ceil(tw.size / MAX_POINTS)))
    t, y = t[::k], y[::k]
    yw = result.y[in_win][::kw]
    tw, fitted = tw[::kw], fitted[::kw]
    unit = f" [{result.unit}]" if result.unit else ""
    th = result.theta
    offset = th[-1]
    alpha = float(th[2])  # the fitted decay rate, also when ζ is not determined
    amp = float(np.hypot(th[0], th[1]))
    fig, ax = plt.subplots(3, 1, figsize=(9, 8), sharex=True, constrained_layout=True)
    ax[0].plot(t, y, ".", ms=2, color="0.6", label="measured")
    ax[0].plot(tw, fitted, "-", lw=1, color="C0", label=f"fit ({result.method})")
    ax[0].axvline(w.release_s, color="C3", ls=":", lw=1, label="release")
    ax[0].axvspan(w.start_s, w.end_s, color="C0", alpha=0.06, label="window")
    ax[0].set_ylabel(f"signal{unit}")
    ax[0].legend(loc="upper right", fontsize=8)
    p = result.params
    ax[0].set_title(f"{title}\nωn = {format_pm(p['omega_n'].value, p['omega_n'].stderr)} rad/s, "
                    f"ζ = {format_pm(p['zeta'].value, p['zeta'].stderr)}, SNR {result.snr_db:.1f} dB",
                    fontsize=10)
    ax[1].plot(tw, yw - fitted, ".", ms=2, color="C1")
    ax[1].axhline(0, color="k", lw=0.5)
    ax[1].set_ylabel(f"residual{unit}")
    env = amp * np.exp(-alpha * (tw - w.start_s))
    ax[2].semilogy(tw, np.abs(yw - offset), ".", ms=2, color="0.6", label="|signal − offset|")
    ax[2].semilogy(tw, env, "-", color="C0", label="fitted envelope A·e^(−αt)")
    ax[2].axhline(result.noise_sd, color="C3", ls="--", lw=1, label="noise sd")
    ax[2].set_ylim(result.noise_sd / 10, amp * 3)
    ax[2].set_xlabel("time [s]")
    ax[2].set_ylabel(f"envelope{unit}")
    ax[2].legend(loc="upper right", fontsize=8)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
