"""Values are checked against the type they are written in (issue 10 "Values that can't be written").

A value a float/half cannot hold is refused with the track, channel, time
and value (forced precision, and SkelAnimation arrays whose types the schema
fixes), or the op is widened to double (``precision="source"``); a non-zero
scale never becomes 0; NaN is refused the same way everywhere.  Written
files are reopened by OpenUSD (the oracle for what the file holds) and by
keybake.
"""
from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdSkel

import keybake
from keybake.errors import KeybakeError
from keybake.formats.usd.read import read_usd
from keybake.model import Animation, Track

try:
    from errorcases import assert_one_error, assert_untouched, run_cli, snapshot
except ImportError:  # pragma: no cover
    from .errorcases import assert_one_error, assert_untouched, run_cli, snapshot

T = np.array([0.0, 1.0, 2.0])


def _save_refused(anim, tmp_path, match, **options):
    out = snapshot(tmp_path, "out.usda", b"#usda 1.0\n")
    with pytest.raises(KeybakeError, match=match) as e:
        keybake.save(anim, out, **options)
    assert_untouched(out, b"#usda 1.0\n")
    assert e.value.file == out
    return e.value


def test_float_overflow_is_refused_with_track_time_and_value(tmp_path):
    tr = np.array([[0, 0, 0], [1e39, 0, 0], [0, 0, 0]])
    anim = Animation(tracks=[Track("/Arm", T, translation=tr)])
    e = _save_refused(anim, tmp_path, r"values a float holds.*got 1e\+39; precision double holds it", precision="float")
    assert (e.track, e.channel, e.time) == ("/Arm", "translation", 1.0)


def test_float_overflow_through_the_cli_names_file_track_time_value(tmp_path):
    src = tmp_path / "in.json"
    src.write_text('{"format": "keybake", "version": 1, "tracks": [{"name": "/Arm", "times": [0, 1], '
                   '"translation": [[0, 0, 0], [0, -1e39, 0]]}]}')
    out = snapshot(tmp_path, "out.usda", b"#usda 1.0\n")
    result = run_cli(["convert", str(src), "-o", out, "--precision", "float"])
    assert_one_error(result, f"{out}: /Arm: translation t=1: expected values a float holds", "-1e+39")
    assert_untouched(out, b"#usda 1.0\n")


def test_double_holds_what_float_cannot(tmp_path):
    tr = np.array([[0, 0, 0], [1e39, 0, 0], [0, 0, 0]])
    out = str(tmp_path / "d.usda")
    keybake.save(Animation(tracks=[Track("/Arm", T, translation=tr)]), out)  # JSON-like input: source = double
    stage = Usd.Stage.Open(out)
    attr = stage.GetPrimAtPath("/Arm").GetAttribute("xformOp:translate")
    assert str(attr.GetTypeName()) == "double3" and attr.Get(1.0)[0] == 1e39
    assert read_usd(out).tracks[0].translation[1, 0] == 1e39


def _usd_source(tmp_path, translate_type="float3", scale_type="half3"):
    path = tmp_path / "src.usda"
    path.write_text(f"""#usda 1.0
def Xform "A"
{{
    {translate_type} xformOp:translate.timeSamples = {{ 0: (0, 0, 0), 2: (1, 2, 3) }}
    {scale_type} xformOp:scale.timeSamples = {{ 0: (1, 1, 1), 2: (2, 2, 2) }}
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:scale"]
}}
""")
    return str(path)


def test_source_precision_widens_an_op_whose_values_do_not_fit(tmp_path):
    anim = read_usd(_usd_source(tmp_path))
    track = anim.tracks[0]
    huge = np.array([[0, 0, 0], [3e38 * 10, 1, 2]])
    tiny = np.array([[1, 1, 1], [1e-8, 1, 1]])
    anim = anim.replace(tracks=[dataclasses.replace(track, translation=huge, scale=tiny)])
    out = str(tmp_path / "w.usda")
    keybake.save(anim, out)
    stage = Usd.Stage.Open(out)
    prim = stage.GetPrimAtPath("/A")
    order = list(prim.GetAttribute("xformOpOrder").Get())
    assert order == ["xformOp:translate:keybake", "xformOp:orient", "xformOp:scale:keybake"]
    tr, sc = prim.GetAttribute(order[0]), prim.GetAttribute(order[2])
    assert (str(tr.GetTypeName()), str(sc.GetTypeName())) == ("double3", "double3")
    assert tr.Get(2.0)[0] == 3e39 and sc.Get(2.0)[0] == 1e-8
    back = read_usd(out).tracks[0]
    assert back.translation[1, 0] == 3e39
    np.testing.assert_allclose(back.scale[1], [1e-8, 1, 1], rtol=1e-9)


def test_source_precision_keeps_the_source_types_when_values_fit(tmp_path):
    src = _usd_source(tmp_path)
    out = str(tmp_path / "k.usda")
    keybake.save(read_usd(src), out)
    stage = Usd.Stage.Open(out)
    prim = stage.GetPrimAtPath("/A")
    assert list(prim.GetAttribute("xformOpOrder").Get()) == ["xformOp:translate", "xformOp:orient", "xformOp:scale"]
    assert str(prim.GetAttribute("xformOp:scale").GetTypeName()) == "half3"
    assert str(prim.GetAttribute("xformOp:translate").GetTypeName()) == "float3"


def _skel(scale_value, t=1.0):
    scale = np.ones((3, 3))
    scale[int(t), 1] = scale_value
    return Animation(tracks=[Track("/Anim", T, joint="Hip"), Track("/Anim", T, joint="Hip/Knee", scale=scale)])


def test_skel_half_overflow_is_refused_with_joint_time_and_value(tmp_path):
    e = _save_refused(_skel(1e5), tmp_path, r"values a half holds .*got 100000.0; the SkelAnimation schema fixes half3")
    assert (e.track, e.channel, e.time) == ("/Anim[Hip/Knee]", "scale", 1.0)


@pytest.mark.parametrize("tiny", [1e-8, -1e-9, 2e-8, 3e-8, 1e-5, 6e-5])
def test_skel_scale_that_rounds_to_zero_or_a_subnormal_in_half_is_refused(tmp_path, tiny):
    # 1e-8 would be written as 0 and 3e-8 as 6e-8: neither is the scale asked for
    e = _save_refused(_skel(tiny, t=2.0), tmp_path, r"scales a half holds to its precision, \|x\| >= 6.1e-05 or 0")
    assert (e.track, e.time) == ("/Anim[Hip/Knee]", 2.0)


def test_skel_smallest_normal_half_scale_is_written_and_read_back(tmp_path):
    out = str(tmp_path / "s.usda")
    keybake.save(_skel(6.2e-5), out)
    stage = Usd.Stage.Open(out)
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/Anim"))
    assert anim.GetScalesAttr().Get(1.0)[1][1] == pytest.approx(6.2e-5, rel=5e-4)
    assert read_usd(out).track("/Anim[Hip/Knee]").scale[1, 1] == pytest.approx(6.2e-5, rel=5e-4)


def test_float_scale_rounding_to_zero_is_refused_and_double_keeps_it(tmp_path):
    anim = Animation(tracks=[Track("/A", T, scale=[[1, 1, 1], [1e-46, 1, 1], [1, 1, 1]])])
    e = _save_refused(anim, tmp_path, "float holds to its precision", precision="float")
    assert (e.track, e.channel, e.time) == ("/A", "scale", 1.0)
    out = str(tmp_path / "d.usda")
    keybake.save(anim, out, precision="double")
    stage = Usd.Stage.Open(out)
    assert stage.GetPrimAtPath("/A").GetAttribute("xformOp:scale").Get(1.0)[0] == 1e-46


def _with_nan(track, channel):
    arrays = {c: np.array(getattr(track, c)) for c in ("translation", "rotation", "scale")}
    arrays[channel][1, 0] = np.nan
    for a in arrays.values():
        a.setflags(write=False)
    # bypasses Track's own NaN check, as a library caller's fast path can
    return Track.from_computed(track, track.times, arrays["translation"], arrays["rotation"], arrays["scale"])


@pytest.mark.parametrize("precision", ["source", "double", "float"])
@pytest.mark.parametrize("ops", ["trs", "matrix", "euler"])
@pytest.mark.parametrize("channel", ["translation", "rotation", "scale"])
def test_nan_is_refused_the_same_way_in_every_op_and_precision(tmp_path, channel, ops, precision):
    anim = Animation(tracks=[_with_nan(Track("/A", T), channel)])
    e = _save_refused(anim, tmp_path, "expected finite numbers, got nan", usd_ops=ops, precision=precision)
    assert e.track == "/A" and e.time == 1.0


@pytest.mark.parametrize("channel", ["translation", "rotation", "scale"])
def test_nan_in_a_joint_is_refused_naming_the_joint(tmp_path, channel):
    anim = Animation(tracks=[Track("/Anim", T, joint="Hip"), _with_nan(Track("/Anim", T, joint="Knee"), channel)])
    e = _save_refused(anim, tmp_path, "expected finite numbers, got nan")
    assert (e.track, e.channel, e.time) == ("/Anim[Knee]", channel, 1.0)


def test_every_written_value_reopens_finite(tmp_path):
    """The class: whatever the writer accepts, OpenUSD reads back finite and keybake reads back."""
    rng = np.random.default_rng(3)
    for k in range(20):
        mag = 10.0 ** rng.uniform(-30, 40)
        tr = rng.normal(size=(3, 3)) * mag
        anim = Animation(tracks=[Track("/A", T, translation=tr)])
        out = str(tmp_path / f"v{k}.usda")
        for precision in ("source", "double", "float"):
            try:
                keybake.save(anim, out, precision=precision)
            except KeybakeError as e:
                assert precision == "float" and mag > 1e38 and e.time is not None
                continue
            stage = Usd.Stage.Open(out)
            xf = UsdGeom.Xformable(stage.GetPrimAtPath("/A"))
            m = np.array([np.array(xf.GetLocalTransformation(t)) for t in T])
            assert np.isfinite(m).all()
            assert np.isfinite(read_usd(out).tracks[0].translation).all()
            os.remove(out)


from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

_SERIAL = __import__("itertools").count()
_MAGS = st.sampled_from([0.0, 1e-50, 1e-40, 3e-8, 1e-8, 1e-3, 1.0, 7.5, 6e4, 7e4, 1e20, 3.5e38, 1e39, 1e300])


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(tr=st.lists(_MAGS, min_size=3, max_size=3), sc=st.lists(_MAGS.filter(bool), min_size=3, max_size=3),
       signs=st.lists(st.sampled_from([1.0, -1.0]), min_size=6, max_size=6),
       precision=st.sampled_from(["source", "double", "float"]), ops=st.sampled_from(["trs", "matrix", "euler"]),
       sparse=st.booleans(), skel=st.booleans())
def test_random_values_and_precisions_are_refused_with_a_location_or_reopen_exactly(
        tmp_path, tr, sc, signs, precision, ops, sparse, skel):
    tr = np.array([[0, 0, 0], np.array(tr) * signs[:3]])
    sc = np.array([[1, 1, 1], np.array(sc) * signs[3:]])
    joint = "Hip" if skel else None
    anim = Animation(tracks=[Track("/A", [0.0, 1.0], translation=tr, scale=sc, joint=joint)])
    out = str(tmp_path / f"r{next(_SERIAL)}.usdc")  # a fresh name: OpenUSD caches open layers by path
    try:
        keybake.save(anim, out, precision=precision, usd_ops=ops, sparse=sparse)
    except KeybakeError as e:
        assert e.file == out and e.track == anim.tracks[0].label and e.time == 1.0 and e.channel
        assert not os.path.exists(out)
        return
    stage = Usd.Stage.Open(out)
    if skel:
        query = UsdSkel.Cache().GetAnimQuery(UsdSkel.Animation(stage.GetPrimAtPath("/A")))
        got_t, _, got_s = query.ComputeJointLocalTransformComponents(1.0)
        got_t, got_s = np.array(got_t[0]), np.array(got_s[0])
        rtol = (1e-7, 5e-4)  # float3 translations, half3 scales (normal halves: 11 bits)
    else:
        xf = UsdGeom.Xformable(stage.GetPrimAtPath("/A"))
        got_s = None
        if ops == "matrix":
            got_t = np.array(xf.GetLocalTransformation(1.0))[3, :3]
        else:
            by_kind = {op.GetOpName().split(":")[1]: op for op in xf.GetOrderedXformOps()}
            got_t = np.array(by_kind["translate"].Get(1.0)) if "translate" in by_kind else np.zeros(3)
            got_s = np.array(by_kind["scale"].Get(1.0)) if "scale" in by_kind else np.ones(3)
        rtol = (1e-7, 1e-7)  # float ops round to 6e-8 relative; double ones are exact
    assert np.isfinite(got_t).all()
    atol = 1e-12 if sparse else 0.0  # sparse: constant within 1e-12 (absolute below magnitude 1) is constant
    # a float translation below float32's smallest normal rounds towards 0 (1e-50 -> 0): an absolute error
    # under 1.2e-38, not a lost value (scales are refused there instead; see the scale tests)
    t_atol = max(atol, float(np.finfo(np.float32).tiny)) if skel or precision == "float" else atol
    np.testing.assert_allclose(got_t, tr[1], rtol=rtol[0], atol=t_atol)
    if got_s is not None:
        assert np.all(got_s != 0)
        np.testing.assert_allclose(got_s, sc[1], rtol=rtol[1], atol=atol)
