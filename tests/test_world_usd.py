"""keybake.world against OpenUSD's ComputeLocalToWorldTransform at every sample (1e-9).

Fixture: fixtures/usd/world/world.usda (make_world_fixtures.py): nested
static ancestors with pivots, a mirror, a pivoted static prim between two
tracks, !resetXformStack! on a track and on a static prim, an animated
ancestor left out by ``select`` (composed by OpenUSD at each sample), and
instanceable prims.  Its animated prims use translate / orient / scale ops,
which USD interpolates as keybake's slerp method does, so the oracle holds
between the keys too.  JSON animations: parent links only, composed in the
test with scipy.
"""
from __future__ import annotations

import os
import warnings

import numpy as np
import pytest
from pxr import Usd, UsdGeom
from scipy.spatial.transform import Rotation

import keybake
from keybake.model import Animation, Track
from keybake.world import world, world_matrices

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
WORLD = os.path.join(ROOT, "fixtures", "usd", "world", "world.usda")
TOL = 1e-9


def usd_world(path, prim, times):
    stage = Usd.Stage.Open(path)
    p = stage.GetPrimAtPath(prim)
    return np.array([np.array(UsdGeom.XformCache(Usd.TimeCode(t)).GetLocalToWorldTransform(p)).T for t in times])


def trs_matrices(track):
    m = np.zeros((track.key_count, 4, 4))
    m[:, :3, :3] = Rotation.from_quat(track.rotation[:, [1, 2, 3, 0]]).as_matrix() * track.scale[:, None, :]
    m[:, :3, 3] = track.translation
    m[:, 3, 3] = 1.0
    return m


@pytest.mark.parametrize("select", [None, ["/World/Mirror*", "/World/Spin/*", "/World/Crowd/*"]])
def test_world_matrices_equal_compute_local_to_world_at_every_sample(select):
    anim = keybake.load(WORLD, select=select)
    baked = keybake.resample(anim, fps=96)
    assert baked.tracks[0].key_count == 97  # 24 time codes at 96 fps: mostly between the keys
    mats = world_matrices(baked)
    for track, m in zip(baked.tracks, mats):
        np.testing.assert_allclose(m, usd_world(WORLD, track.name, track.times), atol=TOL, rtol=0, err_msg=track.name)


def test_world_tracks_have_no_parents_and_recompose_to_the_oracle():
    out = world(keybake.load(WORLD), fps=48)
    names = {t.name for t in out.tracks}
    assert {"/World/Mirror/Arm/Elbow/Hand", "/World/Spin/Free/Leaf", "/World/Spin/Cut/Tip", "/World/Crowd/Guy2"} <= names
    for track in out.tracks:
        assert track.parent is None
        np.testing.assert_allclose(trs_matrices(track), usd_world(WORLD, track.name, track.times), atol=TOL, rtol=0,
                                   err_msg=track.name)


def test_mirrored_world_keeps_its_handedness():
    out = world(keybake.load(WORLD), fps=24)
    hand = out.track("/World/Mirror/Arm/Elbow/Hand")  # mirror ancestor × mirrored scale: det > 0
    arm = out.track("/World/Mirror/Arm")              # one mirror: det < 0
    assert np.all(np.prod(hand.scale, axis=1) > 0) and np.all(np.prod(arm.scale, axis=1) < 0)


def test_reset_xform_stack_cuts_the_chain():
    out = world(keybake.load(WORLD), fps=24)
    free, local = out.track("/World/Spin/Free"), keybake.load(WORLD).track("/World/Spin/Free")
    keys = np.isin(free.times, local.times)
    np.testing.assert_allclose(free.translation[keys], local.translation, atol=TOL)  # nothing above applies


def _json_animation():
    rng = np.random.default_rng(7)
    times = np.array([0.0, 12.0, 24.0])

    def track(name, parent):
        q = Rotation.random(3, random_state=rng.integers(1 << 31)).as_quat()[:, [3, 0, 1, 2]]
        return Track(name=name, times=times, translation=rng.normal(size=(3, 3)), rotation=q,
                     scale=rng.uniform(0.5, 2.0, size=(3, 3)) * [1, 1, -1], parent=parent)

    # children listed before their parents: composition must not depend on the order
    return Animation(tracks=[track("hand", "arm"), track("arm", "root"), track("root", None)])


def test_json_tracks_compose_through_parent_links_only():
    anim = _json_animation()
    mats = world_matrices(keybake.resample(anim, times=anim.tracks[0].times))
    local = {t.name: trs_matrices(t) for t in anim.tracks}
    expected = {"root": local["root"]}
    expected["arm"] = expected["root"] @ local["arm"]
    expected["hand"] = expected["arm"] @ local["hand"]
    for track, m in zip(anim.tracks, mats):
        np.testing.assert_allclose(m, expected[track.name], atol=1e-12, err_msg=track.name)


def test_joint_tracks_stay_in_joint_space_with_a_warning():
    src = os.path.join(ROOT, "fixtures", "usd", "skel.usda")
    anim = keybake.load(src)
    with pytest.warns(keybake.KeybakeWarning, match="joint space"):
        out = world(anim, times=anim.tracks[0].times)
    for before, after in zip(anim.tracks, out.tracks):
        if before.joint is not None:
            np.testing.assert_allclose(after.translation, before.translation, atol=1e-12)


def test_world_space_json_round_trip(tmp_path):
    out = world(keybake.load(WORLD), fps=24)
    path = str(tmp_path / "world.json")
    keybake.save(out, path)
    back = keybake.load(path)
    for a, b in zip(out.tracks, back.tracks):
        assert b.parent is None
        np.testing.assert_allclose(b.translation, a.translation, atol=1e-12)


def test_a_missing_parent_is_named():
    bad = Animation(tracks=[Track(name="hand", times=[0.0], parent="ghost")])
    with pytest.raises(keybake.KeybakeError, match="ghost"):
        world_matrices(bad)


def test_usd_tracks_without_their_file_warn_that_static_ancestors_are_unknown():
    anim = keybake.load(WORLD).replace(source_path=None)
    with pytest.warns(keybake.KeybakeWarning, match="static ancestors"):
        world_matrices(keybake.resample(anim, fps=24))


def test_usd_chain_is_what_openusd_composes_between_a_track_and_its_anchor():
    """usd_chain, the public helper reduce and world share: world(prim) = world(anchor) · chain · local(prim),
    every factor from OpenUSD (XformCache, GetLocalTransformation); no anchor means the stage root or a reset."""
    from keybake.world import usd_chain, usd_stage

    anim = keybake.load(WORLD)
    stage = usd_stage(anim)
    assert stage is not None and usd_stage(anim.replace(source_path=None)) is None
    names = {t.name for t in anim.tracks if t.joint is None}
    times = np.array([0.0, 5.5, 12.0, 23.0])
    anchored = 0
    for name in sorted(names):
        anchor, chain = usd_chain(stage, name, names, times)
        assert chain.shape == (len(times), 4, 4)
        xf = UsdGeom.Xformable(stage.GetPrimAtPath(name))
        local = np.array([np.array(xf.GetLocalTransformation(Usd.TimeCode(t))).T for t in times])
        above = np.eye(4) if anchor is None else usd_world(WORLD, anchor, times)
        anchored += anchor is not None
        np.testing.assert_allclose(above @ chain @ local, usd_world(WORLD, name, times), atol=TOL, rtol=0,
                                   err_msg=name)
    assert anchored  # the fixture has tracks under other tracks
