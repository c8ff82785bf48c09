"""A world-space bake written to JSON stays world-space (found by the adversarial pass).

``resample nested.usda --space world -o w.json`` wrote world keys without
parents and without saying they were world keys; ``resample w.json -o
w.usda`` then authored the hand's world transform as a local one under the
arm (exit 0, 1.41 units off at t = 24), and ``-o w.glb`` wrote them onto
child nodes.  JSON now records ``"space": "world"``.  Oracle: OpenUSD's
``ComputeLocalToWorldTransform`` on the source and on the output.
"""
from __future__ import annotations

import json
import os

import numpy as np
from pxr import Usd, UsdGeom

from errorcases import assert_one_error, run_cli

NESTED = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "fixtures", "usd", "nested.usda")
TIMES = [0, 7, 24, 36, 48]


def _world(path, prim):
    stage = Usd.Stage.Open(path)
    xf = UsdGeom.Xformable(stage.GetPrimAtPath(prim))
    return [np.array(xf.ComputeLocalToWorldTransform(Usd.TimeCode(t))) for t in TIMES]


def _world_json(tmp_path):
    times = ",".join(map(str, TIMES))
    result = run_cli(["resample", NESTED, "--space", "world", "-o", "w.json", "--method", "source", "--times", times],
                     cwd=str(tmp_path))
    assert result.code == 0, result.stderr
    return times


def test_a_world_json_bake_says_so_and_converts_to_the_same_world_transforms_in_usd(tmp_path):
    times = _world_json(tmp_path)
    with open(tmp_path / "w.json", encoding="utf-8") as f:
        assert json.load(f)["space"] == "world"
    result = run_cli(["resample", "w.json", "-o", "w.usda", "--method", "source", "--times", times],
                     cwd=str(tmp_path))
    assert result.code == 0, result.stderr
    for prim in ("/World/Arm", "/World/Arm/Hand"):
        for got, want in zip(_world(str(tmp_path / "w.usda"), prim), _world(NESTED, prim)):
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_a_world_json_bake_is_refused_for_gltf(tmp_path):
    _world_json(tmp_path)
    result = run_cli(["resample", "w.json", "-o", "w.glb"], cwd=str(tmp_path))
    assert_one_error(result, "keybake: error: w.glb: ", "world-space")
    assert not os.path.exists(tmp_path / "w.glb")


def test_a_local_bake_writes_no_space_field(tmp_path):
    result = run_cli(["resample", NESTED, "-o", "l.json", "--times", "0,24"], cwd=str(tmp_path))
    assert result.code == 0, result.stderr
    with open(tmp_path / "l.json", encoding="utf-8") as f:
        assert "space" not in json.load(f)


def test_diff_of_a_local_and_a_world_bake_warns_that_nested_tracks_are_not_comparable():
    import warnings

    from keybake.compare import diff_animations
    from keybake.errors import KeybakeWarning
    from keybake.model import Animation, Track

    parent = Track(name="/P", times=[0.0, 1.0], translation=[[0, 0, 0], [1, 0, 0]])
    child = Track(name="/P/C", times=[0.0, 1.0], translation=[[0, 1, 0], [0, 1, 0]], parent="/P")
    local = Animation(tracks=[parent, child])
    world = Animation(tracks=[parent, Track(name="/P/C", times=[0.0, 1.0], translation=[[0, 1, 0], [1, 1, 0]])],
                      space="world")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        diff_animations(local, world)
        diff_animations(world, world)
    messages = [str(w.message) for w in caught if issubclass(w.category, KeybakeWarning)]
    assert len(messages) == 1 and "A is local-space and B is world-space" in messages[0] and "/P/C" in messages[0]
