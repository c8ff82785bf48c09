"""keybake's maths against independent libraries (scipy, pytransform3d).

Tolerances (issue 2): rotation error <= 1e-6 degrees, translation <= 1e-9.
"""
from __future__ import annotations

import numpy as np
import pytest
import pytransform3d.transformations as pt
from hypothesis import assume, given, settings, strategies as st
from scipy.spatial.transform import Rotation, Slerp

import keybake
from helpers import (POS_TOL, ROT_TOL_DEG, R, assert_track_matches, continuous, make_anim, make_track,
                     oracle_evaluate, rot_err_deg, scipy_from_usd_euler, tracks_strategy, unit_quats)

ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")


def _eval(d, times, method):
    t, r, s, _ = keybake.evaluate([make_track(d)], np.asarray(times, float), method=method)
    return t[0], r[0], s[0]


def _samples(times, n=57):
    # interior points, the keys themselves, and the ends
    return np.union1d(np.linspace(times[0], times[-1], n), times)


def _scipy_slerp(d, samples):
    return Slerp(d["times"], R(d["rotation"]))(samples).as_quat(scalar_first=True)


# -- slerp vs scipy Slerp -------------------------------------------------------

@settings(max_examples=100, deadline=None)
@given(tracks_strategy(min_keys=2, max_keys=7))
def test_slerp_matches_scipy_on_uneven_times_and_random_signs(d):
    # an exact half turn between keys has two equally short arcs; scipy and keybake may
    # pick different ones (the half-turn case has its own test)
    assume(np.abs(np.sum(d["rotation"][1:] * d["rotation"][:-1], axis=1)).min() > 1e-6)
    s = _samples(d["times"])
    t, r, sc = _eval(d, s, "slerp")
    exp_t = np.stack([np.interp(s, d["times"], d["translation"][:, c]) for c in range(3)], 1)
    exp_s = np.stack([np.interp(s, d["times"], d["scale"][:, c]) for c in range(3)], 1)
    assert_track_matches(t, r, sc, exp_t, _scipy_slerp(d, s), exp_s)


def test_resample_slerp_matches_scipy_through_public_api():
    rng = np.random.default_rng(1)
    times = np.array([0.0, 3.0, 4.5, 17.0, 18.0])
    q = Rotation.random(5, random_state=2).as_quat(scalar_first=True)
    q[1::2] *= -1  # sign-flipped keys
    d = dict(times=times, translation=rng.normal(size=(5, 3)), rotation=q, scale=np.ones((5, 3)))
    out = keybake.resample(make_anim(d), fps=60)  # tcps 24 -> step 0.4
    tr = out.tracks[0]
    assert_track_matches(tr.translation, tr.rotation, tr.scale,
                         np.stack([np.interp(tr.times, times, d["translation"][:, c]) for c in range(3)], 1),
                         _scipy_slerp(d, tr.times), np.ones((len(tr.times), 3)))


def test_sign_flipped_keys_give_the_same_motion_as_unflipped():
    q = Rotation.from_euler("xyz", [[0, 0, 0], [10, 50, 30], [80, 20, -40], [170, 0, 5]], degrees=True).as_quat(scalar_first=True)
    d = dict(times=np.array([0.0, 1.0, 2.5, 4.0]), rotation=continuous(q))
    flipped = dict(d, rotation=continuous(q) * np.array([[1], [-1], [1], [-1]]))
    s = np.linspace(0, 4, 41)
    _, r1, _ = _eval(d, s, "slerp")
    _, r2, _ = _eval(flipped, s, "slerp")
    assert rot_err_deg(r1, r2).max() <= ROT_TOL_DEG
    assert rot_err_deg(r2, _scipy_slerp(flipped, s)).max() <= ROT_TOL_DEG


@pytest.mark.parametrize("method", ["slerp", "screw"])
def test_keys_180_degrees_apart_give_a_constant_speed_half_turn(method):
    q0 = Rotation.from_euler("xyz", [20, -30, 40], degrees=True)
    axis = np.array([1.0, 2.0, -2.0]) / 3.0
    q1 = q0 * Rotation.from_rotvec(np.pi * axis)
    d = dict(times=np.array([0.0, 10.0]), rotation=np.array([q0.as_quat(scalar_first=True), q1.as_quat(scalar_first=True)]),
             translation=np.zeros((2, 3)))
    s = np.linspace(0, 10, 21)
    _, r, _ = _eval(d, s, method)
    assert np.all(np.isfinite(r))
    # angle from the first key grows linearly to 180 degrees
    np.testing.assert_allclose(rot_err_deg(np.repeat(r[:1], len(s), 0), r), 18.0 * s, atol=1e-6)
    # and the path stays on one axis: every step is the same relative rotation
    rel = (R(r[:-1]).inv() * R(r[1:])).as_rotvec()
    np.testing.assert_allclose(rel, np.repeat(rel[:1], len(rel), 0), atol=1e-9)
    assert rot_err_deg(r[-1:], q1.as_quat(scalar_first=True)[None]).max() <= ROT_TOL_DEG


def test_keys_1e_9_rad_apart_interpolate_without_nan_and_match_scipy():
    q0 = Rotation.from_euler("xyz", [10, 20, 30], degrees=True)
    q1 = q0 * Rotation.from_rotvec([1e-9, 0, 0])
    d = dict(times=np.array([0.0, 1.0]), rotation=np.array([q0.as_quat(scalar_first=True), q1.as_quat(scalar_first=True)]))
    s = np.linspace(0, 1, 11)
    for method in ("slerp", "nlerp", "screw", "dlb"):
        t, r, _ = _eval(d, s, method)
        assert np.all(np.isfinite(r)) and np.all(np.isfinite(t))
        assert rot_err_deg(r, _scipy_slerp(d, s)).max() <= ROT_TOL_DEG
        assert np.abs(t).max() <= POS_TOL


@pytest.mark.parametrize("method", ["slerp", "nlerp", "screw", "dlb", "euler", "step"])
def test_single_key_track_is_constant_everywhere(method):
    q = Rotation.from_euler("xyz", [30, -60, 200], degrees=True).as_quat(scalar_first=True)
    d = dict(times=np.array([5.0]), translation=np.array([[1.0, -2.0, 3.0]]), rotation=q[None], scale=np.array([[2.0, 1, 0.5]]))
    s = np.array([-10.0, 0.0, 5.0, 7.5, 100.0])
    t, r, sc = _eval(d, s, method)
    assert_track_matches(t, r, sc, np.repeat(d["translation"], 5, 0), np.repeat(q[None], 5, 0), np.repeat(d["scale"], 5, 0))


@pytest.mark.parametrize("method", ["slerp", "nlerp", "screw", "dlb", "euler"])
def test_pure_translation_interpolates_linearly_like_np_interp(method):
    times = np.array([0.0, 0.5, 3.0, 7.0])
    tr = np.array([[0.0, 0, 0], [1, 2, 3], [-5, 0.5, 2], [100, -100, 1e-3]])
    d = dict(times=times, translation=tr)
    s = np.linspace(-1, 8, 91)
    t, r, _ = _eval(d, s, method)
    exp = np.stack([np.interp(s, times, tr[:, c]) for c in range(3)], 1)
    np.testing.assert_allclose(t, exp, rtol=0, atol=POS_TOL * 100)  # |t| up to 100: 1e-9 relative
    assert rot_err_deg(r, np.tile([1.0, 0, 0, 0], (len(s), 1))).max() <= ROT_TOL_DEG


# -- screw vs pytransform3d ----------------------------------------------------------

def _pt3d_screw(d, s):
    return oracle_evaluate(dict(times=d["times"], translation=d["translation"], rotation=d["rotation"],
                                scale=np.ones((len(d["times"]), 3))), s, "screw")


@settings(max_examples=60, deadline=None)
@given(tracks_strategy(min_keys=2, max_keys=5))
def test_screw_matches_pytransform3d_sclerp_after_sign_alignment(d):
    # an exact half turn has two equally short screws; pytransform3d and keybake may pick
    # different ones (the half-turn case has its own test)
    assume(np.abs(np.sum(d["rotation"][1:] * d["rotation"][:-1], axis=1)).min() > 1e-6)
    s = _samples(d["times"], 23)
    t, r, _ = _eval(d, s, "screw")
    et, er, _ = _pt3d_screw(d, s)
    assert rot_err_deg(r, er).max() <= ROT_TOL_DEG
    np.testing.assert_allclose(t, et, rtol=0, atol=1e-9 * max(1.0, np.abs(d["translation"]).max()))


def _hinge(pivot, axis, degrees):
    rots = Rotation.from_rotvec(np.radians(np.asarray(degrees))[:, None] * (np.asarray(axis) / np.linalg.norm(axis)))
    q = rots.as_quat(scalar_first=True)
    t = pivot - rots.apply(pivot)  # rotate about the pivot: x -> R (x - p) + p
    return q, t


def test_screw_off_origin_hinge_keeps_its_pivot_fixed_and_matches_pytransform3d():
    pivot = np.array([3.0, -2.0, 5.0])
    q, t = _hinge(pivot, [0.2, 1.0, -0.3], [0.0, 100.0, 170.0])
    d = dict(times=np.array([0.0, 4.0, 5.0]), rotation=q, translation=t)
    s = np.linspace(0, 5, 51)
    tt, r, _ = _eval(d, s, "screw")
    moved = R(r).apply(pivot) + tt
    np.testing.assert_allclose(moved, np.repeat(pivot[None], len(s), 0), rtol=0, atol=1e-9)
    et, er, _ = _pt3d_screw(d, s)
    np.testing.assert_allclose(tt, et, rtol=0, atol=POS_TOL)
    assert rot_err_deg(r, er).max() <= ROT_TOL_DEG
    # slerp with linear translation does NOT keep the pivot (so the check above can fail)
    ts, rs, _ = _eval(d, s, "slerp")
    assert np.abs(R(rs).apply(pivot) + ts - pivot).max() > 0.1


def test_screw_of_pure_translations_moves_on_straight_lines_at_constant_speed():
    d = dict(times=np.array([0.0, 2.0, 3.0]), translation=np.array([[0.0, 0, 0], [4, -2, 1], [4, 8, 1]]))
    s = np.linspace(0, 3, 31)
    t, r, _ = _eval(d, s, "screw")
    exp = np.stack([np.interp(s, d["times"], d["translation"][:, c]) for c in range(3)], 1)
    np.testing.assert_allclose(t, exp, rtol=0, atol=POS_TOL)


@pytest.mark.parametrize("angle_deg", [1e-7, 1e-4, 0.5])
def test_screw_with_tiny_angles_matches_pytransform3d(angle_deg):
    q, _ = _hinge(np.zeros(3), [1.0, 1.0, 0.0], [0.0, angle_deg])
    d = dict(times=np.array([0.0, 1.0]), rotation=q, translation=np.array([[0.0, 0, 0], [1.0, 2.0, -0.5]]))
    s = np.linspace(0, 1, 11)
    t, r, _ = _eval(d, s, "screw")
    et, er, _ = _pt3d_screw(d, s)
    assert rot_err_deg(r, er).max() <= ROT_TOL_DEG
    np.testing.assert_allclose(t, et, rtol=0, atol=POS_TOL)


def test_screw_half_turn_with_translation_matches_pytransform3d():
    pivot = np.array([1.0, 0.0, 0.0])
    q, t = _hinge(pivot, [0.0, 0.0, 1.0], [0.0, 180.0 - 1e-6])
    t[1] += np.array([0.0, 0.0, 2.0])  # plus a slide along the axis: a true screw
    d = dict(times=np.array([0.0, 1.0]), rotation=q, translation=t)
    s = np.linspace(0, 1, 11)
    tt, r, _ = _eval(d, s, "screw")
    et, er, _ = _pt3d_screw(d, s)
    assert rot_err_deg(r, er).max() <= ROT_TOL_DEG
    np.testing.assert_allclose(tt, et, rtol=0, atol=1e-8)
    # the pivot rises along the axis linearly
    np.testing.assert_allclose(R(r).apply(pivot) + tt, pivot + np.outer(s, [0, 0, 2.0]), atol=1e-8)


def test_dq_sclerp_library_function_matches_pytransform3d():
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = Rotation.random(2, random_state=rng).as_quat(scalar_first=True)
        t = rng.normal(size=(2, 3)) * 3
        a = pt.dual_quaternion_from_pq(np.r_[t[0], q[0]])
        b = pt.dual_quaternion_from_pq(np.r_[t[1], q[1]])
        b_aligned = b if np.dot(a[:4], b[:4]) >= 0 else -b
        for u in (0.0, 0.3, 0.77, 1.0):
            got = keybake.dq_sclerp(keybake.dq_from_quat_translation(q[0], t[0]),
                                    keybake.dq_from_quat_translation(q[1], t[1]), u)
            exp = pt.dual_quaternion_sclerp(a, b_aligned, u)
            if np.dot(got[:4], exp[:4]) < 0:
                exp = -exp
            np.testing.assert_allclose(got, exp, atol=1e-9)


# -- Euler angles vs scipy from_euler ---------------------------------------------------

@pytest.mark.parametrize("order", ORDERS)
def test_quat_from_euler_matches_scipy_extrinsic_order(order):
    rng = np.random.default_rng(hash(order) % 2**32)
    deg = rng.uniform(-400, 400, size=(200, 3))
    got = keybake.quat_from_euler(deg, order)
    assert rot_err_deg(got, scipy_from_usd_euler(deg, order).as_quat(scalar_first=True)).max() <= ROT_TOL_DEG


def test_usd_xyz_means_x_first_then_y_then_z():
    # rotateXYZ(90, 90, 0): X first then Y. A point on +y goes to +z (Rx), stays there under Ry(90) -> +z.
    # Y first would send +y to +y, then X to +z as well, so use +z: Rx: +z -> -y; Ry: -y stays -y.
    m = keybake.matrix_from_euler([90.0, 90.0, 0.0], "XYZ")
    np.testing.assert_allclose(m @ [0, 0, 1.0], [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(m, (Rotation.from_euler("y", 90, degrees=True) * Rotation.from_euler("x", 90, degrees=True)).as_matrix(), atol=1e-12)


@pytest.mark.parametrize("order", ORDERS)
def test_euler_from_quat_round_trips_the_rotation_and_matches_scipy_angles(order):
    rots = Rotation.random(300, random_state=3)
    q = rots.as_quat(scalar_first=True)
    ang = keybake.euler_from_quat(q, order)
    assert np.all(np.isfinite(ang))
    assert rot_err_deg(scipy_from_usd_euler(ang, order).as_quat(scalar_first=True), q).max() <= ROT_TOL_DEG
    # same branch as scipy (middle angle in [-90, 90])
    exp = rots.as_euler(order.lower(), degrees=True)  # in sequence order
    exp_xyz = np.empty_like(exp)
    for k, c in enumerate(order):
        exp_xyz[:, "XYZ".index(c)] = exp[:, k]
    diff = (ang - exp_xyz + 180.0) % 360.0 - 180.0
    assert np.abs(diff).max() < 1e-6


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("middle", [90.0, -90.0, 90.0 - 1e-9, -90.0 + 1e-7])
def test_gimbal_lock_poses_round_trip_without_nan(order, middle):
    rng = np.random.default_rng(5)
    deg = np.zeros((50, 3))
    deg[:, "XYZ".index(order[0])] = rng.uniform(-180, 180, 50)
    deg[:, "XYZ".index(order[1])] = middle
    deg[:, "XYZ".index(order[2])] = rng.uniform(-180, 180, 50)
    q = scipy_from_usd_euler(deg, order).as_quat(scalar_first=True)
    ang = keybake.euler_from_quat(q, order)
    assert np.all(np.isfinite(ang))
    back = keybake.quat_from_euler(ang, order)
    assert rot_err_deg(back, q).max() <= ROT_TOL_DEG


# -- matrices ------------------------------------------------------------------------------

def test_matrix_from_trs_round_trips_through_trs_from_matrix():
    rng = np.random.default_rng(11)
    q = Rotation.random(100, random_state=rng).as_quat(scalar_first=True)
    t = rng.normal(size=(100, 3)) * 10
    s = rng.uniform(0.1, 4.0, size=(100, 3))
    m = keybake.matrix_from_trs(t, q, s)
    exp = np.zeros((100, 4, 4))
    exp[:, :3, :3] = R(q).as_matrix() @ np.apply_along_axis(np.diag, 1, s)
    exp[:, :3, 3], exp[:, 3, 3] = t, 1.0
    np.testing.assert_allclose(m, exp, atol=1e-12)
    t2, q2, s2, sheared = keybake.trs_from_matrix(m)
    np.testing.assert_allclose(t2, t, atol=1e-12)
    np.testing.assert_allclose(s2, s, atol=1e-9)
    assert rot_err_deg(q2, q).max() <= ROT_TOL_DEG
    assert not sheared.any()


def test_negative_determinant_becomes_one_consistent_negative_scale_axis():
    q = Rotation.from_euler("xyz", [[0, 0, 0], [5, 10, 15], [10, 20, 30]], degrees=True).as_quat(scalar_first=True)
    s = np.array([[1.0, -2.0, 1.0], [1.0, -2.0, 1.0], [1.0, -2.0, 1.0]])
    m = keybake.matrix_from_trs(np.zeros((3, 3)), q, s)
    t2, q2, s2, sheared = keybake.trs_from_matrix(m)
    assert np.all(np.linalg.det(m[:, :3, :3]) < 0)
    neg = s2 < 0
    assert np.all(neg.sum(axis=1) == 1) and np.all(neg == neg[0])  # one axis, the same for every key
    np.testing.assert_allclose(keybake.matrix_from_trs(t2, q2, s2), m, atol=1e-12)  # reproduces the matrix
    assert not sheared.any()


def test_shear_is_reported_and_rotation_is_the_polar_factor():
    from scipy.linalg import polar

    m = np.eye(4)[None].repeat(2, 0)
    m[1, 0, 1] = 0.5  # shear
    _, q, s, sheared = keybake.trs_from_matrix(m)
    assert sheared.tolist() == [False, True]
    u, p = polar(m[1, :3, :3])
    assert rot_err_deg(q[1:], Rotation.from_matrix(u).as_quat(scalar_first=True)[None]).max() <= ROT_TOL_DEG
    np.testing.assert_allclose(s[1], np.diag(p), atol=1e-12)


def _near_half_turns(n, rng):
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    angle = np.pi - np.concatenate([np.zeros(n // 2), 10.0 ** rng.uniform(-12, -3, n - n // 2)])
    return Rotation.from_rotvec(axis * angle[:, None])


@pytest.mark.parametrize("kind", ["random", "near_half_turn", "near_identity"])
def test_quat_from_matrix_matches_scipy(kind):
    rng = np.random.default_rng(13)
    if kind == "random":
        rots = Rotation.random(500, random_state=rng)
    elif kind == "near_half_turn":
        rots = _near_half_turns(500, rng)
    else:
        rots = Rotation.from_rotvec(rng.normal(size=(500, 3)) * 1e-9)
    q = keybake.quat_from_matrix(rots.as_matrix())
    assert np.all(q[:, 0] >= 0)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-15 * 10)
    assert rot_err_deg(q, rots.as_quat(scalar_first=True)).max() <= ROT_TOL_DEG
    np.testing.assert_allclose(keybake.matrix_from_quat(q), rots.as_matrix(), atol=1e-12)


# -- dual quaternions ----------------------------------------------------------------------

def test_dq_transform_point_agrees_with_the_4x4_matrix():
    rng = np.random.default_rng(17)
    q = Rotation.random(50, random_state=rng).as_quat(scalar_first=True)
    t = rng.normal(size=(50, 3)) * 5
    v = rng.normal(size=(50, 3)) * 5
    dq = keybake.dq_from_quat_translation(q, t)
    m = keybake.matrix_from_trs(t, q, np.ones(3))
    exp = np.einsum("nij,nj->ni", m[:, :3, :3], v) + t
    np.testing.assert_allclose(keybake.dq_transform_point(dq, v), exp, atol=1e-12)
    np.testing.assert_allclose(keybake.matrix_from_dq(dq), m, atol=1e-12)
    # and pytransform3d builds the same dual quaternion
    ptq = np.array([pt.dual_quaternion_from_pq(np.r_[t[k], q[k]]) for k in range(50)])
    np.testing.assert_allclose(dq, ptq, atol=1e-12)


def test_dq_multiply_composes_like_matrices():
    rng = np.random.default_rng(19)
    qa, qb = Rotation.random(2, random_state=rng).as_quat(scalar_first=True)
    ta, tb = rng.normal(size=(2, 3))
    a, b = keybake.dq_from_quat_translation(qa, ta), keybake.dq_from_quat_translation(qb, tb)
    np.testing.assert_allclose(keybake.matrix_from_dq(keybake.dq_multiply(a, b)),
                               keybake.matrix_from_dq(a) @ keybake.matrix_from_dq(b), atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(unit_quats(), st.lists(st.floats(-100, 100), min_size=3, max_size=3))
def test_conjugations_algebra_for_unit_dual_quaternions(q, t):
    s = keybake.dq_from_quat_translation(q, np.array(t))
    one = np.array([1.0, 0, 0, 0, 0, 0, 0, 0])
    scale = max(1.0, np.abs(t).max())
    # quaternion conjugate is the inverse
    np.testing.assert_allclose(keybake.dq_multiply(s, keybake.dq_conjugate_quat(s)), one, atol=1e-12 * scale)
    np.testing.assert_allclose(keybake.dq_multiply(keybake.dq_conjugate_quat(s), s), one, atol=1e-12 * scale)
    # each conjugation is an involution and the three relate: both = quat ∘ dual
    for c in (keybake.dq_conjugate_quat, keybake.dq_conjugate_dual, keybake.dq_conjugate_both):
        np.testing.assert_array_equal(c(c(s)), s)
    np.testing.assert_array_equal(keybake.dq_conjugate_both(s), keybake.dq_conjugate_quat(keybake.dq_conjugate_dual(s)))
    # σ σ̄ (dual conjugate) has a zero vector part in the real quaternion... and the "both" product is real+eps*pure
    p = keybake.dq_multiply(s, keybake.dq_conjugate_both(s))
    np.testing.assert_allclose(p[:4], [1, 0, 0, 0], atol=1e-12)
    assert abs(p[4]) <= 1e-12 * scale  # dual part is a pure quaternion (2t-ish), no scalar
    # conj of a product reverses the order
    s2 = keybake.dq_from_quat_translation(np.roll(q, 1), -np.array(t))
    np.testing.assert_allclose(keybake.dq_conjugate_quat(keybake.dq_multiply(s, s2)),
                               keybake.dq_multiply(keybake.dq_conjugate_quat(s2), keybake.dq_conjugate_quat(s)),
                               atol=1e-12 * scale * scale)


def test_screw_from_dq_recovers_axis_angle_pitch_and_a_point_on_the_axis():
    pivot = np.array([1.0, 2.0, 3.0])
    axis = np.array([0.0, 0.6, 0.8])
    q, t = _hinge(pivot, axis, [70.0])
    t = t[0] + 1.5 * axis  # slide 1.5 along the axis
    a, angle, pitch, moment = keybake.screw_from_dq(keybake.dq_from_quat_translation(q[0], t))
    np.testing.assert_allclose(a, axis, atol=1e-12)
    assert angle == pytest.approx(np.radians(70.0), abs=1e-12)
    assert pitch * angle == pytest.approx(1.5, abs=1e-12)  # pitch per radian, as pytransform3d's h
    np.testing.assert_allclose(moment, np.cross(pivot, axis), atol=1e-12)
