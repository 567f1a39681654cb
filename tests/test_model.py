"""The coupled model, each part checked by an independent route (docs/model.md §2–§6)."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from olident.model import coupled, dynamics, forcing, kinematics, line as line_mod, trajectory
from olident.model.params import Arm, Line
from olident.model.simulate import SetupRequest, make_setup

ARM, LINE = Arm(), Line()


# -- kinematics ---------------------------------------------------------------------------

@pytest.mark.parametrize("th", [(0.0, np.pi / 2), (np.pi / 10, np.pi / 6), (0.7, -1.2), (-0.3, 2.5)])
def test_inverse_kinematics_round_trip(th):
    x, y = kinematics.forward(*th, ARM.l2, ARM.l3)
    got = kinematics.inverse(x, y, ARM.l2, ARM.l3, near=th)
    np.testing.assert_allclose(got, th, atol=1e-12)


def test_inverse_kinematics_keeps_the_branch_and_refuses_the_unreachable():
    x, y = kinematics.forward(0.3, 0.8, ARM.l2, ARM.l3)
    up = kinematics.inverse(x, y, ARM.l2, ARM.l3, near=(0.3, 0.8))
    down = kinematics.inverse(x, y, ARM.l2, ARM.l3, near=(1.1, -0.8))
    assert up[1] > 0 > down[1]
    np.testing.assert_allclose(kinematics.forward(*down, ARM.l2, ARM.l3), (x, y), atol=1e-12)
    with pytest.raises(kinematics.Unreachable, match="reaches 0.0…400.0 mm"):
        kinematics.inverse(0.5, 0.1, ARM.l2, ARM.l3)


# -- rigid dynamics: power balance τ·θ̇ = d(T+U)/dt -----------------------------------------

@pytest.mark.parametrize("plan", [trajectory.cubic_plan((0.0, np.pi / 2), (np.pi / 10, np.pi / 6), 5.0),
                                  trajectory.cubic_plan((0.4, -0.5), (-0.6, 1.9), 1.3)])
def test_rigid_dynamics_power_balance(plan):
    t = np.linspace(0.05, plan.duration - 0.05, 200)
    th2, th3, w2, w3, a2, a3 = plan.state(t)
    tau2, tau3 = dynamics.torques(ARM, th2, th3, w2, w3, a2, a3)
    h = 1e-6
    E = [sum(dynamics.energy(ARM, *(plan.state(t + s)[:4]))) for s in (-h, h)]
    dE = (E[1] - E[0]) / (2 * h)
    # central difference error O(h²·E''') ≈ 1e-12 W; a wrong term in τ is O(0.1 W)
    np.testing.assert_allclose(tau2 * w2 + tau3 * w3, dE, atol=1e-7)


def test_vertical_accelerations_match_differentiated_positions():
    plan = trajectory.cubic_plan((0.0, np.pi / 2), (np.pi / 10, np.pi / 6), 5.0)
    t = np.linspace(0.1, 4.9, 50)
    a2, a3 = dynamics.vertical_accelerations(ARM, *plan.state(t))
    h = 1e-4

    def ys(tt):
        th2, th3 = plan.theta2(tt), plan.theta3(tt)
        return ARM.l2 * np.sin(th2), ARM.l2 * np.sin(th2) + ARM.l3 * np.sin(th2 + th3)

    num = [(p - 2 * c + m) / h ** 2 for p, c, m in zip(ys(t + h), ys(t), ys(t - h))]
    np.testing.assert_allclose(a2, num[0], atol=1e-7)
    np.testing.assert_allclose(a3, num[1], atol=1e-7)


# -- line response: exact against closed forms, naive sum, ODE solver -------------------------

T_GRID = np.arange(0, 3.0, 1e-3)
A, WD, WN, Z = LINE.zeta * LINE.omega_n, LINE.omega_d, LINE.omega_n, LINE.zeta


def rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def test_step_response_is_exact():
    F = -ARM.m0 * ARM.g
    y = line_mod.response(T_GRID, np.full(T_GRID.size, F), LINE)
    exact = F / LINE.k * (1 - np.exp(-A * T_GRID) * (np.cos(WD * T_GRID) + A / WD * np.sin(WD * T_GRID)))
    assert rel(y, exact) < 1e-9


def test_ramp_response_is_exact():
    r = 5.0
    y = line_mod.response(T_GRID, r * T_GRID, LINE)
    t = T_GRID
    exact = r / LINE.k * (t - 2 * Z / WN + np.exp(-A * t) * (2 * Z / WN * np.cos(WD * t)
                                                            + (2 * Z * Z - 1) / WD * np.sin(WD * t)))
    assert rel(y, exact) < 1e-9


def test_impulse_and_free_decay_are_exact():
    y = line_mod.response(T_GRID, np.zeros(T_GRID.size), LINE, y0=0.004, v0=-0.1, impulses=[(0.7371, 0.25)])
    tau = T_GRID - 0.7371
    exact = (np.exp(-A * T_GRID) * (0.004 * np.cos(WD * T_GRID) + (-0.1 + A * 0.004) / WD * np.sin(WD * T_GRID))
             + np.where(tau >= 0, 0.25 / (LINE.mass * WD) * np.exp(-A * np.clip(tau, 0, None)) * np.sin(WD * tau), 0))
    assert rel(y, exact) < 1e-9


def test_exact_response_matches_an_ode_solver_on_an_arbitrary_input():
    rng = np.random.default_rng(0)
    t = np.arange(0, 2.0, 0.01)
    f = np.cumsum(rng.normal(0, 3, t.size))  # rough, piecewise-linear between samples

    def rhs(tt, s):
        return (s[1], (np.interp(tt, t, f) - LINE.c * s[1] - LINE.k * s[0]) / LINE.mass)

    sol = solve_ivp(rhs, (0, t[-1]), (0.001, 0.0), t_eval=t, rtol=1e-11, atol=1e-14, max_step=0.001)
    y = line_mod.response(t, f, LINE, y0=0.001)
    assert rel(y, sol.y[0]) < 1e-7  # the solver's own tolerance, not ours


def test_naive_convolution_converges_to_the_exact_response():
    F = -ARM.m0 * ARM.g
    errs = []
    for h in (1e-3, 1e-4):
        t = np.arange(0, 1.5, h)
        f = np.full(t.size, F)
        errs.append(np.max(np.abs(line_mod.response_naive(t, f, LINE) - line_mod.response(t, f, LINE))))
    # the rectangle rule is first order: ten times finer, ten times closer (within 20 %)
    assert errs[0] / errs[1] == pytest.approx(10, rel=0.2)
    assert errs[0] > 5e-5  # about 0.1 mm at 1 kHz on the paper's case (docs/model.md §5)


def test_response_refuses_an_uneven_grid():
    with pytest.raises(ValueError, match="uniform"):
        line_mod.response(np.array([0, 0.1, 0.3]), np.zeros(3), LINE)


# -- forcing, strategies, shapers ---------------------------------------------------------------

def test_newton_impulses_equal_the_limit_of_short_velocity_ramps():
    # A constant-velocity plan's velocity steps, treated as exact impulses, against the same plan
    # with each step smoothed over ε: the responses converge as ε → 0 (error ∝ ε).
    # a fine grid (0.1 ms) so that the ramps are resolved and sampling adds no floor of its own
    setup = coupled.Setup(forcing="newton", tail_s=1.0, dt=1e-4)
    plan = coupled.build(setup, "adjust1")
    exact = coupled.simulate(setup, plan)
    errs = []
    for eps in (0.02, 0.005):
        T = plan.duration
        s0, s1 = setup.start, coupled.kinematics.inverse(
            *(lambda x, y: (x, y + coupled.sag_correction(setup, x)))(*kinematics.forward(*setup.end, ARM.l2, ARM.l3)),
            ARM.l2, ARM.l3, near=setup.end)
        # same path, velocity ramped up over [0, ε] and down over [T − ε, T] with the same end points
        v = [(b - a) / (T - eps) for a, b in zip(s0, s1)]

        def path(a, vel):
            pieces = [[0, 0, 0, a], [0, vel / (2 * eps), 0, a], [0, 0, vel, a + vel * eps / 2],
                      [0, -vel / (2 * eps), vel, a + vel * (T - 1.5 * eps)], [0, 0, 0, a + vel * (T - eps)]]
            return trajectory._ppoly([-1e6, 0, eps, T - eps, T, 1e6], pieces)

        smooth = trajectory.Plan("ramped", trajectory.JointPath(path(s0[0], v[0])),
                                 trajectory.JointPath(path(s0[1], v[1])), T)
        r = coupled.simulate(setup, smooth)
        errs.append(np.max(np.abs(r.y_base - exact.y_base)))
    # first order in ε: four times shorter ramps, about four times closer (at least 3×)
    assert errs[1] < errs[0] / 3 and errs[1] < 0.05 * np.ptp(exact.y_base)


def test_strategies_end_exactly_on_the_compensated_points():
    setup = coupled.Setup()
    xf, yf = kinematics.forward(*setup.end, ARM.l2, ARM.l3)
    target = (xf, yf + coupled.sag_correction(setup, xf))
    for name in ("adjust1", "adjust2", "period"):
        plan = coupled.build(setup, name)
        end = kinematics.forward(plan.theta2(plan.duration), plan.theta3(plan.duration), ARM.l2, ARM.l3)
        np.testing.assert_allclose(end, target, atol=1e-12)
    plan = coupled.build(setup, "adjust2")
    orig = coupled.build(setup, "original")
    xn, yn = kinematics.forward(orig.theta2(4.3), orig.theta3(4.3), ARM.l2, ARM.l3)
    node = kinematics.forward(plan.theta2(4.3), plan.theta3(4.3), ARM.l2, ARM.l3)
    np.testing.assert_allclose(node, (xn, yn + coupled.sag_correction(setup, xn)), atol=1e-12)
    # constant velocity inside each segment
    assert np.allclose(plan.theta2(np.linspace(0.1, 4.2, 9), 1), plan.theta2(0.1, 1))


def test_zero_vibration_shaper_cancels_an_impulse_exactly():
    # the shaper's impulses applied as forces to the line itself: no vibration after the last one
    t = np.arange(0, 3.0, 1e-3)
    for kind in ("zv", "zvd"):
        imps = trajectory.shaper(kind, LINE.omega_n, LINE.zeta)
        assert sum(a for a, _ in imps) == pytest.approx(1.0)
        y = line_mod.response(t, np.zeros(t.size), LINE, impulses=[(tj, a) for a, tj in imps])
        after = t > imps[-1][1] + 1e-9
        assert np.max(np.abs(y[after])) < 1e-12 * (1 / (LINE.mass * LINE.omega_d))
        # and one designed 10 % off leaves a residual
        off = trajectory.shaper(kind, 1.1 * LINE.omega_n, LINE.zeta)
        y = line_mod.response(t, np.zeros(t.size), LINE, impulses=[(tj, a) for a, tj in off])
        # (ZV leaves ≈ 15 % of an unshaped impulse's ring, ZVD ≈ 2 %: both far above 1e-12)
        assert np.max(np.abs(y[t > off[-1][1]])) > 0.005 / (LINE.mass * LINE.omega_d)


def test_zv_shaping_removes_the_residual_of_a_constant_velocity_move():
    setup = coupled.Setup(forcing="newton")
    plan = coupled.build(setup, "adjust1")
    raw = coupled.simulate(setup, plan).metrics["residual_mm"]
    zv = trajectory.shaped(plan, trajectory.shaper("zv", LINE.omega_n, LINE.zeta), "adjust1-zv")
    shaped = coupled.simulate(setup, zv).metrics["residual_mm"]
    # the velocity steps dominate; shaped, they cancel to what the pose-dependence leaves
    assert shaped < 0.05 * raw


def test_paper_forcing_drops_the_base_by_the_weight():
    run = coupled.run_strategy(coupled.Setup(forcing="paper"), "original")
    # a step of −m0·g (plus the N·m terms) on the SDOF overshoots to about twice its static deflection
    static = ARM.m0 * ARM.g / LINE.k
    assert -2.1 * static < run.metrics["y0_min_mm"] / 1e3 < -1.6 * static
    assert run.metrics["f0_peak_N"] > ARM.m0 * ARM.g * 0.9


def test_metrics_are_consistent():
    for forcing_model in forcing.MODELS:
        setup = coupled.Setup(forcing=forcing_model)
        for name in coupled.STRATEGIES:
            m = coupled.run_strategy(setup, name).metrics
            e = m["end_error"]
            assert e["max_mm"] >= e["rmse_mm"] >= e["mean_mm"] >= 0
            assert m["residual_mm"] >= 0 and m["y0_p2p_mm"] >= 0


# -- long spans ------------------------------------------------------------------------------------

def test_span_deflection_formulas_agree_with_each_other():
    from olident.model import span
    L, EI, P = 10.0, 1200.0, 64.7
    # mid-span: the textbook P·L³/(48·EI)
    assert span.under_load(L / 2, L, EI, P) == pytest.approx(P * L ** 3 / (48 * EI), rel=1e-12)
    for a in (1.0, 3.3, 7.5):
        # the deflection curve passes through the under-load value, and is continuous there
        assert span.deflection(a, a, L, EI, P) == pytest.approx(span.under_load(a, L, EI, P), rel=1e-12)
        assert span.deflection(a - 1e-9, a, L, EI, P) == pytest.approx(span.deflection(a + 1e-9, a, L, EI, P), rel=1e-6)
        # Maxwell–Betti reciprocity: deflection at x for the load at a equals that at a for the load at x
        assert span.deflection(2.0, a, L, EI, P) == pytest.approx(span.deflection(a, 2.0, L, EI, P), rel=1e-12)
        # stiffness is P over the deflection under the load; EI from a sag inverts it
        assert span.stiffness_at(a, L, EI) == pytest.approx(P / span.under_load(a, L, EI, P), rel=1e-12)
        assert span.ei_from_sag(span.under_load(a, L, EI, P), L, P, a) == pytest.approx(EI, rel=1e-12)
    # self-weight alone: 5·q·L⁴/(384·EI) at mid-span
    q = 3.0
    assert span.deflection(L / 2, L / 2, L, EI, 0.0, q) == pytest.approx(5 * q * L ** 4 / (384 * EI), rel=1e-12)


def test_make_setup_takes_a_request_or_its_fields():
    req = SetupRequest(forcing="newton", k_N_m=5000.0, duration_s=4.0)
    a, info_a = make_setup(req)
    b, info_b = make_setup(forcing="newton", k_N_m=5000.0, duration_s=4.0)
    assert a == b and info_a == info_b == {"source": "arguments", "span_m": 2}
    c, _ = make_setup(req, span_m=10)   # keywords override the request's fields
    assert c.span_m == 10.0 and c.line.k != 5000.0
    with pytest.raises(TypeError, match="k_n_m"):
        make_setup(k_n_m=5000.0)
