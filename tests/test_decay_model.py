"""The damped-cosine model: analytic Jacobian, delta-method derivatives, Fisher bound."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from olident.identify import decay

TAU = np.linspace(0.0, 3.0, 301) + 0.001 * np.sin(np.arange(301))  # uneven on purpose


@settings(max_examples=40, deadline=None)
@given(a=st.floats(-2, 2), b=st.floats(-2, 2), alpha=st.floats(0.0, 3.0), w=st.floats(1.0, 60.0),
       d=st.floats(-1, 1), two=st.booleans())
def test_jacobian_matches_central_differences(a, b, alpha, w, d, two):
    theta = np.array([a, b, alpha, w] + ([0.3, -0.2, 1.5, 2.7 * w] if two else []) + [d])
    J = decay.jacobian(TAU, theta)
    h = 1e-6
    for i in range(theta.size):
        e = np.zeros_like(theta)
        e[i] = h
        num = (decay.model(TAU, theta + e) - decay.model(TAU, theta - e)) / (2 * h)
        # central differences are exact to O(h²·f''') ≈ 1e-12·τ²w³: 1e-5 absolute is ample and far
        # below any real error (a wrong sign or factor is O(1))
        np.testing.assert_allclose(J[:, i], num, atol=1e-5 * (1 + np.abs(num).max()))


def test_modal_quantities_delta_method_matches_numerical_gradient():
    alpha, w = 0.95, 31.29
    cov = np.array([[4e-4, 1e-5], [1e-5, 9e-4]])
    q = decay.modal_quantities(alpha, w, cov)
    assert np.isclose(q["omega_n"][0], np.hypot(alpha, w))
    assert np.isclose(q["zeta"][0], alpha / np.hypot(alpha, w))
    h = 1e-7
    for name in ("omega_n", "zeta", "f_n"):
        f = lambda x: decay.modal_quantities(x[0], x[1])[name][0]
        g = np.array([(f([alpha + h, w]) - f([alpha - h, w])) / (2 * h),
                      (f([alpha, w + h]) - f([alpha, w - h])) / (2 * h)])
        assert np.isclose(q[name][1], np.sqrt(g @ cov @ g), rtol=1e-5)


def test_fisher_bound_scales_with_noise_and_amplitude():
    theta = np.array([1.0, 0.0, 0.9, 31.3, 0.0])
    b1 = decay.crlb(TAU, theta, 0.01)
    b2 = decay.crlb(TAU, theta, 0.02)
    theta2 = theta.copy()
    theta2[:2] *= 2
    b3 = decay.crlb(TAU, theta2, 0.02)
    # the bound is linear in σ and in 1/A for fixed poles: exact identities
    assert np.isclose(b2["zeta"], 2 * b1["zeta"], rtol=1e-9)
    assert np.isclose(b3["omega_n"], b1["omega_n"], rtol=1e-9)


def test_fisher_bound_matches_the_textbook_undamped_limit():
    # For a long undamped sinusoid with unknown amplitude, phase and frequency the frequency bound
    # is √(12/N)·σ/(A·T) (Rife & Boorstyn 1974); with α also free and α→0 the ω bound is unchanged
    # to O(1/N), while α is estimated from the same data. Check the frequency bound at α = 0.
    n, T = 4000, 4.0
    tau = np.arange(n) * T / n
    theta = np.array([1.0, 0.0, 0.0, 2 * np.pi * 5.0])  # no offset column in this check
    J = decay.jacobian(tau, np.append(theta, 0.0))[:, :3]
    J = np.column_stack([J[:, 0], J[:, 1], decay.jacobian(tau, np.append(theta, 0.0))[:, 3]])
    sigma = 0.1
    var_w = sigma ** 2 * np.linalg.inv(J.T @ J)[2, 2]
    expected = np.sqrt(12.0 / n) * sigma / (1.0 * T) * np.sqrt(2)  # A²/2σ² SNR convention → √2
    assert np.isclose(np.sqrt(var_w), expected, rtol=0.01)


def test_linear_amplitudes_recover_the_curve_exactly():
    theta = np.array([0.4, -0.7, 1.1, 20.0, 0.25])
    y = decay.model(TAU, theta)
    got = decay.linear_amplitudes(TAU, y, [(1.1, 20.0)])
    np.testing.assert_allclose(got, theta, atol=1e-10)
