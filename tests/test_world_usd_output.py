"""``resample --space world`` to USD: every prim of the composed overlay sits where the source puts it.

The oracle is OpenUSD: ComputeLocalToWorldTransform of every Xformable prim
(baked tracks, their static children, instanced and reset prims) in the
output stage equals the same prim's in the source stage at every sample,
within 1e-9 (double precision).  Baked prims are authored under
!resetXformStack!, so they ignore their ancestors' (also baked) transforms.
"""
from __future__ import annotations

import os

import numpy as np
from click.testing import CliRunner
from pxr import Usd, UsdGeom

import keybake
from keybake.cli.main import cli

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
WORLD = os.path.join(ROOT, "fixtures", "usd", "world", "world.usda")


def _world(stage, prim, t):
    return np.array(UsdGeom.XformCache(Usd.TimeCode(t)).GetLocalToWorldTransform(prim))


def test_world_space_usd_overlay_keeps_every_prim_where_the_source_has_it(tmp_path):
    out = tmp_path / "world.usda"
    r = CliRunner().invoke(cli, ["resample", WORLD, "-o", str(out), "--space", "world", "--precision", "double",
                                 "--fps", "48"])
    assert r.exit_code == 0, r.output
    src, baked = Usd.Stage.Open(WORLD), Usd.Stage.Open(str(out))
    anim = keybake.load(str(out))
    times = anim.tracks[0].times
    assert len(times) > 10
    xformables = [p for p in src.Traverse(Usd.TraverseInstanceProxies()) if p.IsA(UsdGeom.Xformable)]
    assert len(xformables) > len(anim.tracks)  # static descendants are checked too
    worst = 0.0
    for prim in xformables:
        other = baked.GetPrimAtPath(prim.GetPath())
        for t in times:
            worst = max(worst, np.abs(_world(baked, other, t) - _world(src, prim, t)).max())
    assert worst <= 1e-9, worst
    for track in anim.tracks:
        assert UsdGeom.Xformable(baked.GetPrimAtPath(track.name)).GetResetXformStack()


def test_world_space_tracks_say_so():
    anim = keybake.world(keybake.load(WORLD), fps=24)
    assert anim.space == "world" and all(t.parent is None for t in anim.tracks)
    assert keybake.load(WORLD).space == "local"
