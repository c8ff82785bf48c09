"""keybake.skin.lbs / dqs: OpenUSD's own skinning (UsdSkel.SkinPoints) is the oracle.

UsdSkel.SkinPoints computes in float32 points with double matrices, so
agreement is to ~1e-6 of the coordinates' size.  The volume property of DQS
(Kavan et al.) and rigidity are checked by geometry computed in the test.
"""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from pxr import Gf, UsdSkel, Vt
from scipy.spatial.transform import Rotation

import keybake.skin as skin
from keybake.errors import KeybakeError

USD_TOKENS = {"lbs": "classicLinear", "dqs": "dualQuaternion"}


def usd_skin(method, points, idx, w, matrices):
    """UsdSkel.SkinPoints of one sample (column-vector matrices in, row-vector to USD)."""
    pts = Vt.Vec3fArray.FromNumpy(np.asarray(points, np.float32))
    xf = Vt.Matrix4dArray([Gf.Matrix4d(*m.T.reshape(-1).tolist()) for m in matrices])
    ok = UsdSkel.SkinPoints(USD_TOKENS[method], Gf.Matrix4d(1), xf, Vt.IntArray(idx.reshape(-1).tolist()),
                            Vt.FloatArray(w.reshape(-1).tolist()), idx.shape[1], pts, True)
    assert ok
    return np.array(pts, dtype=np.float64)


def random_rig(rng, v=40, k=3, j=5, s=4, scale=True):
    points = rng.normal(size=(v, 3))
    idx = rng.integers(0, j, size=(v, k))
    w = rng.random((v, k))
    w /= w.sum(axis=1, keepdims=True)
    m = np.zeros((s, j, 4, 4))
    m[..., :3, :3] = Rotation.random(s * j, random_state=rng.integers(1 << 31)).as_matrix().reshape(s, j, 3, 3)
    if scale:  # non-uniform scale after the rotation, and some shear
        a = np.eye(3) + rng.uniform(-0.4, 0.4, size=(s, j, 3, 3))
        m[..., :3, :3] = m[..., :3, :3] @ a
    m[..., :3, 3] = rng.normal(size=(s, j, 3))
    m[..., 3, 3] = 1.0
    return points, idx, w, m


@pytest.mark.parametrize("method", ["lbs", "dqs"])
@pytest.mark.parametrize("scale", [False, True])
def test_matches_usdskel_skinpoints(rng, method, scale):
    points, idx, w, m = random_rig(rng, scale=scale)
    ours = getattr(skin, method)(points, idx, w, m)
    assert ours.shape == (m.shape[0], len(points), 3)
    for s in range(m.shape[0]):
        expected = usd_skin(method, points, idx, w, m[s])
        np.testing.assert_allclose(ours[s], expected, atol=2e-5 * (1 + np.abs(expected).max()))


@settings(max_examples=30, deadline=None)
@given(block=st.integers(1, 300), seed=st.integers(0, 2**31 - 1), method=st.sampled_from(["lbs", "dqs"]))
def test_block_size_does_not_change_the_result(block, seed, method):
    points, idx, w, m = random_rig(np.random.default_rng(seed), v=23, s=7)
    f = getattr(skin, method)
    np.testing.assert_allclose(f(points, idx, w, m, block=block), f(points, idx, w, m, block=10**6), atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_dqs_does_not_depend_on_influence_order_or_quaternion_sign(seed):
    """Antipodality: the blend is taken on the pivot's hemisphere, whichever column holds it."""
    rng = np.random.default_rng(seed)
    points, idx, w, m = random_rig(rng, scale=False)
    perm = rng.permutation(idx.shape[1])
    np.testing.assert_allclose(skin.dqs(points, idx[:, perm], w[:, perm], m), skin.dqs(points, idx, w, m), atol=1e-10)


def test_all_weight_on_one_joint_moves_rigidly(rng):
    points, _, _, m = random_rig(rng, scale=False)
    idx = np.zeros((len(points), 2), int)
    idx[:, 1] = 3
    w = np.tile([1.0, 0.0], (len(points), 1))
    for f in (skin.lbs, skin.dqs):
        out = f(points, idx, w, m)
        expected = points @ m[:, 0, :3, :3].transpose(0, 2, 1) + m[:, 0, None, :3, 3]
        np.testing.assert_allclose(out, expected, atol=1e-12)
        d_rest = np.linalg.norm(points[:, None] - points[None], axis=-1)
        d_out = np.linalg.norm(out[:, :, None] - out[:, None], axis=-1)
        np.testing.assert_allclose(d_out, np.broadcast_to(d_rest, d_out.shape), atol=1e-12)


def _twisted_cylinder(method, turns=0.5, rings=11, around=64):
    """A cylinder along z (radius 1, height 2), its top joint twisted by ``turns`` about z; weights linear in z."""
    z = np.linspace(0.0, 2.0, rings)
    a = np.linspace(0.0, 2 * np.pi, around, endpoint=False)
    points = np.stack(np.broadcast_arrays(np.cos(a)[None], np.sin(a)[None], z[:, None]), -1).reshape(-1, 3)
    w1 = points[:, 2] / 2.0
    m = np.tile(np.eye(4), (1, 2, 1, 1))
    m[0, 1, :3, :3] = Rotation.from_rotvec([0, 0, 2 * np.pi * turns]).as_matrix()
    out = getattr(skin, method)(points, np.tile([0, 1], (len(points), 1)), np.stack([1 - w1, w1], 1), m)[0]
    ring = out.reshape(rings, around, 3)
    x, y = ring[..., 0], ring[..., 1]
    area = 0.5 * np.abs(np.sum(x * np.roll(y, -1, 1) - np.roll(x, -1, 1) * y, axis=1))  # shoelace, per ring
    return area, 0.5 * around * np.sin(2 * np.pi / around)  # the rest polygon's area


def test_dqs_keeps_cross_sections_under_a_half_turn_twist_and_lbs_collapses():
    dqs_area, rest = _twisted_cylinder("dqs")
    lbs_area, _ = _twisted_cylinder("lbs")
    np.testing.assert_allclose(dqs_area, rest, rtol=0.01)
    assert lbs_area[5] < 1e-9 * rest  # the middle ring (weights ½, ½) collapses to the axis
    assert np.all(lbs_area[1:-1] < 0.9 * rest)  # candy wrapper: every blended ring shrinks


def test_vertex_without_weights_keeps_its_position_under_dqs(rng):
    points, idx, w, m = random_rig(rng, v=5, scale=False)
    w[2] = 0.0
    out = skin.dqs(points, idx, w, m)
    np.testing.assert_array_equal(out[:, 2], np.broadcast_to(points[2], (m.shape[0], 3)))


def test_mirror_matrices_keep_dqs_equal_to_the_matrix(rng):
    """A reflected joint: the stretch phase carries the mirror, the rigid phase the rest (M p exactly)."""
    points, _, _, m = random_rig(rng, scale=False)
    m[..., :3, 0] *= -1.0
    idx = np.zeros((len(points), 1), int)
    out = skin.dqs(points, idx, np.ones((len(points), 1)), m)
    np.testing.assert_allclose(out, points @ m[:, 0, :3, :3].transpose(0, 2, 1) + m[:, 0, None, :3, 3], atol=1e-12)


@pytest.mark.parametrize("bad, what", [
    (dict(idx=np.full((4, 2), 9)), "expected indices in [0, 5)"),
    (dict(points=np.zeros((4, 2))), "points: expected shape (V, 3)"),
    (dict(w=np.ones((4, 3))), "expected shape (4, K) each"),
    (dict(m=np.zeros((5, 4, 4))), "expected shape (S, J, 4, 4)"),
])
def test_bad_inputs_are_named(bad, what):
    args = dict(points=np.zeros((4, 3)), idx=np.zeros((4, 2), int), w=np.ones((4, 2)), m=np.tile(np.eye(4), (1, 5, 1, 1)))
    args.update(bad)
    with pytest.raises(KeybakeError, match=__import__("re").escape(what)):
        skin.lbs(args["points"], args["idx"], args["w"], args["m"])


def test_dqs_blends_the_short_way_between_antipodal_quaternions():
    """170° and 190° (= −170°) about z: their quaternions (w ≥ 0 both) have a negative dot product.

    Flipped onto the pivot's hemisphere, the half-half blend is the 180°
    turn (10° from each); summed as they come it would be the identity.
    Unequal weights: the normalised blend of the aligned quaternions
    (nlerp, computed here with scipy's), on the short arc.
    """
    m = np.tile(np.eye(4), (1, 2, 1, 1))
    m[0, 0, :3, :3] = Rotation.from_rotvec([0, 0, np.radians(170)]).as_matrix()
    m[0, 1, :3, :3] = Rotation.from_rotvec([0, 0, np.radians(-170)]).as_matrix()
    q0 = Rotation.from_matrix(m[0, 0, :3, :3]).as_quat()
    q1 = Rotation.from_matrix(m[0, 1, :3, :3]).as_quat()
    q1 = -q1 if np.dot(q0, q1) < 0 else q1
    for w in ([0.5, 0.5], [0.6, 0.4], [0.4, 0.6], [0.9, 0.1]):
        out = skin.dqs([[1.0, 0.0, 0.0]], [[0, 1]], [w], m)[0, 0]
        angle = np.degrees(np.arctan2(out[1], out[0])) % 360
        expected = Rotation.from_quat(w[0] * q0 + w[1] * q1).apply([1.0, 0.0, 0.0])
        np.testing.assert_allclose(out, expected, atol=1e-12)
        assert 170 - 1e-9 <= angle <= 190 + 1e-9  # the short way
    assert abs(np.degrees(np.arctan2(*skin.dqs([[1.0, 0, 0]], [[0, 1]], [[0.5, 0.5]], m)[0, 0, [1, 0]])) % 360 - 180) < 1e-9
