"""Maths edge cases of issue 10, each ported from a case of scipy's or pytransform3d's own
test suites, with those libraries (or exact hand-computed values) as the oracle."""
from __future__ import annotations

import itertools

import numpy as np
import pytest
import pytransform3d.transformations as pt
from hypothesis import given, settings, strategies as st
from scipy.spatial.transform import Rotation

import keybake
from keybake.dualquat import dq_from_quat_translation, dq_sclerp, quat_translation_from_dq, screw_from_dq
from keybake.euler import euler_from_matrix
from keybake.quaternion import axis_angle_from_quat, matrix_from_quat, quat_nlerp, quat_normalize, quat_slerp

from helpers import R, rot_err_deg, unit_quats

ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")


# -- screw_from_dq: pure translations and tiny rotations (pytransform3d's
#    test_screw_parameters_from_dual_quaternion covers the pure translation) --------------

@pytest.mark.parametrize("t", [(0.0, 2.0, 0.0), (3.0, -4.0, 12.0), (1e-9, 0.0, 0.0), (-1e6, 2e6, 5.0)])
def test_screw_of_a_pure_translation_is_pytransform3ds_infinite_pitch_screw(t):
    dq = dq_from_quat_translation([1.0, 0, 0, 0], t)
    axis, angle, pitch, moment = screw_from_dq(dq)
    q_pt, s_pt, h_pt, theta_pt = pt.screw_parameters_from_dual_quaternion(pt.dual_quaternion_from_pq(np.r_[t, 1, 0, 0, 0]))
    np.testing.assert_allclose(axis, s_pt, rtol=0, atol=1e-15)
    assert angle == pytest.approx(theta_pt, rel=1e-15)
    assert np.isinf(pitch) and np.isinf(h_pt)
    np.testing.assert_array_equal(moment, np.cross(q_pt, s_pt))  # both zero
    np.testing.assert_allclose(angle * axis, t, rtol=1e-15)  # the screw moves by t


def test_screw_of_the_identity_matches_pytransform3d():
    axis, angle, pitch, moment = screw_from_dq(dq_from_quat_translation([1.0, 0, 0, 0], [0, 0, 0]))
    _, s_pt, h_pt, theta_pt = pt.screw_parameters_from_dual_quaternion(np.r_[1.0, 0, 0, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(axis, s_pt)
    assert angle == theta_pt == 0 and np.isinf(pitch) and np.isinf(h_pt)


@pytest.mark.parametrize("theta", [1e-9, 1e-12, 1e-13, 1e-15, 1e-100])
def test_screw_of_a_tiny_rotation_with_translation_is_the_rotations_screw_not_the_identity(theta):
    rot_axis = np.array([0.0, 0.6, 0.8])
    t = np.array([0.0, 2.0, 0.0])
    q = np.r_[np.cos(theta / 2), np.sin(theta / 2) * rot_axis]
    axis, angle, pitch, moment = screw_from_dq(dq_from_quat_translation(q, t))
    np.testing.assert_allclose(axis, rot_axis, atol=1e-15)
    assert angle == pytest.approx(theta, rel=1e-12)
    assert np.isfinite(pitch) and pitch * angle == pytest.approx(t @ rot_axis, rel=1e-12)
    # pytransform3d's own screw -> dual quaternion formula rebuilds the motion
    point = np.cross(axis, moment)
    back = pt.dual_quaternion_from_screw_parameters(point, axis, pitch, angle)
    got_pq = pt.pq_from_dual_quaternion(back)
    np.testing.assert_allclose(got_pq[:3], t, rtol=0, atol=1e-9)
    assert rot_err_deg(got_pq[3:], q) < 1e-12


def test_screw_parameters_are_continuous_into_the_pure_translation():
    """The motion a screw describes (applied to points) tends to the translation as θ → 0."""
    t = np.array([1.0, -2.0, 0.5])
    pts = np.array([[0.0, 0, 0], [1, 1, 1], [-3, 2, 5]])
    for theta in (1e-6, 1e-9, 1e-12, 1e-14):
        q = Rotation.from_rotvec(theta * np.array([1.0, 2.0, 2.0]) / 3).as_quat(scalar_first=True)
        axis, angle, pitch, moment = screw_from_dq(dq_from_quat_translation(q, t))
        back = pt.dual_quaternion_from_screw_parameters(np.cross(axis, moment), axis, pitch, angle)
        moved = np.array([pt.dq_prod_vector(back, p) for p in pts])
        np.testing.assert_allclose(moved, R(q).apply(pts) + t, rtol=0, atol=1e-8)
        np.testing.assert_allclose(moved, pts + t, rtol=0, atol=10 * theta + 1e-8)


# -- dq_sclerp the long way (pytransform3d's screw parameters as the oracle) ---------------

def _long_screw_oracle(q0, t0, q1, t1, u):
    """σ0 · exp(u · long screw of σ0⁻¹σ1), the long screw built from pytransform3d's short one."""
    a = pt.dual_quaternion_from_pq(np.r_[t0, q0])
    b = pt.dual_quaternion_from_pq(np.r_[t1, q1])
    rel = pt.concatenate_dual_quaternions(pt.dq_q_conj(a), b)
    point, s, h, theta = pt.screw_parameters_from_dual_quaternion(rel)
    slide = h * theta  # the long way: the other way round the same line, same slide
    long_theta = 2 * np.pi - theta
    step = pt.dual_quaternion_from_screw_parameters(point, -s, -slide / long_theta, u * long_theta)
    return pt.pq_from_dual_quaternion(pt.concatenate_dual_quaternions(a, step))


def test_sclerp_long_way_issue_case_moves_on_the_long_screw():
    c = np.cos(np.pi / 4)
    q1 = -np.array([c, 0, 0, c])
    got_q, got_t = quat_translation_from_dq(dq_sclerp(dq_from_quat_translation([1.0, 0, 0, 0], [0, 0, 0]),
                                                      dq_from_quat_translation(q1, [1.0, 0, 0]), 0.5,
                                                      shortest_path=False))
    np.testing.assert_allclose(got_t, [0.5, 0.5 + np.sqrt(0.5), 0.0], atol=1e-12)  # (0.5, 1.207, 0)
    exp = _long_screw_oracle([1.0, 0, 0, 0], np.zeros(3), q1, np.array([1.0, 0, 0]), 0.5)
    np.testing.assert_allclose(got_t, exp[:3], atol=1e-12)
    assert rot_err_deg(got_q, exp[3:]) < 1e-9
    assert rot_err_deg(got_q, [0, 0, 0, 1.0]) > 1  # not the short screw's 45°


def test_sclerp_long_way_matches_pytransform3d_long_screw_on_random_keys():
    rng = np.random.default_rng(11)
    checked = 0
    while checked < 30:
        q = Rotation.random(2, random_state=rng).as_quat(scalar_first=True)
        if q[0] @ q[1] > -0.05:
            q[1] = -q[1]
        if q[0] @ q[1] > -0.05:
            continue
        t = rng.normal(size=(2, 3)) * 3
        for u in (0.0, 0.25, 0.5, 0.9, 1.0):
            got_q, got_t = quat_translation_from_dq(dq_sclerp(dq_from_quat_translation(q[0], t[0]),
                                                              dq_from_quat_translation(q[1], t[1]), u,
                                                              shortest_path=False))
            exp = _long_screw_oracle(q[0], t[0], q[1], t[1], u)
            np.testing.assert_allclose(got_t, exp[:3], atol=1e-9)
            assert rot_err_deg(got_q, exp[3:]) < 1e-7
            # the rotation part is still the long-way slerp
            assert rot_err_deg(got_q, quat_slerp(q[0], q[1], u, shortest_path=False)) < 1e-7
        checked += 1


def test_sclerp_short_way_is_unchanged_by_the_flag_when_signs_agree():
    q = Rotation.random(2, random_state=5).as_quat(scalar_first=True)
    q[1] *= np.sign(q[0] @ q[1])
    a, b = dq_from_quat_translation(q[0], [1, 2, 3]), dq_from_quat_translation(q[1], [-1, 0, 2])
    for u in (0.2, 0.7):
        np.testing.assert_allclose(dq_sclerp(a, b, u, shortest_path=False), dq_sclerp(a, b, u), atol=1e-15)


def test_sclerp_from_a_pose_to_its_negation_the_long_way_is_a_full_turn_in_place():
    q0 = Rotation.from_rotvec([0.3, -0.2, 0.9]).as_quat(scalar_first=True)
    t0 = np.array([1.0, 2.0, 3.0])
    a = dq_from_quat_translation(q0, t0)
    for u in np.linspace(0, 1, 9):
        got_q, got_t = quat_translation_from_dq(dq_sclerp(a, -a, u, shortest_path=False))
        assert np.all(np.isfinite(got_q)) and np.all(np.isfinite(got_t))
        np.testing.assert_allclose(got_t, t0, atol=1e-12)
        assert rot_err_deg(got_q, quat_slerp(q0, -q0, u, shortest_path=False)) < 1e-9


# -- slerp / nlerp from q to -q the long way (scipy's Slerp rejects it; our definition) ----

@settings(max_examples=50, deadline=None)
@given(unit_quats())
def test_slerp_from_q_to_minus_q_the_long_way_is_a_full_turn_about_qs_own_axis(q):
    u = np.linspace(0.0, 1.0, 17)
    got = quat_slerp(np.tile(q, (17, 1)), np.tile(-q, (17, 1)), u, shortest_path=False)
    assert np.all(np.isfinite(got))
    # n: q's own axis as written, q = (cos a, sin a · n), a in [0, π] (x for the identity)
    n = q[1:] / np.linalg.norm(q[1:]) if np.linalg.norm(q[1:]) > 0 else np.array([1.0, 0, 0])
    exp = R(q) * Rotation.from_rotvec(2 * np.pi * u[:, None] * n)  # scipy: q then a turn of 360°·u about n
    assert rot_err_deg(got, exp.as_quat(scalar_first=True)).max() < 1e-6
    np.testing.assert_allclose(got[0], q, atol=1e-15)
    np.testing.assert_allclose(got[-1], -q, atol=1e-12)
    # constant speed: a 22.5° step each time
    steps = rot_err_deg(got[:-1], got[1:])
    np.testing.assert_allclose(steps, 22.5, atol=1e-6)


def test_slerp_of_the_identity_to_minus_identity_turns_about_x():
    got = quat_slerp([1.0, 0, 0, 0], [-1.0, 0, 0, 0], 0.5, shortest_path=False)
    np.testing.assert_allclose(got, [0, 1, 0, 0], atol=1e-15)


@settings(max_examples=50, deadline=None)
@given(unit_quats())
def test_nlerp_from_q_to_minus_q_the_long_way_holds_the_rotation_without_nan(q):
    u = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
    got = quat_nlerp(np.tile(q, (5, 1)), np.tile(-q, (5, 1)), u, shortest_path=False)
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(np.linalg.norm(got, axis=1), 1.0, atol=1e-15)
    assert rot_err_deg(got, np.tile(q, (5, 1))).max() < 1e-9  # the chord's points are all ±q
    np.testing.assert_allclose(got[2], q, atol=1e-15)


# -- huge and tiny quaternions (scipy's test_from_quat with scaled inputs) -----------------

SCALES = [1e154, 1e200, 1e300, 1e-160, 1e-200, 1e-300]


@pytest.mark.parametrize("scale", SCALES)
def test_normalize_matrix_and_axis_angle_work_at_any_scale(scale):
    rng = np.random.default_rng(3)
    q = Rotation.random(20, random_state=rng).as_quat(scalar_first=True)
    got = quat_normalize(q * scale)
    np.testing.assert_allclose(got, q / np.linalg.norm(q, axis=1, keepdims=True), rtol=0, atol=4e-16)
    np.testing.assert_allclose(matrix_from_quat(q * scale), R(q).as_matrix(), rtol=0, atol=1e-15)
    axis, angle = axis_angle_from_quat(q * scale)
    np.testing.assert_allclose(axis * angle[:, None], R(q).as_rotvec(), rtol=0, atol=1e-14)


def test_zero_and_infinite_quaternions_are_still_refused():
    for bad in ([0.0, 0, 0, 0], [np.inf, 0, 0, 0], [np.nan, 1, 0, 0]):
        with pytest.raises(keybake.KeybakeError, match="non-zero quaternion"):
            quat_normalize(bad)
        with pytest.raises(keybake.KeybakeError, match="non-zero quaternion"):
            matrix_from_quat(bad)


# -- exact matrices of axis-aligned quarter and half turns ---------------------------------

def _exact_quarter_turn(axis: int, sign: float) -> np.ndarray:
    """Hand-written matrix of a +-90° turn about axis 0/1/2 (column vectors)."""
    m = np.eye(3)
    j, k = (axis + 1) % 3, (axis + 2) % 3
    m[j, j] = m[k, k] = 0.0
    m[k, j], m[j, k] = sign, -sign
    return m


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("w", [np.sqrt(0.5), 1.0, 3.0])
def test_quarter_turn_matrices_are_exact(axis, sign, w):
    q = np.zeros(4)
    q[0], q[1 + axis] = w, sign * w
    got = matrix_from_quat(q)
    exp = _exact_quarter_turn(axis, sign)
    assert np.array_equal(got, exp), got
    assert np.array_equal(matrix_from_quat(-q), exp)
    # scipy agrees to rounding (it need not be exact)
    np.testing.assert_allclose(got, R(q).as_matrix(), atol=1e-15)


@pytest.mark.parametrize("q, exp", [
    ([0, 1, 0, 0], np.diag([1.0, -1, -1])),
    ([0, 0, 1, 0], np.diag([-1.0, 1, -1])),
    ([0, 0, 0, 1], np.diag([-1.0, -1, 1])),
    ([0.5, 0.5, 0.5, 0.5], np.array([[0.0, 0, 1], [1, 0, 0], [0, 1, 0]])),  # 120° about (1,1,1)
    ([0, np.sqrt(0.5), np.sqrt(0.5), 0], np.array([[0.0, 1, 0], [1, 0, 0], [0, 0, -1]])),
])
def test_half_turn_and_permutation_matrices_are_exact(q, exp):
    assert np.array_equal(matrix_from_quat(np.asarray(q, dtype=float)), exp)


# -- euler_from_matrix range (-180°, 180°] (scipy's test_as_euler_degenerate ranges) -------

def _half_turns_with_signed_zeros():
    """Half-turn matrices about each axis with every sign of their zero entries."""
    for axis in range(3):
        base = -np.eye(3)
        base[axis, axis] = 1.0
        zeros = [(i, j) for i in range(3) for j in range(3) if base[i, j] == 0]
        for signs in itertools.product((0.0, -0.0), repeat=len(zeros)):
            m = base.copy()
            for (i, j), z in zip(zeros, signs):
                m[i, j] = z
            yield m


@pytest.mark.parametrize("order", ORDERS)
def test_euler_from_matrix_never_returns_minus_180(order):
    ms = np.array(list(_half_turns_with_signed_zeros()))
    got = euler_from_matrix(ms, order)
    assert np.all(got > -180.0) and np.all(got <= 180.0)
    # and the angles still give the matrices back (scipy's from_euler as oracle)
    seq = got[:, ["XYZ".index(c) for c in order]]
    np.testing.assert_allclose(Rotation.from_euler(order.lower(), seq, degrees=True).as_matrix(), ms, atol=1e-12)


@settings(max_examples=300, deadline=None)
@given(unit_quats(), st.sampled_from(ORDERS))
def test_euler_angles_stay_in_their_documented_ranges(q, order):
    got = keybake.euler_from_quat(q, order)
    middle = "XYZ".index(order[1])
    assert np.all(got > -180.0) and np.all(got <= 180.0)
    assert -90.0 <= got[middle] <= 90.0


def test_sclerp_full_turn_that_also_moves_across_its_axis_moves_on_a_straight_line():
    # no screw turns 360° and ends elsewhere across its axis; keybake's documented choice:
    # the full turn about q0's own axis, the translation on a straight line (hand-computed)
    q0 = np.array([0.8, 0.0, 0.6, 0.0])
    t0, t1 = np.array([1.0, 2.0, 3.0]), np.array([4.0, -2.0, 3.0])
    a, b = dq_from_quat_translation(q0, t0), -dq_from_quat_translation(q0, t1)
    for u in (0.0, 0.25, 0.5, 1.0):
        got_q, got_t = quat_translation_from_dq(dq_sclerp(a, b, u, shortest_path=False))
        np.testing.assert_allclose(got_t, t0 + u * (t1 - t0), atol=1e-12)
        assert rot_err_deg(got_q, quat_slerp(q0, -q0, u, shortest_path=False)) < 1e-9


def test_sclerp_from_a_half_turn_pose_to_its_negation_turns_about_the_poses_axis():
    q0 = np.array([0.0, 0.0, 0.6, 0.8])  # a half turn: w = 0
    a = dq_from_quat_translation(q0, [0.0, 0.0, 0.0])
    b = -dq_from_quat_translation(q0, [0.0, 3.0, 4.0])  # moving along that axis (0, 0.6, 0.8)
    for u in (0.25, 0.5, 0.75):
        got_q, got_t = quat_translation_from_dq(dq_sclerp(a, b, u, shortest_path=False))
        np.testing.assert_allclose(got_t, [0.0, 3.0 * u, 4.0 * u], atol=1e-12)
        exp = R(q0) * Rotation.from_rotvec(2 * np.pi * u * np.array([0.0, 0.6, 0.8]))
        assert rot_err_deg(got_q, exp.as_quat(scalar_first=True)) < 1e-9
