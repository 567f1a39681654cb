"""The fit figure and ζ, ωn against amplitude, as matplotlib Figures (built as olident.common.figures says: no pyplot)."""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from olident.common.figures import new_figure, thin

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
import numpy as np

from olident.identify.text import format_pm


def fit_figure(result, title: str | None = None, ax: "Axes | None" = None) -> "Figure":
    """The decay and its fit; on a new figure also the residuals and the envelope on a log scale.

    With ``ax`` only the first panel (signal, fit, window, release) is drawn, into that axes.
    """

    w = result.window
    in_win = (result.t >= w.start_s) & (result.t <= w.end_s)
    t, y = thin(result.t, result.y)
    tw, yw, fitted = thin(result.t[in_win], result.y[in_win], result.fitted)
    unit = f" [{result.unit}]" if result.unit else ""
    th = result.theta
    offset = th[-1]
    alpha = float(th[2])  # the fitted decay rate, also when ζ is not determined
    amp = float(np.hypot(th[0], th[1]))
    if ax is not None:
        fig, axes = ax.figure, [ax]
    else:
        fig = new_figure((9, 8))
        axes = fig.subplots(3, 1, sharex=True)
    a0 = axes[0]
    a0.plot(t, y, ".", ms=2, color="0.6", label="measured")
    a0.plot(tw, fitted, "-", lw=1, color="C0", label=f"fit ({result.method})")
    a0.axvline(w.release_s, color="C3", ls=":", lw=1, label="release")
    a0.axvspan(w.start_s, w.end_s, color="C0", alpha=0.06, label="window")
    a0.set_ylabel(f"signal{unit}")
    a0.legend(loc="upper right", fontsize=8)
    p = result.params
    head = f"{title}\n" if title else (f"{result.input}\n" if getattr(result, "input", None) else "")
    a0.set_title(f"{head}ωn = {format_pm(p['omega_n'].value, p['omega_n'].stderr)} rad/s, "
                 f"ζ = {format_pm(p['zeta'].value, p['zeta'].stderr)}, SNR {result.snr_db:.1f} dB", fontsize=10)
    if ax is not None:
        a0.set_xlabel("time [s]")
        return fig
    axes[1].plot(tw, yw - fitted, ".", ms=2, color="C1")
    axes[1].axhline(0, color="k", lw=0.5)
    axes[1].set_ylabel(f"residual{unit}")
    env = amp * np.exp(-alpha * (tw - w.start_s))
    axes[2].semilogy(tw, np.abs(yw - offset), ".", ms=2, color="0.6", label="|signal − offset|")
    axes[2].semilogy(tw, env, "-", color="C0", label="fitted envelope A·e^(−αt)")
    axes[2].axhline(result.noise_sd, color="C3", ls="--", lw=1, label="noise sd")
    axes[2].set_ylim(result.noise_sd / 10, amp * 3)
    axes[2].set_xlabel("time [s]")
    axes[2].set_ylabel(f"envelope{unit}")
    axes[2].legend(loc="upper right", fontsize=8)
    return fig


def amplitude_figure(results, ax: "Axes | None" = None) -> "Figure":
    """ζ (and, on a new figure, ωn) against the envelope amplitude, from each run's sliding windows."""
    fig = ax.figure if ax is not None else new_figure((8, 6.5))
    axes = [ax] if ax is not None else fig.subplots(2, 1, sharex=True)
    unit = ""
    for i, r in enumerate(results):
        a = r.amplitude_dependence or {}
        w = a.get("windows") or []
        if len(w) < 2:
            continue
        unit = r.unit
        A = [x["amplitude"] for x in w]
        label = Path(r.input).name if getattr(r, "input", None) else f"run {i + 1}"
        axes[0].errorbar(A, [x["zeta"] for x in w], [x["zeta_stderr"] for x in w], fmt="o-", ms=3,
                         color=f"C{i % 10}", label=label)
        if len(axes) > 1:
            axes[1].errorbar(A, [x["omega_n"] for x in w], [x["omega_n_stderr"] for x in w], fmt="o-", ms=3,
                             color=f"C{i % 10}")
    axes[0].set_ylabel("ζ")
    axes[0].set_title("ζ and ωn against amplitude (sliding windows): a linear line is flat", fontsize=10)
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend(fontsize=7)
    if len(axes) > 1:
        axes[1].set_ylabel("ωn [rad/s]")
    axes[-1].set_xlabel(f"envelope amplitude [{unit}]")
    return fig
