"""``diff`` compares what moves (issue 9 item 4) and its gates can fail (issue 10 item 5).

Oracles: scipy Rotation for angles, hand-computed positions; the JSON is parsed by a
strict parser (Infinity/NaN rejected)."""
from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import assume, given, settings
from scipy.spatial.transform import Rotation

import keybake
from keybake.compare import DIFF_DEFAULTS, check_tolerances, diff_animations, diff_times
from keybake.report import inspect_animation

from errorcases import assert_one_error, run_cli
from helpers import doc_from_arrays, make_anim, oracle_evaluate, tracks_strategy

SPIN_DEG = np.array([0.0, 90.0, 180.0, 270.0, 360.0])
SPIN_TIMES = np.array([0.0, 6.0, 12.0, 18.0, 24.0])


def _spin():
    """A 0 -> 360° spin about z in 90° keys."""
    q = Rotation.from_euler("z", SPIN_DEG[:, None], degrees=True).as_quat(scalar_first=True)
    return dict(name="/Top", times=SPIN_TIMES, rotation=q)


def _static_bake():
    """What a bake at --step 24 of the spin holds: identity at 0 and 24."""
    return dict(name="/Top", times=np.array([0.0, 24.0]), rotation=np.array([[1.0, 0, 0, 0], [1.0, 0, 0, 0]]))


def _strict_json(text):
    def refuse(token):
        raise AssertionError(f"non-strict JSON token {token}")
    return json.loads(text, parse_constant=refuse)


# -- what is compared -----------------------------------------------------------------------

def test_compared_times_are_the_union_of_key_times_plus_midpoints():
    got = diff_times([0.0, 10.0], [0.0, 4.0, 10.0, 12.0])
    np.testing.assert_array_equal(got, [0, 2, 4, 7, 10, 11, 12])


@pytest.mark.parametrize("spin_is_a", [True, False])
def test_a_static_bake_of_a_spinning_source_is_different_whichever_side_is_a(spin_is_a):
    spin, bake = make_anim(_spin()), make_anim(_static_bake())
    a, b = (spin, bake) if spin_is_a else (bake, spin)
    (d,) = diff_animations(a, b)
    # scipy: the spin at t=12 is Rz(180°), the bake the identity
    expected = np.degrees(Rotation.from_euler("z", 180, degrees=True).magnitude())
    assert d.rot_deg == pytest.approx(expected, abs=1e-9)
    assert d.worst_time["rot_deg"] == 12.0
    assert d.different
    (f,) = d.failures
    assert (f.measure, f.param, f.tolerance, f.time) == ("rot_deg", "rot_tol", DIFF_DEFAULTS["rot_tol"], 12.0)
    assert f.excess == pytest.approx(expected - DIFF_DEFAULTS["rot_tol"], abs=1e-9)


@pytest.mark.parametrize("order", [("spin.json", "bake.json"), ("bake.json", "spin.json")])
def test_cli_diff_of_a_static_bake_exits_1_both_ways(tmp_path, order):
    (tmp_path / "spin.json").write_text(json.dumps(doc_from_arrays(_spin())))
    (tmp_path / "bake.json").write_text(json.dumps(doc_from_arrays(_static_bake())))
    r = run_cli(["diff", *order, "--json"], cwd=str(tmp_path))
    assert r.code == 1, r.stderr
    rep = _strict_json(r.stdout)
    assert rep["different"] is True
    assert rep["tracks"][0]["rotDeg"] == pytest.approx(180.0, abs=1e-9)
    assert rep["tracks"][0]["failed"][0]["time"] == 12.0


def test_midpoints_catch_motion_between_both_files_keys():
    # A goes straight from x=0 to x=10; B bulges to y=3 at t=5 (hand-computed: 3 at t=5)
    a = make_anim(dict(name="/P", times=np.array([0.0, 10.0]), translation=np.array([[0.0, 0, 0], [10, 0, 0]])))
    b = make_anim(dict(name="/P", times=np.array([0.0, 5.0, 10.0]),
                       translation=np.array([[0.0, 0, 0], [5, 3, 0], [10, 0, 0]])))
    for x, y in ((a, b), (b, a)):
        (d,) = diff_animations(x, y)
        assert d.pos == pytest.approx(3.0, abs=1e-12)
        assert d.worst_time["pos"] == 5.0
        assert d.samples == 5  # 0, 2.5, 5, 7.5, 10
        assert d.rot_deg == 0.0 and d.scale == 0.0


def test_each_measure_reports_its_own_worst_time():
    times = np.array([0.0, 10.0, 20.0])
    a = make_anim(dict(name="/P", times=times, translation=np.zeros((3, 3)), scale=np.ones((3, 3))))
    q = Rotation.from_euler("x", [[0.0], [0.0], [30.0]], degrees=True).as_quat(scalar_first=True)
    b = make_anim(dict(name="/P", times=times, rotation=q, translation=np.array([[0, 0, 0], [0, 0, 2.0], [0, 0, 0]]),
                       scale=np.array([[1.0, 1, 1], [1, 1, 1], [1, 1, 1.5]])))
    (d,) = diff_animations(a, b, rot_tol=40.0)
    assert d.worst_time == {"rot_deg": 20.0, "pos": 10.0, "scale": 20.0}
    assert d.rot_deg == pytest.approx(30.0, abs=1e-9) and d.pos == pytest.approx(2.0) and d.scale == pytest.approx(0.5)
    assert [f.measure for f in d.failures] == ["pos", "scale"]  # rotation within its 40° tolerance


# -- missing tracks and strict JSON ---------------------------------------------------------

def test_a_missing_track_has_no_numbers_and_strict_json(tmp_path):
    a = doc_from_arrays(_spin(), dict(name="/OnlyA", times=np.array([0.0, 1.0])))
    b = doc_from_arrays(_spin(), dict(name="/OnlyB", times=np.array([0.0, 1.0])))
    (tmp_path / "a.json").write_text(json.dumps(a))
    (tmp_path / "b.json").write_text(json.dumps(b))
    r = run_cli(["diff", "a.json", "b.json", "--json"], cwd=str(tmp_path))
    assert r.code == 1
    text = r.stdout.decode()
    assert "Infinity" not in text and "NaN" not in text and "1.797" not in text
    rep = _strict_json(text)
    by_name = {t["name"]: t for t in rep["tracks"]}
    for name, side in (("/OnlyA", "only in A"), ("/OnlyB", "only in B")):
        t = by_name[name]
        assert t["missing"] == side and t["different"] is True
        assert t["rotDeg"] is None and t["pos"] is None and t["scale"] is None
    assert by_name["/Top"]["missing"] is None and by_name["/Top"]["different"] is False


def test_diff_json_shares_inspects_field_names_for_the_same_concepts():
    anim = make_anim(dict(name="/World/Arm", times=np.array([2.0, 8.0])))
    (d,) = diff_animations(anim, anim)
    got = d.as_dict()
    inspected = inspect_animation(anim)["tracks"][0]
    for key in ("name", "joint", "start", "end"):
        assert got[key] == inspected[key], key
    assert got["keysA"] == got["keysB"] == inspected["keys"]


# -- tolerances are checked -----------------------------------------------------------------

@pytest.mark.parametrize("param", ["rot_tol", "pos_tol", "scale_tol", "dist_tol"])
@pytest.mark.parametrize("value", [float("nan"), float("inf"), -1.0, -1e-300])
def test_bad_tolerances_are_refused_with_their_parameter_name(param, value):
    anim = make_anim(_spin())
    with pytest.raises(keybake.KeybakeError) as e:
        diff_animations(anim, anim, **{param: value})
    assert e.value.param == param
    assert "expected a finite number >= 0" in e.value.what


@pytest.mark.parametrize("value", [0.0, -2.0, float("nan"), float("inf")])
def test_the_shell_radius_must_be_positive_and_finite(value):
    anim = make_anim(_spin())
    with pytest.raises(keybake.KeybakeError) as e:
        diff_animations(anim, anim, shell=value)
    assert e.value.param == "shell"


def test_zero_tolerances_are_fine_and_exact_copies_pass_them():
    anim = make_anim(_spin())
    assert check_tolerances(rot_tol=0, pos_tol=0.0) == {"rot_tol": 0.0, "pos_tol": 0.0}
    assert not any(d.different for d in diff_animations(anim, anim, rot_tol=0, pos_tol=0, scale_tol=0))


@pytest.mark.parametrize("flag", ["--rot-tol", "--pos-tol", "--scale-tol", "--dist-tol"])
@pytest.mark.parametrize("value", ["nan", "-1"])
def test_cli_refuses_nan_and_negative_tolerances_with_exit_2(tmp_path, flag, value):
    (tmp_path / "spin.json").write_text(json.dumps(doc_from_arrays(_spin())))
    moved = _spin()
    moved["translation"] = np.array([[173.0, 0, 0]] * 5)  # a 173-unit move
    (tmp_path / "moved.json").write_text(json.dumps(doc_from_arrays(moved)))
    r = run_cli(["diff", "spin.json", "moved.json", f"{flag}={value}"], cwd=str(tmp_path))
    line = assert_one_error(r, "expected a finite number >= 0")
    assert flag[2:] in line.replace("_", "-")  # the CLI names the tolerance (its flag or parameter)
    assert r.stdout == b""


def test_cli_refuses_a_zero_shell(tmp_path):
    (tmp_path / "spin.json").write_text(json.dumps(doc_from_arrays(_spin())))
    r = run_cli(["diff", "spin.json", "spin.json", "--shell", "0"], cwd=str(tmp_path))
    line = assert_one_error(r, "expected a finite distance > 0")
    assert "shell" in line


def test_exceeds_checks_the_tolerances_it_is_given():
    (d,) = diff_animations(make_anim(_spin()), make_anim(_static_bake()))
    assert d.exceeds(1e-3, 1e-5, 1e-5, 1e-5)
    assert not d.exceeds(181.0, 1e-5, 1e-5, 1e-5)
    with pytest.raises(keybake.KeybakeError):
        d.exceeds(float("nan"), 1e-5, 1e-5, 1e-5)


# -- property: diff's worst values are the oracle's over the compared times ------------------


def _no_half_turns(d):
    q = d["rotation"]
    return np.abs(np.sum(q[1:] * q[:-1], axis=1)).min() > 1e-6  # a half turn's slerp direction is ambiguous


@settings(max_examples=60, deadline=None)
@given(tracks_strategy(), tracks_strategy())
def test_diff_worst_values_equal_an_independent_evaluation_at_the_union_and_midpoints(da, db):
    assume(_no_half_turns(da) and _no_half_turns(db))
    a, b = make_anim(dict(da, name="/T")), make_anim(dict(db, name="/T"))
    (d,) = diff_animations(a, b, rot_tol=1e9, pos_tol=1e9, scale_tol=1e9)
    keys = np.union1d(da["times"], db["times"])
    times = np.union1d(keys, (keys[:-1] + keys[1:]) / 2)  # restated here, not read from keybake
    ta, ra, sa = oracle_evaluate(da, times)
    tb, rb, sb = oracle_evaluate(db, times)
    rot = np.degrees((Rotation.from_quat(ra, scalar_first=True).inv() * Rotation.from_quat(rb, scalar_first=True))
                     .magnitude())
    pos = np.linalg.norm(ta - tb, axis=1)
    scl = np.abs(sa - sb).max(axis=1)
    assert d.samples == len(times)
    assert d.rot_deg == pytest.approx(rot.max(), abs=1e-6)
    assert d.pos == pytest.approx(pos.max(), abs=1e-9)
    assert d.scale == pytest.approx(scl.max(), abs=1e-12)
    assert not d.failures
    # swapping A and B changes nothing
    (e,) = diff_animations(b, a, rot_tol=1e9, pos_tol=1e9, scale_tol=1e9)
    assert (e.rot_deg, e.pos, e.scale) == pytest.approx((d.rot_deg, d.pos, d.scale), abs=1e-9)
