"""keybake.reduce keeps its world-space bound (issue 12), checked by an independent oracle.

The oracle evaluates both animations itself — scipy ``Slerp`` for the
rotation, ``np.interp`` for translation and scale, the key at or before the
time for step — builds 4×4 ``T·R·S`` matrices with scipy ``Rotation``,
composes them through the ``parent`` names, and measures the six points ±R
on each local axis.  It checks every key time of the input plus the midpoint
between consecutive ones.
"""
from __future__ import annotations

import numpy as np
import pytest
import pytransform3d.transformations as pt
from hypothesis import given, settings, strategies as st
from scipy.spatial.transform import Rotation, Slerp

import keybake
from keybake.reduce import reduce_with_report

FEW = settings(max_examples=80, deadline=None)


def _wxyz_to_scipy(q):
    return Rotation.from_quat(np.asarray(q)[:, [1, 2, 3, 0]])


def _local_matrices(track, times, method):
    """(m, 4, 4) local matrices of ``track`` at ``times`` (held outside its keys)."""
    t = np.clip(times, track.times[0], track.times[-1])
    m = np.zeros((len(t), 4, 4))
    m[:, 3, 3] = 1.0
    if track.key_count == 1 or method == "step":
        i = np.clip(np.searchsorted(track.times, t, side="right") - 1, 0, track.key_count - 1)
        rot = _wxyz_to_scipy(track.rotation[i])
        tr, sc = track.translation[i], track.scale[i]
    else:
        rot = Slerp(track.times, _wxyz_to_scipy(track.rotation))(t)
        tr = np.stack([np.interp(t, track.times, track.translation[:, k]) for k in range(3)], axis=1)
        sc = np.stack([np.interp(t, track.times, track.scale[:, k]) for k in range(3)], axis=1)
    m[:, :3, :3] = rot.as_matrix() * sc[:, None, :]
    m[:, :3, 3] = tr
    return m


def _world_matrices(anim, times, method, world=True):
    by_name = {tr.name: tr for tr in anim.tracks}
    out = {}

    def get(tr):
        if tr.name not in out:
            local = _local_matrices(tr, times, method)
            parent = by_name.get(tr.parent) if world and tr.parent else None
            out[tr.name] = local if parent is None else get(parent) @ local
        return out[tr.name]

    for tr in anim.tracks:
        get(tr)
    return out


def _checked(anim):
    t = np.unique(np.concatenate([tr.times for tr in anim.tracks]))
    return np.union1d(t, 0.5 * (t[1:] + t[:-1]))


def oracle_errors(a, b, shell, method, world=True):
    """Per track name, the largest displacement of the ±shell axis points between a and b."""
    times = _checked(a)
    wa, wb = _world_matrices(a, times, method, world), _world_matrices(b, times, method, world)
    pts = np.concatenate([np.eye(3), -np.eye(3)]) * shell
    hom = np.concatenate([pts, np.ones((6, 1))], axis=1).T  # (4, 6)
    return {name: float(np.linalg.norm((wa[name] @ hom - wb[name] @ hom)[:, :3], axis=1).max()) for name in wa}


def _motion(draw_values, n, times):
    """A smooth random motion: sums of two sinusoids per channel, a rotation about a drifting axis."""
    amp, freq, phase, spin, axis, scale_amp = draw_values
    x = (times - times[0]) / max(times[-1] - times[0], 1e-9)
    tr = amp[None, :] * np.sin(2 * np.pi * freq[None, :] * x[:, None] + phase[None, :])
    axes = axis[None, :] + 0.5 * np.sin(3 * x)[:, None]
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    rot = Rotation.from_rotvec(axes * (spin * np.sin(2 * np.pi * x))[:, None]).as_quat()[:, [3, 0, 1, 2]]
    sc = 1.0 + scale_amp * np.sin(2 * np.pi * x)[:, None] * np.ones(3)
    return tr, rot, sc


vec3 = st.tuples(*[st.floats(-3, 3)] * 3).map(np.array)


@st.composite
def animations(draw, shared_times=True):
    n = draw(st.integers(1, 5))
    if draw(st.booleans()):  # a bake: evenly spaced keys
        base = np.arange(draw(st.integers(2, 80))) * draw(st.sampled_from([0.5, 1.0, 2.0]))
    else:
        base = np.unique(np.round(np.array(draw(st.lists(st.floats(0, 40), min_size=2, max_size=30))), 3))
    if base.size < 2:
        base = np.array([0.0, 1.0])
    tracks = []
    for j in range(n):
        times = base
        if not shared_times:
            pick = draw(st.lists(st.booleans(), min_size=base.size, max_size=base.size))
            times = base[np.array(pick, bool)] if sum(pick) >= 2 else base[[0, -1]]
        values = (draw(vec3), draw(vec3).clip(0, 2) + 0.1, draw(vec3), draw(st.floats(0, 2.5)),
                  draw(vec3) + np.array([0.01, 0, 0]), draw(st.sampled_from([0.0, 0.0, 0.3])))
        tr, rot, sc = _motion(values, times.size, times)
        parent = draw(st.integers(-1, j - 1)) if j else -1
        tracks.append(keybake.Track(name=f"/t{j}", times=times, translation=tr, rotation=rot, scale=sc,
                                    parent=f"/t{parent}" if parent >= 0 else None))
    return keybake.Animation(tracks=tracks)


@pytest.mark.parametrize("method", ["slerp", "step"])
@FEW
@given(anim=animations(), tol=st.floats(1e-4, 0.5), shell=st.floats(0.05, 5))
def test_world_error_stays_within_the_tolerance(method, anim, tol, shell):
    rep = reduce_with_report(anim, tolerance=tol, shell=shell, method=method)
    errors = oracle_errors(anim, rep.animation, shell, method)
    for row in rep.tracks:
        name = row.label
        assert errors[name] <= tol * (1 + 1e-9) + 1e-12, (name, errors[name], tol)
        # the reported figure is the measured one
        assert row.max_error == pytest.approx(errors[name], rel=1e-6, abs=1e-9)
        assert row.keys_out <= row.keys_in
    for a, b in zip(anim.tracks, rep.animation.tracks):
        assert set(b.times) <= set(a.times) and b.times[0] == a.times[0]


@FEW
@given(anim=animations(shared_times=False), tol=st.floats(1e-3, 0.5))
def test_world_error_bound_with_tracks_keyed_at_different_times(anim, tol):
    rep = reduce_with_report(anim, tolerance=tol, shell=1.0, method="slerp")
    errors = oracle_errors(anim, rep.animation, 1.0, "slerp")
    assert max(errors.values()) <= tol * (1 + 1e-9) + 1e-12


@FEW
@given(anim=animations(), tol=st.floats(1e-3, 0.5))
def test_local_space_bounds_each_track_in_its_parents_frame(anim, tol):
    rep = reduce_with_report(anim, tolerance=tol, shell=1.0, space="local")
    errors = oracle_errors(anim, rep.animation, 1.0, "slerp", world=False)
    assert max(errors.values()) <= tol * (1 + 1e-9) + 1e-12


def test_world_space_accounts_for_a_parents_lever_where_local_space_does_not():
    # a root turning slightly (the reduction's error grows with distance) carrying a child 100 units away
    times = np.arange(61.0)
    angle = 0.02 * np.sin(times / 9.0)
    rot = Rotation.from_rotvec(np.outer(angle, [0, 0, 1])).as_quat()[:, [3, 0, 1, 2]]
    root = keybake.Track(name="/root", times=times, rotation=rot)
    child = keybake.Track(name="/root/arm", times=times, translation=np.array([100.0, 0, 0]), parent="/root")
    anim = keybake.Animation(tracks=[root, child])
    tol = 1e-3
    local = keybake.reduce(anim, tolerance=tol, shell=1.0, space="local")
    world = keybake.reduce(anim, tolerance=tol, shell=1.0, space="world")
    assert oracle_errors(anim, local, 1.0, "slerp")["/root/arm"] > tol  # local space misses the lever
    assert oracle_errors(anim, world, 1.0, "slerp")["/root/arm"] <= tol
    assert world.track("/root").key_count > local.track("/root").key_count


@pytest.mark.parametrize("method", ["slerp", "screw", "step"])
def test_a_constant_track_keeps_one_key(method):
    q = Rotation.from_rotvec([0.3, -0.2, 0.9]).as_quat()[[3, 0, 1, 2]]
    tr = keybake.Track(name="/c", times=np.arange(50.0), translation=[1.0, 2.0, 3.0], rotation=q, scale=[2.0, 2, 2])
    out = keybake.reduce(keybake.Animation(tracks=[tr]), tolerance=1e-9, shell=1.0, method=method)
    assert out.tracks[0].key_count == 1
    np.testing.assert_array_equal(out.tracks[0].translation[0], [1.0, 2.0, 3.0])


@pytest.mark.parametrize("method", ["slerp", "screw"])
def test_a_linear_slide_keeps_two_keys(method):
    times = np.arange(0.0, 100.0, 1.0)
    tr = keybake.Track(name="/slide", times=times, translation=np.outer(times, [0.5, -1.0, 2.0]))
    out = keybake.reduce(keybake.Animation(tracks=[tr]), tolerance=1e-9, shell=1.0, method=method)
    assert out.tracks[0].key_count == 2
    np.testing.assert_array_equal(out.tracks[0].times, [0.0, 99.0])


def _sampled_sclerp(n=41):
    """A screw motion between two poses sampled by pytransform3d's ScLERP (independent of keybake)."""
    rot0 = Rotation.from_rotvec([0, 0, 0]).as_quat()[[3, 0, 1, 2]]
    rot1 = Rotation.from_rotvec([0.3, 1.2, 0.4]).as_quat()[[3, 0, 1, 2]]
    dq0 = pt.dual_quaternion_from_pq(np.r_[0.0, 0, 0, rot0])
    dq1 = pt.dual_quaternion_from_pq(np.r_[4.0, -2, 3, rot1])
    pqs = np.array([pt.pq_from_dual_quaternion(pt.dual_quaternion_sclerp(dq0, dq1, u)) for u in np.linspace(0, 1, n)])
    return keybake.Track(name="/screw", times=np.arange(float(n)), translation=pqs[:, :3], rotation=pqs[:, 3:])


def test_a_sampled_sclerp_keeps_two_keys_with_screw_and_more_with_slerp():
    anim = keybake.Animation(tracks=[_sampled_sclerp()])
    screw = reduce_with_report(anim, tolerance=1e-6, shell=1.0, method="screw")
    slerp = reduce_with_report(anim, tolerance=1e-6, shell=1.0, method="slerp")
    assert screw.animation.tracks[0].key_count == 2
    assert slerp.animation.tracks[0].key_count > 2
    assert slerp.max_error <= 1e-6 and screw.max_error <= 1e-6


def test_the_report_counts_keys_and_names_tracks():
    anim = keybake.Animation(tracks=[_sampled_sclerp()])
    rep = reduce_with_report(anim, tolerance=1e-3, shell=1.0, method="screw")
    d = rep.as_dict()
    assert d["keysIn"] == 41 and d["keysOut"] == 2
    assert d["tracks"][0]["label"] == "/screw" and d["tracks"][0]["keysOut"] == 2
    assert d["method"] == "screw" and d["space"] == "world" and d["checkedTimes"] == 81


@pytest.mark.parametrize("kwargs, param", [
    (dict(tolerance=-1.0), "tolerance"), (dict(tolerance=float("nan")), "tolerance"),
    (dict(shell=0.0), "shell"), (dict(space="global"), "space"), (dict(method="nope"), "method"),
])
def test_bad_parameters_name_the_parameter(kwargs, param):
    anim = keybake.Animation(tracks=[_sampled_sclerp(5)])
    with pytest.raises(keybake.KeybakeError) as e:
        keybake.reduce(anim, **kwargs)
    assert e.value.param == param


def test_default_shell_and_tolerance_follow_meters_per_unit():
    from keybake.reduce import default_shell, default_tolerance

    assert default_shell(keybake.Animation()) == pytest.approx(3.0)  # 3 cm at 0.01 m per unit
    assert default_tolerance(keybake.Animation()) == pytest.approx(0.01)
    metres = keybake.Animation(metadata={"metersPerUnit": 1.0})
    assert default_shell(metres) == pytest.approx(0.03) and default_tolerance(metres) == pytest.approx(1e-4)


def test_a_parent_cycle_is_an_error():
    a = keybake.Track(name="/a", times=[0.0, 1.0], parent="/b")
    b = keybake.Track(name="/b", times=[0.0, 1.0], parent="/a")
    with pytest.raises(keybake.KeybakeError, match="cycle"):
        keybake.reduce(keybake.Animation(tracks=[a, b]), tolerance=0.1, shell=1.0)


def test_joints_of_one_skel_animation_share_their_key_times():
    times = np.arange(40.0)
    bend = Rotation.from_rotvec(np.outer(0.5 * np.sin(times / 8.0), [0, 0, 1])).as_quat()[:, [3, 0, 1, 2]]
    tracks = [keybake.Track(name="/Anim", joint="hips", times=times, rotation=bend),
              keybake.Track(name="/Anim", joint="hips/knee", times=times, translation=[0, -40.0, 0],
                            rotation=bend[::-1].copy()),
              keybake.Track(name="/Anim", joint="hips/knee/foot", times=times, translation=[0, -40.0, 0])]
    anim = keybake.Animation(tracks=tracks)
    rep = reduce_with_report(anim, tolerance=0.5, shell=1.0)
    out = rep.animation.tracks
    assert out[0].key_count < 40
    np.testing.assert_array_equal(out[0].times, out[1].times)
    np.testing.assert_array_equal(out[0].times, out[2].times)
    # joints take their parents from the joint path: the oracle composes the same chain by name
    named = [tr.with_keys(tr.times, tr.translation, tr.rotation, tr.scale) for tr in anim.tracks]
    chain = keybake.Animation(tracks=[
        keybake.Track(name=t.joint, times=t.times, translation=t.translation, rotation=t.rotation,
                      parent=t.joint.rsplit("/", 1)[0] if "/" in t.joint else None) for t in named])
    result = keybake.Animation(tracks=[
        keybake.Track(name=t.joint, times=t.times, translation=t.translation, rotation=t.rotation,
                      parent=t.joint.rsplit("/", 1)[0] if "/" in t.joint else None) for t in out])
    assert max(oracle_errors(chain, result, 1.0, "slerp").values()) <= 0.5
