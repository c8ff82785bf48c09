"""The source's own evaluation (USD origins) and the fidelity check, with OpenUSD as the oracle.

Expected values come from ``pxr`` called here (``GetLocalTransformation``,
``UsdSkel.AnimQuery``, ``Attribute.Get``) and from scipy; keybake produces
only the values under test.
"""
from __future__ import annotations

import os
import pickle
import warnings

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from pxr import Usd, UsdGeom, UsdSkel
from scipy.spatial.transform import Rotation

import keybake
from keybake.errors import KeybakeError, KeybakeWarning
from keybake.fidelity import (FIDELITY_TOL, check_fidelity, measure_fidelity, parse_fidelity_tol, probe_times,
                              transform_deviation)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FID = os.path.join(ROOT, "fixtures", "usd", "fidelity")
USD = os.path.join(ROOT, "fixtures", "usd")

#: Fixtures whose every track has an origin, and where OpenUSD is asked directly.
ORIGIN_FIXTURES = [os.path.join(FID, n) for n in
                   ("spline.usda", "spin3.usda", "spin5.usda", "block.usda", "mirror.usda", "trs_double.usda")]
ORIGIN_FIXTURES += [os.path.join(USD, n) for n in ("trs.usda", "pivot.usda", "offset.usda", "nested.usda",
                                                   "euler.usda", "matrix.usda", "fps48.usda")]


def fid(name):
    return os.path.join(FID, name)


def quad_rate_times(stage):
    """4x the stage rate over its range (time codes)."""
    step = stage.GetTimeCodesPerSecond() / stage.GetFramesPerSecond() / 4.0
    start, end = stage.GetStartTimeCode(), stage.GetEndTimeCode()
    return start + step * np.arange(int(round((end - start) / step)) + 1)


def sheared(a):
    """(m,) True where the 3x3 parts (m, 3, 3) are not R·diag(s): AᵀA has off-diagonal terms."""
    g = np.swapaxes(a, 1, 2) @ a
    off = g - np.diagonal(g, axis1=1, axis2=2)[:, :, None] * np.eye(3)
    return np.abs(off).max(axis=(1, 2)) > 1e-9 * np.maximum(np.abs(g).max(axis=(1, 2)), 1e-300)


def compose(t, q_wxyz, s):
    """Column-vector T·R·S with scipy (independent of keybake.matrix)."""
    m = np.zeros((len(t), 4, 4))
    r = Rotation.from_quat(np.asarray(q_wxyz)[:, [1, 2, 3, 0]]).as_matrix()
    m[:, :3, :3] = r * np.asarray(s)[:, None, :]
    m[:, :3, 3] = t
    m[:, 3, 3] = 1.0
    return m


@pytest.mark.parametrize("path", ORIGIN_FIXTURES, ids=os.path.basename)
def test_xform_origin_equals_get_local_transformation_at_4x_rate(path):
    anim = keybake.load(path)
    stage = Usd.Stage.Open(path)
    times = quad_rate_times(stage)
    assert anim.tracks
    for track in anim.tracks:
        assert track.origin is not None
        xf = UsdGeom.Xformable(stage.GetPrimAtPath(track.name))
        expected = np.array([np.array(xf.GetLocalTransformation(Usd.TimeCode(x))).T for x in times])
        trs = ~sheared(expected[:, :3, :3])
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            t, q, s = track.origin.evaluate(times)
        shear_warnings = [w for w in caught if "shear dropped" in str(w.message)]
        assert len(shear_warnings) == (0 if trs.all() else 1)
        assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
        scale = max(1.0, np.abs(expected).max())
        assert trs.sum() >= len(times) // 3
        assert np.abs(compose(t, q, s) - expected)[trs].max() <= 1e-9 * scale, track.label


def test_skel_origin_equals_anim_query_at_4x_rate():
    path = os.path.join(USD, "skel.usda")
    anim = keybake.load(path)
    stage = Usd.Stage.Open(path)
    times = quad_rate_times(stage)
    joints = [t for t in anim.tracks if t.joint is not None]
    assert joints
    prim = stage.GetPrimAtPath(joints[0].name)
    query = UsdSkel.Cache().GetAnimQuery(prim)
    order = [str(j) for j in query.GetJointOrder()]
    for track in joints:
        t, q, s = track.origin.evaluate(times)
        j = order.index(track.joint)
        for i, x in enumerate(times):
            tr, rot, sc = query.ComputeJointLocalTransformComponents(Usd.TimeCode(x))
            g = rot[j]
            want = np.array([g.GetReal(), *g.GetImaginary()])
            want /= np.linalg.norm(want)
            assert np.allclose(t[i], np.array(tr[j]), atol=1e-6)
            assert abs(abs(np.dot(q[i], want)) - 1.0) < 1e-6
            assert np.allclose(s[i], np.array(sc[j]), atol=1e-6)


def test_origins_pickle_and_evaluate_alike():
    anim = keybake.load(fid("spline.usda"))
    track = anim.tracks[0]
    clone = pickle.loads(pickle.dumps(track.origin))
    times = np.linspace(0, 48, 17)
    for a, b in zip(track.origin.evaluate(times), clone.evaluate(times)):
        assert np.array_equal(a, b)


# --------------------------------------------------------------------------
# fidelity figures
# --------------------------------------------------------------------------

def _report(path, method, **kw):
    anim = keybake.load(path)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        report = check_fidelity(anim.tracks, method, **kw)
    return anim, report, [w.message for w in caught if isinstance(w.message, KeybakeWarning)]


def test_spin_between_two_equal_keys_is_reported_with_usd_angle():
    """animatedTop Step3: rotateZ 0 -> 1440 between two keys; slerp bakes a static top."""
    anim, report, caught = _report(fid("spin3.usda"), "slerp")
    (entry,) = report["tracks"]
    stage = Usd.Stage.Open(fid("spin3.usda"))
    angle = stage.GetPrimAtPath("/Top").GetAttribute("xformOp:rotateZ:spin").Get(entry["time"]) % 360.0
    assert entry["maxRotDeg"] == pytest.approx(min(angle, 360.0 - angle), abs=1e-2)  # time rounded to 1e-4
    assert entry["maxRotDeg"] > 150 and entry["exceeds"]
    (w,) = caught
    assert (w.track, w.time, w.param) == ("/Top", entry["time"], "method")
    assert w.file == fid("spin3.usda")
    assert "slerp departs from the source's own interpolation by" in w.what


def test_authored_single_op_spin_is_followed_by_euler():
    _, report, caught = _report(fid("spin3.usda"), "euler")
    assert report["tracks"][0]["maxRotDeg"] < 1e-3 and not caught


@pytest.mark.parametrize("method", ["slerp", "screw", "euler", "nlerp", "dlb"])
def test_several_rotate_ops_depart_under_every_interpolating_method(method):
    """animatedTop Step5: key matrices at 1 and 192 are equal; USD is 180 deg away at t=96.5."""
    _, report, caught = _report(fid("spin5.usda"), method)
    (entry,) = report["tracks"]
    stage = Usd.Stage.Open(fid("spin5.usda"))
    xf = UsdGeom.Xformable(stage.GetPrimAtPath("/Top"))
    mid = np.array(xf.GetLocalTransformation(96.5)).T[:3, :3]
    key = np.array(xf.GetLocalTransformation(1.0)).T[:3, :3]
    usd_angle = np.degrees(Rotation.from_matrix(mid @ key.T).magnitude())
    assert entry["maxRotDeg"] >= usd_angle - 1e-6 > 179
    assert len(caught) == 1


def test_double_trs_follows_usd_under_slerp_within_tolerance():
    """USD slerps orient and lerps translate/scale: slerp is the source's own interpolation."""
    _, report, caught = _report(fid("trs_double.usda"), "slerp")
    (entry,) = report["tracks"]
    assert entry["probes"] == 10 and not entry["exceeds"] and not caught
    assert entry["maxRotDeg"] < 1e-9 and entry["maxPos"] < 1e-12


def test_source_method_is_exact_and_not_probed():
    _, report, caught = _report(fid("spin5.usda"), "source")
    assert report["tracks"][0]["maxRotDeg"] == 0.0 and not caught


def test_json_tracks_have_no_origin_and_are_not_probed(tmp_path):
    anim = keybake.load(fid("spin3.usda"))
    out = tmp_path / "spin.json"
    keybake.save(anim, str(out))
    back = keybake.load(str(out))
    assert back.tracks[0].origin is None
    assert measure_fidelity(back.tracks, "slerp") == []


def test_probes_stay_inside_the_range():
    p = probe_times([0.0, 10.0, 20.0], start=5.0, end=12.0)
    assert p.size and p.min() >= 5.0 and p.max() <= 12.0
    full = probe_times([0.0, 10.0])
    assert {2.5, 5.0, 7.5} <= set(full.tolist())


def test_tolerance_parsing():
    assert parse_fidelity_tol("0.5,1e-3") == (0.5, 1e-3)
    assert parse_fidelity_tol(FIDELITY_TOL) == FIDELITY_TOL
    for bad in ("1", "a,b", "nan,1", "-1,0", "1,inf"):
        with pytest.raises(KeybakeError) as e:
            parse_fidelity_tol(bad)
        assert e.value.param == "fidelity_tol"


def test_loose_tolerance_silences_the_warning():
    _, report, caught = _report(fid("spin3.usda"), "slerp", tol=(180.0, 1.0))
    assert not caught and not report["tracks"][0]["exceeds"]


unit_quats = st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4).filter(
    lambda v: np.linalg.norm(v) > 0.1)


@settings(max_examples=200, deadline=None)
@given(q=unit_quats, mags=st.lists(st.floats(0.1, 10), min_size=3, max_size=3), axis=st.integers(0, 2),
       other=st.integers(0, 2))
def test_deviation_ignores_which_axis_carries_a_mirror(q, mags, axis, other):
    """R·diag(s) written with the mirror on another axis is the same transform: deviation 0."""
    q = np.array(q) / np.linalg.norm(q)
    s = np.array(mags)
    s[axis] *= -1
    # the same linear map with the mirror moved: flip two axes = a half turn about the third
    flip = np.ones(3)
    if other != axis:
        flip[[axis, other]] = -1
    third = ({0, 1, 2} - {axis, other}).pop() if other != axis else None
    r = Rotation.from_quat(q[[1, 2, 3, 0]])
    if third is not None:
        r = r * Rotation.from_rotvec(np.pi * np.eye(3)[third])
    q2 = r.as_quat()[[3, 0, 1, 2]]
    a = (np.zeros((1, 3)), q[None], s[None])
    b = (np.zeros((1, 3)), q2[None], (s * flip)[None])
    assert np.allclose(compose(*a), compose(*b), atol=1e-9)  # the premise, by scipy
    rot, pos, scale = transform_deviation(a, b)
    assert rot[0] < 1e-6 and pos[0] == 0 and scale[0] < 1e-12


def test_long_tracks_probe_a_bounded_set_including_the_largest_change():
    keys = np.arange(1001.0)
    change = np.zeros(1000)
    change[777] = 1.0  # the one interval where the keys move
    p = probe_times(keys, max_intervals=64, change=change)
    assert p.size <= 64 * 5
    assert np.any((p > 777) & (p < 778))
