"""``--method source`` and the fidelity check inside ``resample``, with OpenUSD as the oracle.

Every expected value is OpenUSD's (``GetLocalTransformation`` of the source,
and of the baked layer) or scipy's; keybake produces the values under test.
"""
from __future__ import annotations

import dataclasses
import os
import warnings

import numpy as np
import pytest
from click.testing import CliRunner
from pxr import Usd, UsdGeom
from scipy.spatial.transform import Rotation

import keybake
from keybake.cli.main import cli
from keybake.errors import KeybakeError, KeybakeWarning
from keybake.fidelity import FIDELITY_KEY

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FID = os.path.join(ROOT, "fixtures", "usd", "fidelity")
USD = os.path.join(ROOT, "fixtures", "usd")
CASES = ["spline.usda", "spin3.usda", "spin5.usda", "block.usda", "mirror.usda", "trs_double.usda"]


def fid(name):
    return os.path.join(FID, name)


def compose(t, q, s):
    m = np.zeros((len(t), 4, 4))
    m[:, :3, :3] = Rotation.from_quat(np.asarray(q)[:, [1, 2, 3, 0]]).as_matrix() * np.asarray(s)[:, None, :]
    m[:, :3, 3] = t
    m[:, 3, 3] = 1.0
    return m


def usd_local(stage, prim, times):
    xf = UsdGeom.Xformable(stage.GetPrimAtPath(prim))
    return np.array([np.array(xf.GetLocalTransformation(Usd.TimeCode(float(x)))).T for x in times])


def trs_representable(m):
    a = m[:, :3, :3]
    g = np.swapaxes(a, 1, 2) @ a
    off = g - np.diagonal(g, axis1=1, axis2=2)[:, :, None] * np.eye(3)
    return np.abs(off).max(axis=(1, 2)) <= 1e-9 * np.maximum(np.abs(g).max(axis=(1, 2)), 1e-300)


def quiet_resample(anim, **kw):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = keybake.resample(anim, **kw)
    return out, [w.message for w in caught if isinstance(w.message, KeybakeWarning)]


@pytest.mark.parametrize("name", CASES)
def test_source_bake_equals_usd_at_4x_the_stage_rate(name):
    path = fid(name)
    anim = keybake.load(path)
    stage = Usd.Stage.Open(path)
    step = stage.GetTimeCodesPerSecond() / stage.GetFramesPerSecond() / 4
    baked, caught = quiet_resample(anim, method="source", step=step)
    assert not [w for w in caught if "departs" in w.what]
    for track in baked.tracks:
        want = usd_local(stage, track.name, track.times)
        ok = trs_representable(want)
        assert ok.sum() >= len(ok) // 3
        got = compose(track.translation, track.rotation, track.scale)
        assert np.abs(got - want)[ok].max() <= 1e-9 * max(1.0, np.abs(want).max()), track.label


def test_source_bake_written_as_usd_evaluates_like_the_source(tmp_path):
    """End to end: OpenUSD's evaluation of the baked layer equals the source's at the samples (double ops)."""
    out = tmp_path / "baked.usda"
    result = CliRunner().invoke(cli, ["resample", fid("spline.usda"), "-o", str(out), "--method", "source",
                                      "--step", "0.25", "--usd-layout", "flatten"])
    assert result.exit_code == 0, result.output
    src, bake = Usd.Stage.Open(fid("spline.usda")), Usd.Stage.Open(str(out))
    times = np.arange(0, 48.25, 0.25)
    assert np.abs(usd_local(bake, "/World/Arm", times) - usd_local(src, "/World/Arm", times)).max() < 1e-9


def test_source_on_skel_equals_anim_query():
    path = os.path.join(USD, "skel.usda")
    anim = keybake.load(path)
    baked, _ = quiet_resample(anim, method="source", step=0.25)
    from pxr import UsdSkel
    stage = Usd.Stage.Open(path)
    joints = [t for t in baked.tracks if t.joint]
    query = UsdSkel.Cache().GetAnimQuery(stage.GetPrimAtPath(joints[0].name))
    order = [str(j) for j in query.GetJointOrder()]
    for track in joints:
        j = order.index(track.joint)
        for i, x in enumerate(track.times):
            tr, rot, sc = query.ComputeJointLocalTransformComponents(Usd.TimeCode(float(x)))
            q = np.array([rot[j].GetReal(), *rot[j].GetImaginary()])
            assert np.allclose(track.translation[i], np.array(tr[j]), atol=1e-6)
            assert abs(abs(np.dot(track.rotation[i], q / np.linalg.norm(q))) - 1) < 1e-6


def test_source_is_slerp_for_tracks_without_an_origin():
    anim = keybake.load(fid("trs_double.usda"))
    plain = anim.replace(tracks=[dataclasses.replace(t, origin=None) for t in anim.tracks])
    a, _ = quiet_resample(plain, method="source", step=0.5)
    b, _ = quiet_resample(plain, method="slerp", step=0.5)
    for ta, tb in zip(a.tracks, b.tracks):
        assert np.allclose(ta.rotation, tb.rotation, atol=1e-15) and np.array_equal(ta.translation, tb.translation)


def test_mixed_tracks_each_follow_their_own_source():
    spin = keybake.load(fid("spin3.usda")).tracks[0]
    json_like = dataclasses.replace(spin, name="/Json", origin=None)
    anim = keybake.load(fid("spin3.usda")).replace(tracks=[spin, json_like])
    baked, _ = quiet_resample(anim, method="source", times=[1.0, 24.875, 48.75])
    stage = Usd.Stage.Open(fid("spin3.usda"))
    usd_angle = stage.GetPrimAtPath("/Top").GetAttribute("xformOp:rotateZ:spin").Get(24.875)
    want = Rotation.from_euler("z", usd_angle, degrees=True).as_quat()[[3, 0, 1, 2]]
    assert abs(abs(np.dot(baked.tracks[0].rotation[1], want)) - 1) < 1e-9
    assert np.allclose(np.abs(baked.tracks[1].rotation[:, 0]), 1.0)  # slerp of two identity keys


def test_every_bake_reports_fidelity_and_warns_once_per_track():
    anim = keybake.load(fid("spin5.usda"))
    baked, caught = quiet_resample(anim)
    departs = [w for w in caught if "departs" in w.what]
    assert len(departs) == 1
    w = departs[0]
    assert (w.file, w.track, w.param) == (fid("spin5.usda"), "/Top", "method")
    report = baked.metadata[FIDELITY_KEY]
    assert report["method"] == "slerp" and report["tracks"][0]["maxRotDeg"] > 179
    assert w.time == report["tracks"][0]["time"]
    baked_src, caught_src = quiet_resample(anim, method="source")
    assert not [w for w in caught_src if "departs" in w.what]
    assert baked_src.metadata[FIDELITY_KEY]["tracks"][0]["maxRotDeg"] == 0.0


def test_fidelity_tolerance_is_a_parameter():
    anim = keybake.load(fid("spin5.usda"))
    _, caught = quiet_resample(anim, fidelity_tol=(180.0, 1.0))
    assert not [w for w in caught if "departs" in w.what]
    with pytest.raises(KeybakeError) as e:
        keybake.resample(anim, fidelity_tol=(-1, 0))
    assert e.value.param == "fidelity_tol"


def test_strict_cli_bake_of_a_departing_source_exits_2(tmp_path):
    out = tmp_path / "o.usda"
    result = CliRunner().invoke(cli, ["resample", fid("spin3.usda"), "-o", str(out), "--strict"])
    assert result.exit_code == 2 and "departs from the source's own interpolation" in result.output
    assert not out.exists()
    ok = CliRunner().invoke(cli, ["resample", fid("spin3.usda"), "-o", str(out), "--strict", "--method", "source"])
    assert ok.exit_code == 0, ok.output


def test_empty_bake_is_an_error_unless_allowed(tmp_path):
    anim = keybake.load(fid("static.usda"))
    assert anim.tracks == ()
    with pytest.raises(KeybakeError) as e:
        keybake.resample(anim)
    assert e.value.param == "allow_empty"
    assert keybake.resample(anim, allow_empty=True).tracks == ()
    out = tmp_path / "o.usda"
    for args in (["resample", fid("static.usda")], ["resample", fid("spin3.usda"), "--select", "/Nothing*"]):
        result = CliRunner().invoke(cli, [*args, "-o", str(out)])
        assert result.exit_code == 2, result.output
        assert "no animated" in result.output and args[1] in result.output
        assert not out.exists()
    ok = CliRunner().invoke(cli, ["resample", fid("static.usda"), "-o", str(out), "--allow-empty"])
    assert ok.exit_code == 0, ok.output


def test_output_frames_per_second_is_the_bake_rate(tmp_path):
    anim = keybake.load(fid("trs_double.usda"))
    baked, _ = quiet_resample(anim, fps=60)
    assert baked.frames_per_second == 60.0
    assert baked.tracks[0].times[3] == 1.2
    assert baked.tracks[0].times[-1] == 48.0
    same, _ = quiet_resample(anim, step=0.5)
    assert same.frames_per_second == anim.frames_per_second


def test_report_and_inspect_json_carry_the_fidelity_figures(tmp_path):
    import json

    out, rep = tmp_path / "o.usda", tmp_path / "report.json"
    result = CliRunner().invoke(cli, ["resample", fid("spin5.usda"), "-o", str(out), "--report", str(rep)])
    assert result.exit_code == 0, result.output
    (bake,) = json.loads(rep.read_text())["files"]
    assert bake["input"] == fid("spin5.usda") and bake["tracks"] == 1
    (entry,) = bake["sourceFidelity"]["tracks"]
    assert entry["track"] == "/Top" and entry["maxRotDeg"] > 179 and entry["exceeds"]
    shown = CliRunner().invoke(cli, ["inspect", "--json", fid("spin5.usda")])
    assert shown.exit_code == 0, shown.output
    (track,) = json.loads(shown.output)["tracks"]
    assert track["sourceFidelity"]["method"] == "slerp" and track["sourceFidelity"]["maxRotDeg"] > 179
