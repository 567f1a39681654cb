"""Block means of a record sampled far above its line: the same decay on fewer points.

A mean over a block of q samples of e^(sτ) is e^(sτ_c)·G(s): the same pole at the block's
centre, the complex amplitude scaled by a known gain (``decay.block_gain``). White noise of
variance σ² becomes white noise of variance σ²/q, exactly, with no edge effects and no filter
transient (unlike a recursive or FIR anti-alias filter). So a fit on the means estimates the same
α and ωd; with 16 blocks per cycle the information lost is under 1 % in variance (the gain at the
line is sinc(1/16) = 0.994). Binning is O(N) (``np.bincount``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Binned:
    tau: np.ndarray              # block times: the mean stamp of each block (s)
    y: np.ndarray                # block means
    w: np.ndarray | None         # samples per block (None when not binned: all ones)
    q: float                     # nominal samples per block (1 = the raw samples)
    width: float                 # block width (s); 0 when not binned


def factor(f_hz: float, dt: float, per_cycle: int) -> int:
    """Samples per block that leaves ``per_cycle`` blocks in each cycle of ``f_hz`` (at least 1)."""
    if not (np.isfinite(f_hz) and f_hz > 0 and dt > 0):
        return 1
    return max(1, int(np.floor(1.0 / (per_cycle * f_hz * dt))))


def bin_means(tau: np.ndarray, y: np.ndarray, width: float) -> Binned:
    """Means over consecutive blocks ``width`` seconds wide, from ``tau[0]``.

    Blocks holding fewer than half the usual count (the record's last partial block, the edges of
    a gap) are dropped: their centre is not where the gain assumes it.
    """
    if tau.size < 2:
        return Binned(tau, y, None, 1.0, 0.0)
    dt = float(np.median(np.diff(tau)))
    q = width / dt if dt > 0 else 1.0
    if q < 1.5:
        return Binned(tau, y, None, 1.0, 0.0)
    # edges half a sample off the stamps: a stamp on an edge would fall either side by rounding
    idx = np.floor((tau - tau[0] + 0.5 * dt) / width).astype(np.int64)
    n = np.bincount(idx)
    sy = np.bincount(idx, weights=y)
    st = np.bincount(idx, weights=tau)
    keep = n >= 0.5 * np.median(n[n > 0])
    n, sy, st = n[keep], sy[keep], st[keep]
    q_nom = float(np.round(q))
    return Binned(st / n, sy / n, n.astype(float), q_nom, q_nom * dt)
