"""Dry (Coulomb) friction: the exact decay against an ODE integration, the fit at the Cramér–Rao
bound, the test's detections and false alarms, and the option through the API and the command line."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from olident import FitResult, fit
from olident.errors import ParameterError
from olident.identify import friction
from olident.identify.pipeline import identify


def _ode(m, k, c, force, x0, t):
    """m·x'' + c·x' + k·x + F·sign(x') = 0 from rest at x0, integrated half cycle by half cycle
    (each ends where x' = 0; the motion stops when |k·x| ≤ F): x, x', x'' on ``t``."""
    out = np.zeros((3, t.size))
    state, t0 = [x0, 0.0], 0.0
    while t0 < t[-1] and abs(k * state[0]) > force:
        sgn = -math.copysign(1.0, state[0])        # the direction it moves in

        def rhs(_, s, sgn=sgn):
            return [s[1], -(c * s[1] + k * s[0] + force * sgn) / m]

        def turn(_, s):
            return s[1]
        turn.terminal, turn.direction = True, -sgn
        sol = solve_ivp(rhs, (t0, t[-1]), state, events=turn, rtol=1e-12, atol=1e-15, dense_output=True,
                        max_step=1e-3)
        sel = (t >= t0) & (t <= sol.t[-1])
        x, v = sol.sol(t[sel])
        out[:, sel] = [x, v, -(c * v + k * x + force * sgn) / m]
        state, t0 = [float(sol.y[0, -1]), 0.0], float(sol.t[-1])
    out[0, t > t0] = state[0]
    return out


def test_the_exact_decay_is_the_ode_integrated():
    # the paper's line (6.6 kg, k 6468 N/m, c 12.54 N·s/m) with 3 N of dry friction, from 10 mm
    m, k, c, force, x0 = 6.6, 6468.0, 12.54, 3.0, 0.01
    t = np.linspace(0.0, 2.0, 4001)
    ref = _ode(m, k, c, force, x0, t)
    al, wn = c / (2 * m), math.sqrt(k / m)
    p = [0.0, x0, 0.0, al, math.sqrt(wn ** 2 - al ** 2), force / k]
    assert ref[0, -1] == ref[0, -2] and abs(ref[0, -1]) <= force / k   # it stopped inside the record
    for i, kind in enumerate(friction.KINDS):
        y = friction.response(t, p, kind)
        # the integrator's tolerance 1e-12 relative: 1e-8 of the peak leaves room for its steps
        assert np.max(np.abs(y - ref[i])) < 1e-8 * np.max(np.abs(ref[i])), kind


def _record(seed, kind="displacement", fn=2.0, zeta=0.03, dfrac=0.02, fs=200.0, T=6.0, snr_db=30.0, lead=0.5):
    """A release from rest at 10 (signal units) after ``lead`` s, white noise ``snr_db`` below the peak."""
    rng = np.random.default_rng(seed)
    wn = 2 * math.pi * fn
    al, wd = zeta * wn, wn * math.sqrt(1 - zeta ** 2)
    t = np.arange(0.0, T, 1 / fs)
    p = np.array([0.0, 10.0, lead, al, wd, dfrac * 10.0])
    y = friction.response(t, p, kind)
    y[t < lead] = 10.0 if kind == "displacement" else 0.0
    sigma = np.max(np.abs(y)) / math.sqrt(2) / 10 ** (snr_db / 20)
    return t, y + rng.normal(0, sigma, t.size), p, sigma


@pytest.mark.parametrize("kind,unit,fn,dfrac", [("displacement", "mm", 2.0, 0.02), ("acceleration", "m/s^2", 5.0, 0.01)])
def test_the_coulomb_fit_is_at_the_cramer_rao_bound(kind, unit, fn, dfrac):
    # 16 seeded records through the whole pipeline (window, drift and hum checks) with model="coulomb":
    # the errors of ζ, ωn and d against the bound at the truth. With 16 runs the sd of z lies within
    # 0.6–1.45 at 95 % for an efficient estimator, the mean within ±0.5 (±2/√16)
    n = 16
    z = {"zeta": [], "omega_n": [], "d": []}
    covered = 0
    for seed in range(n):
        t, y, p, sigma = _record(seed, kind, fn=fn, dfrac=dfrac)
        r = identify(t, y, unit=unit, model="coulomb")
        sel = (t >= r.window.start_s) & (t <= r.window.end_s)
        tau = t[sel] - r.window.start_s
        p_w = p.copy()
        p_w[2] -= r.window.start_s
        bound = friction.modal(p_w, friction.fisher_covariance(tau, p_w, kind, sigma))
        scale = friction.displacement_unit(unit)[1]
        truth = {"zeta": bound["zeta"][0], "omega_n": bound["omega_n"][0], "d": p[5] * scale}
        got = {"zeta": r.params["zeta"].value, "omega_n": r.params["omega_n"].value, "d": r.params["friction_d"].value}
        for name in z:
            z[name].append((got[name] - truth[name]) / (bound[name][1] * (scale if name == "d" else 1.0)))
        covered += abs(got["d"] - truth["d"]) < 1.96 * r.params["friction_d"].stderr
        assert r.friction.fitted and r.friction.detected
    for name, v in z.items():
        v = np.array(v)
        assert abs(v.mean()) < 0.5 * 2, (name, v)          # ±1: the bound's 2/√n with room for the window
        assert 0.6 <= v.std(ddof=1) <= 1.45, (name, v)
    assert covered >= 12          # ≥ 75 % of 16 (95 % nominal; binomial 95 % range from 13)


def test_friction_is_found_where_it_is_and_not_where_it_is_not():
    # viscous records across the bench's range (ζ 0.005–0.1, 1–20 Hz, 20–40 dB): no false alarm in 24
    # (the test's 5·10⁻⁴ would give 0.012); friction taking a tenth of the first half cycle's loss or
    # more: found in every one
    rng = np.random.default_rng(7)
    false = []
    for seed in range(24):
        fn, zeta, snr = rng.uniform(1, 20), 10 ** rng.uniform(-2.3, -1), rng.uniform(20, 40)
        t, y, _, _ = _record(seed, fn=fn, zeta=zeta, dfrac=0.0, fs=max(200.0, 20 * fn), T=min(8.0, 8 / (zeta * fn) + 1),
                             snr_db=snr)
        r = identify(t, y, unit="mm")
        if r.friction.detected:
            false.append((fn, zeta, snr, r.friction.z))
        assert not any("dry (Coulomb) friction" in w for w in r.warnings) or r.friction.detected
    assert not false
    for seed in range(8):
        t, y, _, _ = _record(seed, fn=rng.uniform(1, 10), zeta=0.02, dfrac=0.01)
        r = identify(t, y, unit="mm")
        assert r.friction.detected and r.friction.share >= 0.1, r.friction
        assert any("--model coulomb" in w for w in r.warnings)


def test_model_coulomb_from_the_command_line(tmp_path, run_cli):
    t, y, p, _ = _record(3, dfrac=0.02)
    path = tmp_path / "rig.csv"
    np.savetxt(path, np.column_stack([t, y]), delimiter=",", header="t_s,x_mm", comments="", fmt="%.6f")
    code, out, err = run_cli("fit", path, "--model", "coulomb", "--mass", 6.6, "--json")
    assert code == 0, err
    doc = json.loads(out)
    d = doc["params"]["friction_d"]
    assert d["unit"] == "mm" and abs(d["value"] - p[5]) < 4 * d["stderr"]
    wn = doc["params"]["omega_n"]["value"]
    force = doc["params"]["friction_N"]
    assert force["unit"] == "N" and force["value"] == pytest.approx(6.6 * wn ** 2 * d["value"] * 1e-3, rel=1e-9)
    assert doc["friction"]["fitted"] and doc["model"]["friction"]["kind"] == "displacement"
    back = FitResult.from_json(doc)              # the curve is the friction model's, read back
    direct = fit(path, model="coulomb", mass_kg=6.6)
    tt = np.linspace(back.window.start_s, back.window.end_s, 50)
    assert np.allclose(back.eval(tt), direct.eval(tt), rtol=0, atol=1e-9)
    sel = (t >= back.window.start_s) & (t <= back.window.end_s)
    assert np.std(y[sel] - back.eval(t[sel])) < 1.2 * doc["noise_sd"]   # the curve fits the samples
    code, out, _ = run_cli("fit", path, "--model", "coulomb")
    assert code == 0 and "dry friction: detected" in out and "d = F/k" in out


def test_model_coulomb_needs_nls_and_one_mode(tmp_path, run_cli):
    t, y, _, _ = _record(1)
    with pytest.raises(ParameterError, match="model coulomb is fitted by the nls method"):
        fit((t, y), model="coulomb", method="logdec")
    with pytest.raises(ParameterError, match="model must be one of viscous, coulomb"):
        fit((t, y), model="dry")
    path = tmp_path / "x.csv"
    np.savetxt(path, np.column_stack([t, y]), delimiter=",", header="t_s,x_mm", comments="", fmt="%.6f")
    code, _, err = run_cli("fit", path, "--model", "coulomb", "--modes", "2")
    assert code != 0 and "nls method with one mode" in err and "Traceback" not in err
