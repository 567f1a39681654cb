"""The analysis core: docs/model.md §9 geometry rebuilt exactly, metrics and the paper's own Table 3."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from olident.analysis import geometry as gm
from olident.analysis import metrics

GEO = gm.Geometry(0.10, 0.20, 0.20, 0.05, 0.60, 0.45, np.radians(0.0), np.radians(-90.0))
T = np.linspace(0, 5, 501)


def synthetic_trial(beta_amp=0.01, base_amp=0.004):
    """Lasers computed by an independent route: rotate the whole arm by β1 about the pivot,
    then translate it by the base motion, then read the baffles."""
    th2 = np.radians(40) + 0.2 * np.sin(0.6 * T)
    th3 = np.radians(50) - 0.3 * (T / 5) ** 2
    beta = beta_amp * np.sin(1.3 * T)
    yb = -base_amp * (1 - np.exp(-T)) + 0.0005 * np.sin(31.3 * T)
    pts = []  # chain of joint positions in the arm's own frame, then rotated
    for t2, t3, b, y in zip(th2, th3, beta, yb):
        R = np.array([[np.cos(b), -np.sin(b)], [np.sin(b), np.cos(b)]])
        p = np.array([GEO.l1, 0.0]) + GEO.l2 * np.array([np.cos(t2), np.sin(t2)]) \
            + GEO.l3 * np.array([np.cos(t2 + t3), np.sin(t2 + t3)])
        a = t2 + t3
        s1 = R @ (p + GEO.l4 * np.array([np.cos(a + GEO.theta4), np.sin(a + GEO.theta4)])) + [0, y]
        s2 = R @ (p + GEO.l4 * np.array([np.cos(a + GEO.theta4p), np.sin(a + GEO.theta4p)])) + [0, y]
        pts.append((GEO.L1 - s1[0], GEO.L2 - s2[1], (R @ p)[1] + y))
    x2, y2, ey_true = map(np.array, zip(*pts))
    return th2, th3, beta, yb, x2, y2, ey_true


def test_rebuild_recovers_base_motion_and_end_exactly():
    th2, th3, beta, yb, x2, y2, ey_true = synthetic_trial()
    _, yb_got = gm.base_motion(GEO, beta, th2, th3, x2, y2)
    np.testing.assert_allclose(yb_got, yb, atol=1e-15)  # float precision, no noise
    _, ey = gm.measured_end(GEO, beta, th2, th3, x2, y2)
    np.testing.assert_allclose(ey, ey_true, atol=1e-15)


def test_no_pitch_no_base_motion_gives_zero_error():
    th2, th3, beta, yb, x2, y2, _ = synthetic_trial(beta_amp=0.0, base_amp=0.0)
    # remove the ringing too
    x2, y2 = gm.rebuilt_readings(GEO, 0.0, th2, th3)
    _, ey = gm.measured_end(GEO, 0.0, th2, th3, x2, y2)
    _, ey_des = gm.desired_end(GEO, th2, th3)
    m = metrics.error_metrics(T, ey - ey_des)
    assert m["max_mm"] < 1e-12 and m["rmse_mm"] < 1e-12


@settings(max_examples=60, deadline=None)
@given(e=st.lists(st.floats(-0.05, 0.05, allow_nan=False), min_size=3, max_size=200))
def test_rmse_is_never_below_the_mean_absolute_error(e):
    m = metrics.error_metrics(np.arange(len(e)) * 0.01, e)
    assert m["rmse_mm"] >= m["mean_mm"] - 1e-12 >= -1e-12 and m["max_mm"] >= m["rmse_mm"] - 1e-12


def test_the_papers_table_3_gives_its_own_ratios():
    mean = {"original": 24.28, "adjust1": 13.25, "adjust2": 11.55}
    a1 = metrics.improvement(mean["original"], mean["adjust1"])
    a2 = metrics.improvement(mean["original"], mean["adjust2"])
    assert round(a1["ratio"], 2) == 1.83 and round(a2["ratio"], 2) == 2.10
    assert round(a2["reduction_pct"], 2) == 52.43
    # and its Table 4 "RMSE" column is √(mean error), impossible for an RMSE (docs/model.md §1)
    assert np.sqrt(14.45) == pytest.approx(3.80, abs=0.005) and np.sqrt(14.06) == pytest.approx(3.75, abs=0.005)


def test_across_trials():
    rows = [{"mean_mm": 2.0, "rmse_mm": 3.0}, {"mean_mm": 4.0, "rmse_mm": 5.0}]
    s = metrics.across_trials(rows)
    assert s["mean_mm"] == {"mean": 3.0, "sd": pytest.approx(np.sqrt(2)), "n": 2}
