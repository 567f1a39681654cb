"""Dry (Coulomb) friction beside viscous damping: the free decay's exact solution, its fit, and the
test that tells it from a purely viscous decay.

m·x'' + c·x' + k·x + F·sign(x') = 0, released from rest. Between two turning points (x' = 0) the
motion is the viscous decay about an equilibrium shifted by d = F/k towards the side it started
from, so the half period stays π/ωd. The turning amplitudes obey

    M_{j+1} = r·M_j − d·(1 + r),      r = e^(−α·π/ωd)

a geometric fall (viscous) plus a constant one per half cycle (friction: 2d when r → 1), which is
what the per-cycle decrement shows: rising as the amplitude falls. The motion stops at the first
turning point with M_j ≤ d (the spring no longer beats the friction; static = kinetic friction).

A velocity or acceleration record is the same motion differentiated: inside each half cycle the
signal is again a damped cosine of the same pole (the acceleration steps by 2·ωn²·d at each
turning point). Parameters p = [offset, X0, t1, α, ωd, d]: X0 the signed displacement (from the
frictionless rest position) at a turning point t1, in the signal's unit × s^n for its n-th
derivative. With d = 0 the model is exactly the viscous damped cosine, so the test is a
likelihood ratio between nested models.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from olident.constants import G
from olident.identify import decay

KINDS = ("displacement", "velocity", "acceleration")
DETECT_Z = 3.29          # friction named when d is positive beyond this many sd (one-sided p ≈ 5·10⁻⁴)
NAMES = ("offset", "X0", "t1", "alpha", "omega_d", "d")

# the signal's unit → its kind and how many metres (·s^n) one unit is
_UNITS = {
    "displacement": {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6, "µm": 1e-6, "μm": 1e-6},
    "velocity": {"m/s": 1.0, "cm/s": 1e-2, "mm/s": 1e-3, "um/s": 1e-6, "µm/s": 1e-6},
    "acceleration": {"m/s^2": 1.0, "m/s²": 1.0, "m/s2": 1.0, "m s-2": 1.0, "m s^-2": 1.0, "mm/s^2": 1e-3,
                     "mm/s²": 1e-3, "g": G, "mg": 1e-3 * G},
}


def kind_of(unit: str) -> tuple[str, float | None]:
    """The signal's kind from its unit, and metres (·s^n) per unit (None: unknown, a displacement assumed)."""
    u = (unit or "").strip()
    for kind, table in _UNITS.items():
        for name, scale in table.items():
            if u == name or u.lower() == name.lower() and name not in ("g", "mg"):
                return kind, scale
    if u in ("G",):
        return "acceleration", G
    return "displacement", None


def _turning(m0: float, ah: float, d: float, js: np.ndarray) -> np.ndarray:
    """M_j for the half cycles ``js`` (negative: before t1), from M_0 = m0; ah = α·π/ωd."""
    e = np.clip(-ah * js, -700.0, 700.0)
    rj = np.exp(e)
    r = math.exp(-ah)
    s = np.expm1(e) / math.expm1(-ah) if abs(ah) > 1e-12 else js.astype(float)
    return m0 * rj - d * (1.0 + r) * s


def _turning_each(m0: np.ndarray, ah: float, d: np.ndarray, js: np.ndarray) -> np.ndarray:
    """M_j at one half cycle each, for several (M_0, d) at once."""
    e = np.clip(-ah * js, -700.0, 700.0)
    s = np.expm1(e) / math.expm1(-ah) if abs(ah) > 1e-12 else js
    return m0 * np.exp(e) - d * (1.0 + math.exp(-ah)) * s


def _shape(kind: str, alpha: float, omega: float) -> complex:
    """C with signal = D·Re(C·e^(ps)) inside a half cycle, D the displacement from its equilibrium."""
    wn2 = alpha * alpha + omega * omega
    if kind == "displacement":
        return complex(1.0, -alpha / omega)
    if kind == "velocity":
        return complex(0.0, wn2 / omega)
    return -wn2 * complex(1.0, alpha / omega)


def response(tau: np.ndarray, p, kind: str = "displacement", width: float = 0.0, q: float = 1.0,
             at: tuple | None = None, rest: float | None = None) -> np.ndarray:
    """The signal at times ``tau`` (s); with ``width, q`` the means of blocks of q samples there.

    O(N) in the samples: each one's half cycle by a floor, the turning amplitudes in closed form.
    ``at`` = (half cycle of each sample, stop index), from ``assignment``: held fixed, the
    response is smooth in p (what the Fisher information needs; an acceleration's step at each
    turning point would otherwise land between samples as p moves). ``rest``: the level a
    displacement holds once stopped (static friction sets it; default the kinetic stop's).
    """
    off, x0, t1, al, w, d = (float(v) for v in p)
    tau = np.asarray(tau, float)
    if not (w > 0 and math.isfinite(w)):
        return np.full(tau.shape, np.nan)
    h = math.pi / w
    if tau.size == 0:
        return np.zeros(0)
    j = np.floor((tau - t1) / h).astype(np.int64) if at is None else at[0]
    j0 = min(int(j.min()), 0)    # from t1 on at least: where the motion stops depends on every turning point
    js = np.arange(j0, max(int(j.max()), 0) + 1)
    m = _turning(abs(x0), al * h, d, js)
    sign0 = 1.0 if x0 >= 0 else -1.0
    sig = sign0 * np.where(js % 2 == 0, 1.0, -1.0)
    stop = np.nonzero(m <= d)[0]
    k = (int(stop[0]) if stop.size else js.size) if at is None else at[1]
    c = decay.block_gain(al, w, width, q) * _shape(kind, al, w)
    i = j - j0
    s = tau - t1 - j * h
    e = np.exp(np.clip(-al * s, -700.0, 700.0))
    core = e * (c.real * np.cos(w * s) - c.imag * np.sin(w * s))
    y = off + sig[i] * (m[i] - d) * core
    if kind == "displacement":
        y = y + sig[i] * d
    if k < js.size:   # stuck from the k-th turning point on, where the spring no longer beats friction
        held = i >= k
        y[held] = off + (sig[k] * m[k] if kind == "displacement" else 0.0)
        if rest is not None and kind == "displacement":
            y[held] = rest
    return y


def assignment(tau: np.ndarray, p) -> tuple:
    """Each sample's half cycle and the stop index at ``p`` (for ``response(…, at=)``)."""
    _, x0, t1, al, w, d = (float(v) for v in p)
    h = math.pi / w
    j = np.floor((np.asarray(tau, float) - t1) / h).astype(np.int64)
    j0 = min(int(j.min()), 0)
    js = np.arange(j0, max(int(j.max()), 0) + 1)
    stop = np.nonzero(_turning(abs(x0), al * h, d, js) <= d)[0]
    return j, int(stop[0]) if stop.size else js.size


def start_from_viscous(theta: np.ndarray, kind: str) -> np.ndarray:
    """p with d = 0 giving exactly the damped cosine θ = [a, b, α, ωd, offset] (its first turning point ≥ 0)."""
    a, b, al, w, off = (float(v) for v in theta[[0, 1, 2, 3, -1]])
    pole = complex(-al, w)
    n = KINDS.index(kind)
    xc = complex(a, -b) / pole ** n          # the displacement's complex amplitude
    vc = xc * pole
    # Re(vc·e^(pτ)) = 0 where ωτ + arg(vc) = π/2 (mod π)
    t1 = (math.pi / 2 - math.atan2(vc.imag, vc.real)) / w
    t1 = t1 % (math.pi / w)
    x0 = (xc * np.exp(pole * t1)).real
    return np.array([off, x0, t1, al, w, 0.0])


@dataclass(frozen=True)
class FrictionFit:
    """A viscous + Coulomb fit: ``p`` (see the module), its covariance, the residual sd per raw sample."""
    p: np.ndarray
    cov: np.ndarray
    sigma: float
    rss: float                 # weighted residual sum of squares
    n: int
    kind: str
    success: bool
    rest: float | None = None  # where it came to rest, when it stopped in the window (its own level)

    def predict(self, tau, width: float = 0.0, q: float = 1.0) -> np.ndarray:
        return response(tau, self.p, self.kind, width, q, rest=self.rest)


def _columns(tau, t1, al, w, kind, sign, blocks):
    """The moving model's columns for (offset, X0, d) with the pole, t1 and X0's sign fixed.

    Inside half cycle j the signal is off + X0·(−1)^j·r^j·core − d·sign·(−1)^j·(((1+r)·S_j + 1)·core
    − [displacement]): linear in (off, X0, d). The held part is ``_project``'s.
    """
    h = math.pi / w
    j = np.floor((tau - t1) / h).astype(np.int64)
    ah = al * h
    r = math.exp(-ah)
    e = np.clip(-ah * j, -700.0, 700.0)
    rj = np.exp(e)
    sj = np.expm1(e) / math.expm1(-ah) if abs(ah) > 1e-12 else j.astype(float)
    alt = np.where(j % 2 == 0, 1.0, -1.0)
    c = decay.block_gain(al, w, blocks[0], blocks[1]) * _shape(kind, al, w)
    s = tau - t1 - j * h
    core = np.exp(np.clip(-al * s, -700.0, 700.0)) * (c.real * np.cos(w * s) - c.imag * np.sin(w * s))
    disp = 1.0 if kind == "displacement" else 0.0
    X = np.empty((tau.size, 3))
    X[:, 0] = 1.0
    X[:, 1] = alt * rj * core
    X[:, 2] = -sign * alt * (((1 + r) * sj + 1) * core - disp)
    return X, j


def _project(tau, y, sw, nonlin, kind, sign, blocks):
    """(off, X0, d) by weighted least squares for the pole and t1 ``nonlin``, with the stop that fits best.

    Every stop k is tried at once: the normal equations are sums over half cycles, so prefix sums
    of each half cycle's moving part and suffix sums of the held part give the 3×3 system of each
    k in O(N + K). A stop is kept only where it agrees with the amplitudes it gives (M_k ≤ d
    first there); no stop always does when none comes first.
    """
    t1, al, w = nonlin
    if not (w > 0 and math.isfinite(w) and math.isfinite(al) and math.isfinite(t1)):
        return None, None
    X, j = _columns(tau, t1, al, w, kind, sign, blocks)
    if j.size == 0:
        return None, None
    j0 = int(j.min())
    idx = j - j0
    nk = int(idx.max()) + 1
    w2 = sw * sw
    gram = np.empty((nk, 3, 3))
    rhs = np.empty((nk, 3))
    for a in range(3):
        rhs[:, a] = np.bincount(idx, w2 * X[:, a] * y, nk)
        for b in range(a, 3):
            gram[:, a, b] = gram[:, b, a] = np.bincount(idx, w2 * X[:, a] * X[:, b], nk)
    cnt = np.bincount(idx, w2, nk)
    sy = np.bincount(idx, w2 * y, nk)
    syy = np.bincount(idx, w2 * y * y, nk)
    ah = al * math.pi / w
    # the held part's constant columns for each stop k ≥ max(j0, 0)
    ks = np.arange(max(j0, 0), j0 + nk)
    g_pre = np.concatenate([np.zeros((1, 3, 3)), np.cumsum(gram, axis=0)])     # half cycles < k
    r_pre = np.concatenate([np.zeros((1, 3)), np.cumsum(rhs, axis=0)])
    c_suf = np.concatenate([np.cumsum(cnt[::-1])[::-1], [0.0]])                 # half cycles ≥ k
    s_suf = np.concatenate([np.cumsum(sy[::-1])[::-1], [0.0]])
    yy_pre = np.concatenate([[0.0], np.cumsum(syy)])
    i = np.r_[ks - j0, nk]                     # the last: no stop in the window
    A, B = g_pre[i].copy(), r_pre[i].copy()
    if kind == "displacement":
        # held at a level of its own (static friction, which the model does not know, sets where it
        # rests): the held samples fix that level only
        with np.errstate(invalid="ignore", divide="ignore"):
            held_ss = np.where(c_suf[i] > 0, (yy_pre[nk] - yy_pre[i]) - s_suf[i] ** 2 / c_suf[i], 0.0)
    else:   # a velocity or acceleration at rest is the offset
        A += c_suf[i][:, None, None] * np.diag([1.0, 0.0, 0.0])[None]
        B[:, 0] += s_suf[i]
        held_ss = (yy_pre[nk] - yy_pre[i])
    ok = np.abs(np.linalg.det(A)) > 0
    lin = np.zeros((A.shape[0], 3))
    lin[ok] = np.linalg.solve(A[ok], B[ok][:, :, None])[:, :, 0]
    # consistent: M_k ≤ d and M_(k−1) > d (the turning amplitudes fall monotonically); none: M_last > d
    kk = np.concatenate([ks, [j0 + nk - 1]]).astype(float)
    m_k = _turning_each(np.abs(lin[:, 1]), ah, lin[:, 2], kk)
    m_prev = _turning_each(np.abs(lin[:, 1]), ah, lin[:, 2], kk - 1)
    stops = (m_k <= lin[:, 2]) & ((kk == 0) | (m_prev > lin[:, 2]))
    stops[-1] = m_k[-1] > lin[-1, 2]
    ok &= stops & ((lin[:, 1] >= 0) == (sign > 0))
    if not ok.any():
        return None, None
    rss = yy_pre[i] + held_ss - 2 * np.einsum("ki,ki->k", lin, B) + np.einsum("ki,kij,kj->k", lin, A, lin)
    rss[~ok] = np.inf
    best_i = int(np.argmin(rss))
    lin = lin[best_i]
    yhat = X @ lin
    rest = None
    if best_i < ks.size:
        held = j >= ks[best_i]
        rest = float(s_suf[i[best_i]] / c_suf[i[best_i]]) if kind == "displacement" else float(lin[0])
        yhat[held] = rest
    return (lin, rest), yhat


def _vp_fit(tau, y, sw, p0, kind, blocks):
    """Variable projection: Levenberg–Marquardt over (t1, α, ωd), the linear three solved at each step."""
    sign = 1.0 if p0[1] >= 0 else -1.0
    scale = np.array([1.0 / p0[4], max(abs(p0[3]), 1e-3 * p0[4]), p0[4]])

    def resid(x):
        _, yhat = _project(tau, y, sw, x * scale, kind, sign, blocks)
        return np.full(tau.size, 1e150) if yhat is None else (yhat - y) * sw

    res = least_squares(resid, np.asarray(p0[2:5], float) / scale, method="lm", x_scale="jac",
                        xtol=1e-12, ftol=1e-12, max_nfev=300)
    nonlin = res.x * scale
    out, _ = _project(tau, y, sw, nonlin, kind, sign, blocks)
    if out is None:
        return math.inf, np.asarray(p0, float), None
    lin, rest = out
    return float(2 * res.cost), np.array([lin[0], lin[1], *nonlin, lin[2]]), rest


def fit(tau: np.ndarray, y: np.ndarray, theta: np.ndarray, kind: str = "displacement",
        weights: np.ndarray | None = None, width: float = 0.0, q: float = 1.0) -> FrictionFit:
    """The viscous + Coulomb decay fitted to ``y`` from the viscous fit θ = [a, b, α, ωd, offset].

    Variable projection (the offset, X0 and d are linear once the pole, t1 and the stop are
    fixed), started from the viscous fit's α and from fractions of it down to zero (a decay lost
    to friction alone), the best of them kept. ``y`` may be block means (``weights`` their counts,
    ``width, q`` the blocks); the covariance is σ²·(JᵀWJ)⁻¹ with σ² the weighted residual variance
    per raw sample.
    """
    tau, y = np.asarray(tau, float), np.asarray(y, float)
    wts = np.ones_like(tau) if weights is None else np.asarray(weights, float)
    sw = np.sqrt(wts)
    p_visc = start_from_viscous(np.asarray(theta, float), kind)
    best = None
    for frac in (1.0, 0.6, 0.3, 0.1, 0.0):
        p0 = p_visc.copy()
        p0[3] = frac * p_visc[3]
        rss, p, rest = _vp_fit(tau, y, sw, p0, kind, (width, q))
        if best is None or rss < best[0]:
            best = (rss, p, rest)
    rss, p, rest = best
    n = tau.size
    sigma2 = rss / max(n - p.size, 1)
    cov = fisher_covariance(tau, p, kind, math.sqrt(sigma2), wts, width, q)
    return FrictionFit(p, cov, math.sqrt(sigma2), rss, n, kind, bool(np.all(np.isfinite(p))), rest)


def jacobian(tau, p, kind: str, width: float = 0.0, q: float = 1.0, rest: float | None = None) -> np.ndarray:
    """∂response/∂p by central differences, each sample's half cycle and the stop held fixed.

    A displacement's held samples get zero rows when it stopped at a level of its own (``rest``
    given, or always for the Fisher information: static friction sets that level, not p).
    """
    tau = np.atleast_1d(np.asarray(tau, float))
    p = np.asarray(p, float)
    amp = max(abs(p[1]), 1e-300)
    steps = np.array([amp, amp, 1.0 / p[4], max(abs(p[3]), 1e-3 * p[4]), p[4], amp]) * 1e-5
    J = np.empty((tau.size, p.size))
    at = assignment(tau, p)
    for i, hstep in enumerate(steps):
        up, dn = p.copy(), p.copy()
        up[i] += hstep
        dn[i] -= hstep
        J[:, i] = (response(tau, up, kind, width, q, at) - response(tau, dn, kind, width, q, at)) / (2 * hstep)
    if kind == "displacement" and rest is not None:
        j, k = at
        J[j - min(int(j.min()), 0) >= k] = 0.0
    return J


def fisher_covariance(tau, p, kind, sigma: float, weights=None, width: float = 0.0, q: float = 1.0) -> np.ndarray:
    """σ²·(JᵀWJ)⁻¹ at ``p``: the Cramér–Rao bound of p for white noise σ (a stopped displacement's
    resting level a nuisance of its own)."""
    tau = np.asarray(tau, float)
    w = np.ones_like(tau) if weights is None else np.asarray(weights, float)
    J = jacobian(tau, p, kind, width, q, rest=0.0)
    F = J.T @ (J * w[:, None])
    try:
        return sigma ** 2 * np.linalg.inv(F)
    except np.linalg.LinAlgError:
        return sigma ** 2 * np.linalg.pinv(F)


def modal(p: np.ndarray, cov: np.ndarray) -> dict:
    """ωn, ωd, fn, ζ, α with their sd (delta method on α, ωd), and d with its sd."""
    out = decay.modal_quantities(float(p[3]), float(p[4]), cov[3:5, 3:5])
    out["d"] = (float(p[5]), float(math.sqrt(max(cov[5, 5], 0.0))))
    return out


def test(tau, y, theta, kind, sigma_scale: float = 1.0, weights=None, width: float = 0.0, q: float = 1.0) -> dict:
    """Is the decay's fall partly linear (dry friction)? The likelihood ratio of the nested models.

    Δ = (RSS_viscous − RSS_friction)/σ², σ² the friction fit's residual variance (times
    ``sigma_scale``², the coloured-noise widening); z = sign(d)·√Δ is normal under a viscous line.
    Returns the fit and ``z``, ``p_value`` (one-sided), ``detected`` (z > DETECT_Z).
    """
    tau, y = np.asarray(tau, float), np.asarray(y, float)
    wts = np.ones_like(tau) if weights is None else np.asarray(weights, float)
    r0 = y - decay.model(tau, np.asarray(theta, float)[[0, 1, 2, 3, -1]])
    rss0 = float(np.sum(wts * r0 * r0))
    ff = fit(tau, y, theta, kind, weights, width, q)
    delta = max(rss0 - ff.rss, 0.0) / (ff.sigma ** 2 * sigma_scale ** 2)
    z = math.copysign(math.sqrt(delta), ff.p[5])
    return {"fit": ff, "z": z, "p_value": one_sided_p(z), "detected": bool(z > DETECT_Z)}


def one_sided_p(z: float) -> float:
    """P(Z > z) for a standard normal Z: the test's p-value."""
    return float(0.5 * math.erfc(z / math.sqrt(2.0)))


def friction_share(p: np.ndarray) -> float:
    """Friction's share of the amplitude lost over the first half cycle: d(1+r) / (M0 − M1)."""
    _, x0, _, al, w, d = (float(v) for v in p)
    r = math.exp(-al * math.pi / w)
    loss = abs(x0) * (1 - r) + d * (1 + r)
    return float(d * (1 + r) / loss) if loss > 0 else float("nan")


def displacement_unit(unit: str) -> tuple[str, float]:
    """d's unit and the factor from the fit's d to it: the signal's for a displacement; metres for a
    velocity or acceleration in a known unit (else the signal's unit·s or ·s²)."""
    kind, scale = kind_of(unit)
    if kind == "displacement":
        return unit, 1.0
    if scale is not None:
        return "m", scale
    return f"{unit or 'signal units'}·s" + ("²" if kind == "acceleration" else ""), 1.0


def summary(tested: dict, unit: str, inflate: float, mass: tuple[float | None, float], t0: float,
            span_s: float) -> dict:
    """The fields of ``result.Friction`` from ``test``'s answer (errors widened by ``inflate``)."""
    ff = tested["fit"]
    cov = ff.cov * inflate ** 2
    q = modal(ff.p, cov)
    d_unit, to_unit = displacement_unit(unit)
    d, d_sd = q["d"][0] * to_unit, q["d"][1] * to_unit
    force = force_sd = None
    _, scale = kind_of(unit)
    mass_kg, mass_sd = mass
    if mass_kg is not None and scale is not None:
        al, w, dm = float(ff.p[3]), float(ff.p[4]), float(ff.p[5]) * scale
        wn2 = al * al + w * w
        force = mass_kg * wn2 * dm                      # F = k·d = m·ωn²·d
        g = np.array([2 * mass_kg * al * dm, 2 * mass_kg * w * dm, mass_kg * wn2 * scale])
        force_sd = float(math.sqrt(max(g @ cov[3:6, 3:6] @ g + (wn2 * dm * mass_sd) ** 2, 0.0)))
    stopped = None
    if ff.rest is not None:   # the first turning point with M_j ≤ d, inside the window
        h = math.pi / float(ff.p[4])
        js = np.arange(0, int(span_s / h) + 2)
        at = np.nonzero(_turning(abs(float(ff.p[1])), float(ff.p[3]) * h, float(ff.p[5]), js) <= float(ff.p[5]))[0]
        stopped = t0 + float(ff.p[2]) + int(at[0]) * h if at.size else None
    return {"kind": ff.kind, "d": d, "d_stderr": d_sd, "d_unit": d_unit, "force_N": force,
            "force_stderr_N": force_sd, "z": float(tested["z"]), "p_value": float(tested["p_value"]),
            "detected": bool(tested["detected"]), "share": friction_share(ff.p),
            "zeta": q["zeta"][0], "zeta_stderr": q["zeta"][1], "stopped_s": stopped}
