"""The Euler discontinuity filter (issue 9 item 5): twins per order, continuity, same rotations.

Oracles: scipy's Rotation.from_euler for every matrix; hand-derived sequences for the
expected angles (usdDancingCubes' rotateXYZ spin)."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st
from scipy.spatial.transform import Rotation

from keybake.euler import euler_filter, euler_from_quat, euler_from_quat_filtered, euler_twin

from helpers import scipy_from_usd_euler

ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")


def _scipy_matrices(degrees, order):
    return scipy_from_usd_euler(np.asarray(degrees).reshape(-1, 3), order).as_matrix()


def _quats(degrees, order):
    return scipy_from_usd_euler(degrees, order).as_quat(scalar_first=True)


# -- the twin of each order --------------------------------------------------------------

@pytest.mark.parametrize("order", ORDERS)
def test_twin_is_the_same_rotation_in_every_order(order):
    rng = np.random.default_rng(4)
    angles = rng.uniform(-400, 400, size=(200, 3))
    twin = euler_twin(angles, order)
    np.testing.assert_allclose(_scipy_matrices(twin, order), _scipy_matrices(angles, order), atol=1e-12)
    assert np.all(np.abs(((twin - angles + 180) % 360) - 180).max(axis=1) > 1)  # a different triple


def test_twin_reflects_the_middle_axis_of_the_order_not_always_y():
    # ZXY: first Z, middle X, last Y -> (180 - x, y + 180, z + 180), derived by hand
    np.testing.assert_allclose(euler_twin([10.0, 20.0, 30.0], "ZXY"), [170.0, 200.0, 210.0])
    np.testing.assert_allclose(euler_twin([10.0, 20.0, 30.0], "XYZ"), [190.0, 160.0, 210.0])
    # the literal (x+180, 180-y, z+180) is NOT a twin in ZXY: scipy says it is another rotation
    literal = np.array([190.0, 160.0, 210.0])
    assert np.abs(_scipy_matrices(literal, "ZXY") - _scipy_matrices([10.0, 20.0, 30.0], "ZXY")).max() > 0.1


def test_single_axis_orders_have_no_twin_but_are_unwrapped():
    raw = np.array([[170.0, 0, 0], [-170.0, 0, 0], [-150.0, 0, 0]])
    np.testing.assert_array_equal(euler_twin(raw, "X"), raw)
    np.testing.assert_allclose(euler_filter(raw, "X"), [[170, 0, 0], [190, 0, 0], [210, 0, 0]])


# -- the usdDancingCubes case of issue 9 --------------------------------------------------

def test_dancing_cubes_spin_comes_back_continuous_and_equal_to_the_source():
    theta = 7.5 + 22.5 * np.arange(20)  # ... 255, 277.5 ... as in the baseline's rotateXYZ
    source = np.stack([theta] * 3, axis=1)
    q = _quats(source, "XYZ")
    raw = euler_from_quat(q, "XYZ")
    k = int(np.flatnonzero(theta == 255.0)[0])
    # the premise: unfiltered angles are the (75, -75, 75) then (-82.5, -82.5, -82.5)
    np.testing.assert_allclose(raw[k], [75.0, -75.0, 75.0], atol=1e-9)
    np.testing.assert_allclose(raw[k + 1], [-82.5, -82.5, -82.5], atol=1e-9)
    assert np.abs(np.diff(np.unwrap(raw, period=360, axis=0), axis=0)).max() > 100  # per-axis unwrap can't fix it
    got = euler_from_quat_filtered(q, "XYZ", reference=source[0])
    np.testing.assert_allclose(got, source, atol=1e-9)
    assert np.abs(np.diff(got, axis=0)).max() <= 22.5 + 1e-9


@pytest.mark.parametrize("order", ORDERS)
def test_a_spin_through_gimbal_lock_keys_stays_continuous(order):
    theta = 22.5 * np.arange(33)  # keys exactly at 90 and 270: gimbal-locked in every order
    source = np.stack([theta] * 3, axis=1)
    q = _quats(source, order)
    got = euler_from_quat_filtered(q, order, reference=source[0])
    np.testing.assert_allclose(_scipy_matrices(got, order), _scipy_matrices(source, order), atol=1e-9)
    assert np.abs(np.diff(got, axis=0)).max() <= 45.0 + 1e-9  # the locked key splits a/c: 2 x 22.5
    np.testing.assert_allclose(got[-1], source[-1], atol=1e-9)  # back on the source after the lock


# -- properties ---------------------------------------------------------------------------

@st.composite
def smooth_rotations(draw):
    """A random start and n-1 random steps of at most 10° about random axes: (n, 4) quats and step sizes."""
    n = draw(st.integers(2, 40))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    start = Rotation.random(random_state=rng)
    axes = rng.normal(size=(n - 1, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    steps = rng.uniform(0.0, 10.0, size=n - 1)
    rots = [start]
    for a, s in zip(axes, steps):
        rots.append(Rotation.from_rotvec(np.radians(s) * a) * rots[-1])
    q = Rotation.concatenate(rots).as_quat(scalar_first=True)
    q *= np.where(rng.random(n) < 0.5, -1.0, 1.0)[:, None]  # random signs
    return q, steps


@settings(max_examples=200, deadline=None)
@given(smooth_rotations(), st.sampled_from(ORDERS))
def test_filtered_angles_are_the_same_rotations(case, order):
    q, _ = case
    got = euler_from_quat_filtered(q, order)
    np.testing.assert_allclose(_scipy_matrices(got, order), Rotation.from_quat(q, scalar_first=True).as_matrix(),
                               atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(smooth_rotations(), st.sampled_from(ORDERS))
def test_consecutive_filtered_keys_move_by_at_most_the_rotation_step(case, order):
    q, steps = case
    got = euler_from_quat_filtered(q, order)
    middle = "XYZ".index(order[1])
    cos_b = np.abs(np.cos(np.radians(got[:, middle])))
    # |cos b| along a step of s degrees stays above min(ends) - sin(s); Euler rates are <= ω / |cos b|
    floor = np.minimum(cos_b[:-1], cos_b[1:]) - np.sin(np.radians(steps))
    away = floor > 0.05  # closer to gimbal lock the first and last angles may swing (the slack)
    assume(away.any())
    jumps = np.abs(np.diff(got, axis=0))
    assert np.all(jumps[away, middle] <= steps[away] + 1e-7)
    others = [c for c in range(3) if c != middle]
    assert np.all(jumps[away][:, others] <= (steps[away] / floor[away])[:, None] + 1e-7)


@settings(max_examples=100, deadline=None)
@given(st.sampled_from(ORDERS), st.sampled_from("XYZ"), st.integers(0, 2**32 - 1))
def test_a_720_degree_spin_of_small_steps_comes_out_monotone(order, axis, seed):
    rng = np.random.default_rng(seed)
    steps = rng.uniform(0.1, 20.0, size=400)
    theta = np.concatenate([[0.0], np.cumsum(steps)])
    theta = theta[theta <= 720.0]
    theta = np.append(theta, 720.0) + rng.uniform(-180, 180)
    c = "XYZ".index(axis)
    source = np.zeros((len(theta), 3))
    source[:, c] = theta
    got = euler_from_quat_filtered(_quats(source, order), order, reference=source[0])
    assert np.all(np.diff(got[:, c]) > 0)
    assert got[-1, c] - got[0, c] == pytest.approx(720.0, abs=1e-9)
    others = [k for k in range(3) if k != c]
    np.testing.assert_allclose(got[:, others], np.broadcast_to(got[0, others], (len(theta), 2)), atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(smooth_rotations(), st.sampled_from(ORDERS))
def test_filtering_is_idempotent_and_keeps_already_continuous_angles(case, order):
    q, _ = case
    once = euler_from_quat_filtered(q, order)
    np.testing.assert_allclose(euler_filter(once, order), once, atol=1e-9)


def test_reference_picks_the_start_among_the_equivalent_triples():
    authored = np.array([[400.0, 10.0, -20.0], [405.0, 12.0, -22.0]])
    q = _quats(authored, "XYZ")
    got = euler_from_quat_filtered(q, "XYZ", reference=authored[0])
    np.testing.assert_allclose(got, authored, atol=1e-9)
    # a reference near the twin starts on the twin
    twin0 = euler_twin(authored[0], "XYZ")
    got = euler_from_quat_filtered(q, "XYZ", reference=twin0)
    np.testing.assert_allclose(got, euler_twin(authored, "XYZ"), atol=1e-9)


def test_tracks_are_filtered_independently_in_one_call():
    rng = np.random.default_rng(9)
    q = Rotation.random(3 * 25, random_state=rng).as_quat(scalar_first=True).reshape(3, 25, 4)
    refs = rng.uniform(-500, 500, size=(3, 3))
    together = euler_from_quat_filtered(q, "YZX", reference=refs)
    for j in range(3):
        np.testing.assert_array_equal(together[j], euler_from_quat_filtered(q[j], "YZX", reference=refs[j]))


def test_one_key_and_no_keys():
    assert euler_filter(np.zeros((0, 3)), "XYZ").shape == (0, 3)
    np.testing.assert_allclose(euler_filter([[10.0, 20.0, 30.0]], "XYZ", reference=[370, 20, 30]), [[370, 20, 30]])


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("with_reference", [True, False])
def test_a_turntable_spinning_at_gimbal_lock_stays_continuous(order, with_reference):
    # every key locked: the middle angle is 90°, the first axis spins 0 -> 720 in 10° keys
    first, middle = "XYZ".index(order[0]), "XYZ".index(order[1])
    source = np.zeros((73, 3))
    source[:, first] = 10.0 * np.arange(73)
    source[:, middle] = 90.0
    q = _quats(source, order)
    got = euler_from_quat_filtered(q, order, reference=source[0] if with_reference else None)
    np.testing.assert_allclose(_scipy_matrices(got, order), _scipy_matrices(source, order), atol=1e-9)
    assert np.abs(np.diff(got, axis=0)).max() <= 10.0 + 1e-9
