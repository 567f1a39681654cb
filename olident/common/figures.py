"""Figures of results, as matplotlib ``Figure`` objects.

Figures are built with ``matplotlib.figure.Figure`` directly, never through pyplot: no backend is
chosen or changed (a notebook keeps its own), nothing stays open in a global figure list, and
``fig.savefig("x.pdf")`` writes any format. Long records are drawn with every k-th sample, at most
``MAX_POINTS`` per line: a screen or a page shows no more, and drawing stays fast.
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from olident.errors import ParameterError

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

MAX_POINTS = 20_000  # samples drawn per line


def new_figure(figsize=(9, 5)) -> "Figure":
    from matplotlib.figure import Figure
    return Figure(figsize=figsize, layout="constrained")


def thin(*arrays, max_points: int = MAX_POINTS):
    """Every k-th sample of each array, k chosen so at most ``max_points`` remain."""
    n = len(arrays[0])
    k = max(1, int(np.ceil(n / max_points)))
    return tuple(np.asarray(a)[::k] for a in arrays)


def save(fig: "Figure", path: str | Path, dpi: int = 110) -> Path:
    """Write ``fig`` to ``path`` (format from the extension), creating the folder."""
    p = Path(path)
    kinds = fig.canvas.get_supported_filetypes()
    if p.is_dir():
        raise ParameterError(f"{p} is a folder; give the figure's file name (e.g. {p / 'fit.png'})")
    if p.suffix.lstrip(".").lower() not in kinds:
        raise ParameterError(f"{p}: a figure is written as one of {', '.join('.' + k for k in sorted(kinds))}, "
                             f"not {p.suffix or 'a name without extension'}")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(p, dpi=dpi)
    except OSError as exc:
        raise ParameterError(f"{p}: cannot write ({exc.strerror or exc})") from None
    return p


def signal_figure(signal, ax: "Axes | None" = None) -> "Figure":
    """A read signal against time (thinned for long records)."""
    fig = ax.figure if ax is not None else new_figure((9, 3.5))
    ax = ax if ax is not None else fig.subplots()
    t, y = thin(signal.t, signal.y)
    ax.plot(t, y, lw=0.6, color="C0")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"{signal.signal_column} [{signal.unit or '?'}]")
    ax.set_title(f"{signal.source}", fontsize=9)
    return fig


