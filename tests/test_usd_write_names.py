"""Track names are checked as USD prim paths before anything is written; collisions are refused (issue 10).

OpenUSD is the oracle for what a valid prim path is and for what a written
file holds: a name is either refused (a KeybakeError naming the track, no
output touched) or written and reopened by OpenUSD with a prim at exactly
that path, which keybake reads back under the same name.
"""
from __future__ import annotations

import json
import os

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st, HealthCheck
from pxr import Sdf, Usd, UsdSkel

import keybake
from keybake.errors import KeybakeError
from keybake.formats.usd.read import read_usd
from keybake.model import Animation, Track

try:
    from errorcases import assert_one_error, assert_untouched, run_cli
except ImportError:  # pragma: no cover
    from .errorcases import assert_one_error, assert_untouched, run_cli

GOOD_USDA = b'#usda 1.0\ndef Xform "Good"\n{\n}\n'


def _doc(*tracks):
    return {"format": "keybake", "version": 1, "timeCodesPerSecond": 24, "framesPerSecond": 24,
            "tracks": [dict(times=[0, 12], translation=[[0, 0, 0], [1, 2, 3]], **t) for t in tracks]}


def _json(tmp_path, *tracks):
    path = tmp_path / "in.json"
    path.write_text(json.dumps(_doc(*tracks)))
    return str(path)


BAD_NAMES = ["/World{v=a}Arm", "/A\nB", "Arm", "World/Arm", "/A.b", "/A/", "/", "/A B", "/A/../B", "/A[x]",
             "/A\x00B", "/1abc", "/A:b"]


@pytest.mark.parametrize("ext", [".usda", ".usdc"])
@pytest.mark.parametrize("name", BAD_NAMES)
def test_bad_track_names_are_refused_naming_the_track_and_the_output_is_untouched(tmp_path, name, ext):
    src = _json(tmp_path, {"name": "/Fine"}, {"name": name})
    out = tmp_path / f"good{ext}"
    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.ImportFromString(GOOD_USDA.decode())
    layer.Export(str(out))
    good = out.read_bytes()
    result = run_cli(["resample", src, "-o", str(out)])
    line = assert_one_error(result, str(out), "prim path")
    assert repr(name)[1:-1] in line or name in line
    assert_untouched(str(out), good)
    assert Usd.Stage.Open(str(out)).GetPrimAtPath("/Good").IsValid()


def test_a_name_usd_would_cut_short_does_not_merge_with_its_prefix(tmp_path):
    anim = Animation(tracks=[Track("/A", [0.0, 1.0]), Track("/A\nB", [0.0, 1.0], translation=[1, 2, 3])])
    out = tmp_path / "o.usda"
    with pytest.raises(KeybakeError, match="prim path") as e:
        keybake.save(anim, str(out))
    assert e.value.track == "/A\nB"
    assert not out.exists() and os.listdir(tmp_path) == []


def test_an_xform_track_and_a_skel_track_on_one_path_are_refused(tmp_path):
    anim = Animation(tracks=[Track("/A", [0.0, 1.0]), Track("/A", [0.0, 1.0], joint="Hip")])
    with pytest.raises(KeybakeError, match="transform track or a SkelAnimation, got both at /A"):
        keybake.save(anim, str(tmp_path / "o.usda"))
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("joint", ["", "a b", "Hip\nKnee", "Hip/", "a.b", 'q"uote'])
def test_joints_usdskel_cannot_carry_are_refused(tmp_path, joint):
    anim = Animation(tracks=[Track("/Anim", [0.0, 1.0], joint="Hip"), Track("/Anim", [0.0, 1.0], joint=joint)])
    with pytest.raises(KeybakeError, match="joint path like Hip/Knee") as e:
        keybake.save(anim, str(tmp_path / "o.usda"))
    assert e.value.track == Track("/Anim", [0.0], joint=joint).label
    assert os.listdir(tmp_path) == []


def test_a_joint_given_twice_is_refused():
    from keybake.formats.usd.names import group_tracks

    tracks = [Track("/Anim", [0.0, 1.0], joint="Hip"), Track("/Anim", [0.0, 1.0], joint="Hip")]
    with pytest.raises(KeybakeError, match="'Hip' twice"):
        group_tracks(tracks)  # Animation itself refuses duplicate labels; the writer checks on its own too


def test_an_xform_prim_given_twice_is_refused():
    from keybake.formats.usd.names import group_tracks

    with pytest.raises(KeybakeError, match="two for /A"):
        group_tracks([Track("/A", [0.0]), Track("/A", [0.0])])


def test_utf8_prim_names_and_joints_round_trip(tmp_path):
    anim = Animation(tracks=[Track("/Wörld/Ärm", [0.0, 1.0], translation=[[0, 0, 0], [1, 0, 0]]),
                             Track("/Wörld/Anim", [0.0, 1.0], joint="Hüfte"),
                             Track("/Wörld/Anim", [0.0, 1.0], joint="Hüfte/Knie", translation=[0, 2, 0])])
    out = str(tmp_path / "u.usda")
    keybake.save(anim, out)
    stage = Usd.Stage.Open(out)
    assert stage.GetPrimAtPath("/Wörld/Ärm").IsValid()
    joints = list(UsdSkel.Animation(stage.GetPrimAtPath("/Wörld/Anim")).GetJointsAttr().Get())
    assert joints == ["Hüfte", "Hüfte/Knie"]
    back = read_usd(out)
    assert sorted(t.label for t in back.tracks) == sorted(t.label for t in anim.tracks)


_NAME_CHARS = st.sampled_from(list("AbZ_09/{}=.[]:- \n\t\"'\\@äЖ") + ["\x00", "\x7f"])


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(name=st.text(_NAME_CHARS, min_size=0, max_size=12).map(lambda s: "/" + s if s[:1] != "/" else s))
def test_any_name_is_refused_before_writing_or_written_at_exactly_that_path(tmp_path, name):
    out = tmp_path / "h.usda"
    if out.exists():
        out.unlink()
    anim = Animation(tracks=[Track(name, [0.0, 1.0], translation=[[0, 0, 0], [1, 2, 3]])])
    ok = Sdf.Path.IsValidPathString(name)
    ok = ok[0] if isinstance(ok, tuple) else bool(ok)
    try:
        keybake.save(anim, str(out))
    except KeybakeError as e:
        assert e.track == name and not out.exists()
        assert not (ok and Sdf.Path(name).pathString == name and Sdf.Path(name).IsPrimPath()
                    and not Sdf.Path(name).ContainsPrimVariantSelection() and name != "/")
        return
    stage = Usd.Stage.Open(str(out))
    assert [str(p.GetPath()) for p in stage.Traverse()][-1] == name
    assert [t.name for t in read_usd(str(out)).tracks] == [name]
    np.testing.assert_allclose(read_usd(str(out)).tracks[0].translation[1], [1, 2, 3])
