"""The spline machinery: the C_n functions and Jacobian coefficients against
their closed forms and finite differences, the ragged block-tridiagonal
solver against numpy's dense solve, and the dual Jacobians against SE(3)."""
from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from keybake.methods.spline_support import (
    RaggedBlockTridiagonal, c_functions, jacobian_coefficients, right_jacobian, right_jacobian_inverse,
)

THETA = np.array([1e-8, 1e-3, 0.05, 0.7, 1.9, 2.05, 3.0, np.pi, 4.5])


def test_c_functions_equal_their_closed_forms():
    s = THETA ** 2
    c = c_functions(s, 5)
    th = THETA
    closed = [np.cos(th), np.sin(th) / th, (1 - np.cos(th)) / th ** 2, (th - np.sin(th)) / th ** 3,
              (th ** 2 / 2 - 1 + np.cos(th)) / th ** 4, (th ** 3 / 6 - th + np.sin(th)) / th ** 5]
    big = THETA > 0.5  # closed forms cancel catastrophically below; compare there only
    for n in range(6):
        np.testing.assert_allclose(c[n][big], closed[n][big], rtol=1e-10)
    np.testing.assert_allclose([x[0] for x in c], [1, 1, 1 / 2, 1 / 6, 1 / 24, 1 / 120], rtol=1e-12)  # C_n(0) = 1/n!


def test_jacobian_coefficient_derivatives_match_finite_differences():
    s = THETA[1:] ** 2
    h = 1e-5 * np.maximum(s, 0.1)
    co = jacobian_coefficients(s, 2)
    up, down = jacobian_coefficients(s + h, 1), jacobian_coefficients(s - h, 1)
    for name in ("alpha", "beta", "gamma"):
        np.testing.assert_allclose(co[name + "1"], (up[name] - down[name]) / (2 * h), rtol=1e-6, atol=1e-12)
    for name in ("alpha", "beta"):
        np.testing.assert_allclose(co[name + "2"], (up[name + "1"] - down[name + "1"]) / (2 * h), rtol=1e-5, atol=1e-12)
    np.testing.assert_allclose(co["gamma"][-4:], (1 - (THETA[-4:] / 2) / np.tan(THETA[-4:] / 2)) / THETA[-4:] ** 2,
                               rtol=1e-12)


def _hat(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def _se3(phi, rho):
    m = np.zeros((4, 4))
    m[:3, :3], m[:3, 3] = _hat(phi), rho
    return m


def test_dual_right_jacobian_is_the_se3_right_jacobian():
    """(exp ξ)⁻¹ d/dt exp(ξ + t δ) at t = 0 (by scipy's expm) equals J_r(φ + ερ)(δφ + ε δρ)."""
    rng = np.random.default_rng(0)
    for _ in range(5):
        phi, rho, dphi, drho = rng.normal(size=(4, 3))
        phi *= 2.5 / np.linalg.norm(phi)
        h = 1e-6
        g = expm(_se3(phi, rho))
        dg = (expm(_se3(phi + h * dphi, rho + h * drho)) - expm(_se3(phi - h * dphi, rho - h * drho))) / (2 * h)
        body = np.linalg.inv(g) @ dg
        w = np.array([body[2, 1], body[0, 2], body[1, 0]])
        v = body[:3, 3]
        jr, jr_d = right_jacobian(phi[None], rho[None])
        np.testing.assert_allclose(jr[0] @ dphi, w, atol=1e-8)
        np.testing.assert_allclose(jr[0] @ drho + jr_d[0] @ dphi, v, atol=1e-8)
        inv, inv_d = right_jacobian_inverse(phi[None], rho[None])
        # (J + εJ')(J⁻¹ + ε(J⁻¹)') = I
        np.testing.assert_allclose(jr[0] @ inv[0], np.eye(3), atol=1e-12)
        np.testing.assert_allclose(jr[0] @ inv_d[0] + jr_d[0] @ inv[0], np.zeros((3, 3)), atol=1e-12)


def test_ragged_block_tridiagonal_equals_dense_solves():
    rng = np.random.default_rng(1)
    sizes = np.array([1, 5, 2, 9, 3])
    starts = np.r_[0, np.cumsum(sizes)[:-1]]
    n = sizes.sum()
    lower, upper = rng.normal(size=(n, 3, 3)), rng.normal(size=(n, 3, 3))
    diag = rng.normal(size=(n, 3, 3)) + 8 * np.eye(3)
    rhs = rng.normal(size=(n, 3, 2))
    x = RaggedBlockTridiagonal(lower, diag, upper, starts, sizes).solve(rhs)
    for a, m in zip(starts, sizes):
        dense = np.zeros((3 * m, 3 * m))
        for i in range(m):
            dense[3 * i:3 * i + 3, 3 * i:3 * i + 3] = diag[a + i]
            if i:
                dense[3 * i:3 * i + 3, 3 * i - 3:3 * i] = lower[a + i]
            if i + 1 < m:
                dense[3 * i:3 * i + 3, 3 * i + 3:3 * i + 6] = upper[a + i]
        exp = np.linalg.solve(dense, rhs[a:a + m].reshape(3 * m, 2))
        np.testing.assert_allclose(x[a:a + m].reshape(3 * m, 2), exp, atol=1e-12)
