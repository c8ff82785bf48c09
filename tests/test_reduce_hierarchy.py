"""keybake.hierarchy: parent links, affine maps and the shell measure, against direct computations."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial.transform import Rotation

import keybake
from keybake.hierarchy import affine_from_trs, compose, forest, shell_error

FEW = settings(max_examples=50, deadline=None)


def _random_maps(rng, n):
    q = Rotation.random(n, random_state=rng.integers(1 << 30)).as_quat()[:, [3, 0, 1, 2]]
    t = rng.normal(size=(n, 3)) * 10
    s = rng.uniform(-3, 3, size=(n, 3))
    return t, q, s


def _scipy_matrix(t, q, s):
    m = np.zeros((len(t), 4, 4))
    m[:, :3, :3] = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix() * s[:, None, :]
    m[:, :3, 3] = t
    m[:, 3, 3] = 1
    return m


def test_affine_maps_match_scipy_and_compose_like_4x4_products():
    rng = np.random.default_rng(3)
    a, b = _random_maps(rng, 50), _random_maps(rng, 50)
    ma, mb = _scipy_matrix(*a), _scipy_matrix(*b)
    np.testing.assert_allclose(affine_from_trs(*a), ma[:, :3], atol=1e-12)
    np.testing.assert_allclose(compose(affine_from_trs(*a), affine_from_trs(*b)), (ma @ mb)[:, :3], atol=1e-10)


def test_a_non_unit_quaternion_gives_the_rotation_of_its_direction():
    q = np.array([[2.0, 0.0, 0.0, 2.0]])  # 90 degrees about z, length 2*sqrt(2)
    m = affine_from_trs(np.zeros((1, 3)), q, np.ones((1, 3)))
    np.testing.assert_allclose(m[0, :, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)


@FEW
@given(seed=st.integers(0, 10_000), radius=st.floats(1e-3, 100))
def test_shell_error_is_the_largest_displacement_of_the_six_points(seed, radius):
    rng = np.random.default_rng(seed)
    delta = rng.normal(size=(20, 3, 4)) * rng.uniform(1e-3, 10)
    points = np.concatenate([np.eye(3), -np.eye(3)]) * radius
    moved = np.einsum("mij,kj->mki", delta[:, :, :3], points) + delta[:, None, :, 3]
    expected = np.linalg.norm(moved, axis=-1).max(axis=1)
    np.testing.assert_allclose(shell_error(delta, radius), expected, rtol=1e-9)


def _track(name, parent=None, joint=None):
    return keybake.Track(name=name, times=[0.0], parent=parent, joint=joint)


def test_depth_height_and_root_follow_the_parent_links_in_any_order():
    tracks = [_track("/a/b/c", "/a/b"), _track("/a"), _track("/a/b", "/a"), _track("/x", "/not-animated"),
              _track("/a/d", "/a")]
    f = forest(tracks)
    assert f.parent.tolist() == [2, -1, 1, -1, 1]
    assert f.depth.tolist() == [2, 0, 1, 0, 1]
    assert f.height.tolist() == [0, 2, 1, 0, 0]
    assert f.root.tolist() == [1, 1, 1, 3, 1]
    trees = f.trees()
    assert [t.tolist() for t in trees] == [[1, 2, 4, 0], [3]]  # parents before children
    assert forest(tracks, world=False).parent.tolist() == [-1] * 5


def test_skel_joints_take_the_joint_above_them_on_the_same_animation():
    tracks = [_track("/Skel/Anim", joint="hips"), _track("/Skel/Anim", joint="hips/spine"),
              _track("/Other", joint="hips/spine")]
    assert forest(tracks).parent.tolist() == [-1, 0, -1]


def test_a_cycle_is_refused():
    with pytest.raises(keybake.KeybakeError, match="cycle"):
        forest([_track("/a", "/b"), _track("/b", "/c"), _track("/c", "/a")])
