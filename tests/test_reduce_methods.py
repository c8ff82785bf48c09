"""keybake.reduce with other methods: screw, a method registered at run time, a reference that differs.

Oracles: pytransform3d's ScLERP per key interval; a test-local eased slerp
evaluated with scipy ``Slerp``; 4×4 world matrices composed in the test.
"""
from __future__ import annotations

import numpy as np
import pytest
import pytransform3d.transformations as pt
from hypothesis import given, settings, strategies as st
from scipy.spatial.transform import Rotation, Slerp

import keybake
from keybake.methods import METHODS, Method
from keybake.methods.base import lerp_keys
from keybake.reduce import reduce_with_report
from keybake.quaternion import quat_slerp
from test_reduce_properties import _checked, _local_matrices, animations

SOME = settings(max_examples=15, deadline=None)
SHELL = np.concatenate([np.eye(3), -np.eye(3)])


def _screw_matrices(track, times):
    """(m, 4, 4) of a unit-scale track under ScLERP between its keys (pytransform3d), held outside."""
    t = np.clip(times, track.times[0], track.times[-1])
    dqs = [pt.dual_quaternion_from_pq(np.r_[p, q]) for p, q in zip(track.translation, track.rotation)]
    out = []
    for x in t:
        i = min(max(int(np.searchsorted(track.times, x, side="right")) - 1, 0), max(track.key_count - 2, 0))
        if track.key_count == 1:
            out.append(pt.transform_from_dual_quaternion(dqs[0]))
            continue
        u = (x - track.times[i]) / (track.times[i + 1] - track.times[i])
        a, b = dqs[i], dqs[i + 1]
        if np.dot(a[:4], b[:4]) < 0:
            b = -b
        out.append(pt.transform_from_dual_quaternion(pt.dual_quaternion_sclerp(a, b, u)))
    return np.array(out)


@SOME
@given(anim=animations(), tol=st.floats(1e-3, 0.5))
def test_screw_reduction_stays_within_the_tolerance_in_world_space(anim, tol):
    anim = anim.replace(tracks=[tr.with_keys(tr.times, tr.translation, tr.rotation, np.ones_like(tr.scale))
                                for tr in anim.tracks])  # ScLERP is rigid: unit scale
    rep = reduce_with_report(anim, tolerance=tol, shell=1.0, method="screw")
    times = _checked(anim)
    hom = np.concatenate([SHELL, np.ones((6, 1))], axis=1).T
    by_name = {}
    for a, b in zip(anim.tracks, rep.animation.tracks):
        wa, wb = _screw_matrices(a, times), _screw_matrices(b, times)
        if a.parent:
            pa, pb = by_name[a.parent]
            wa, wb = pa @ wa, pb @ wb
        by_name[a.name] = (wa, wb)
        err = np.linalg.norm((wa @ hom - wb @ hom)[:, :3], axis=1).max()
        assert err <= tol * (1 + 1e-6) + 1e-9, (a.name, err, tol)


class Eased(Method):
    """Slerp and lerp at the eased parameter u²(3 − 2u) (a method the library does not ship)."""

    name = "test-eased"
    summary = "slerp at smoothstep(u)"

    def evaluate(self, state, query, out_t, out_r, out_s, out_e=None):
        keys = state
        u = query.u * query.u * (3.0 - 2.0 * query.u)
        q = type(query)(query.i0, query.i1, u, query.first, query.last, query.t, query.track)
        out_t[...] = lerp_keys(keys.translation, q)
        out_s[...] = lerp_keys(keys.scale, q)
        out_r[...] = quat_slerp(keys.rotation[q.i0], keys.rotation[q.i1], u)

    def prepare(self, keys):
        return keys


@pytest.fixture
def eased():
    method = keybake.register_method(Eased())
    yield method
    METHODS.pop(method.name, None)


def _eased_pose_track(n=31):
    """Two poses joined by an eased slerp, sampled by scipy (independent of keybake)."""
    u = np.linspace(0, 1, n)
    e = u * u * (3 - 2 * u)
    rots = Slerp([0, 1], Rotation.from_rotvec([[0, 0, 0], [0.4, 1.0, -0.3]]))(e)
    return keybake.Track(name="/eased", times=np.arange(float(n)), translation=np.outer(e, [5.0, 0, -2]),
                         rotation=rots.as_quat()[:, [3, 0, 1, 2]])


def test_a_method_registered_at_run_time_is_used_for_the_search_and_the_check(eased):
    # a dense bake of an eased move, played by slerp between its samples (the reference)
    anim = keybake.Animation(tracks=[_eased_pose_track(121)])
    with_eased = reduce_with_report(anim, tolerance=1e-2, shell=1.0, method=eased.name, reference="slerp")
    with_slerp = reduce_with_report(anim, tolerance=1e-2, shell=1.0, method="slerp")
    assert with_eased.animation.tracks[0].key_count == 2
    assert with_slerp.animation.tracks[0].key_count > 4
    assert with_eased.method == eased.name and with_eased.max_error <= 1e-2


def test_reference_evaluation_can_differ_from_the_method():
    # the input played with slerp, the result played with step: the steps' error is measured against slerp
    anim = keybake.Animation(tracks=[_eased_pose_track(11)])
    tol = 0.5
    rep = reduce_with_report(anim, tolerance=tol, shell=1.0, method="step", reference="slerp")
    times = _checked(anim)
    hom = np.concatenate([SHELL, np.ones((6, 1))], axis=1).T
    wa = _local_matrices(anim.tracks[0], times, "slerp")
    wb = _local_matrices(rep.animation.tracks[0], times, "step")
    err = np.linalg.norm((wa @ hom - wb @ hom)[:, :3], axis=1).max()
    assert err <= tol and rep.max_error == pytest.approx(err, rel=1e-9)
    assert rep.reference == "slerp" and rep.method == "step"
    assert 2 < rep.animation.tracks[0].key_count < 11


def test_a_tolerance_no_key_set_can_meet_is_an_error_naming_track_and_time():
    anim = keybake.Animation(tracks=[_eased_pose_track(11)])
    with pytest.raises(keybake.KeybakeError) as e:
        keybake.reduce(anim, tolerance=1e-9, shell=1.0, method="step", reference="slerp")
    assert e.value.param == "tolerance" and e.value.track == "/eased" and e.value.time is not None


class CatmullRom(Method):
    """Uniform Catmull-Rom translation through the neighbouring keys (clamped at a track's ends), slerp rotation.

    Its segments depend on the keys around them, so the reduce search's
    two-key tests are only a guess and the re-evaluation must repair it.
    """

    name = "test-catmull-rom"
    summary = "Catmull-Rom translation, slerp rotation"
    continuity = 1

    def prepare(self, keys):
        return keys

    def evaluate(self, keys, query, out_t, out_r, out_s, out_e=None):
        out_t[...] = _catmull_rom(keys.translation, query.i0, query.i1, np.maximum(query.i0 - 1, query.first),
                                  np.minimum(query.i1 + 1, query.last), query.u)
        out_s[...] = lerp_keys(keys.scale, query)
        out_r[...] = quat_slerp(keys.rotation[query.i0], keys.rotation[query.i1], query.u)


def _catmull_rom(p, i0, i1, im, ip, u):
    u = np.asarray(u, dtype=np.float64)[:, None]
    p0, p1, p2, p3 = p[im], p[i0], p[i1], p[ip]
    return 0.5 * ((2 * p1) + (-p0 + p2) * u + (2 * p0 - 5 * p1 + 4 * p2 - p3) * u ** 2 + (-p0 + 3 * p1 - 3 * p2 + p3) * u ** 3)


def _catmull_rom_track(track, times):
    """The same curve evaluated directly from a track's keys (no keybake plumbing), held outside its keys."""
    t = np.clip(times, track.times[0], track.times[-1])
    n = track.key_count
    if n == 1:
        return np.repeat(track.translation, len(t), axis=0)
    i0 = np.clip(np.searchsorted(track.times, t, side="right") - 1, 0, n - 2)
    u = (t - track.times[i0]) / (track.times[i0 + 1] - track.times[i0])
    return _catmull_rom(track.translation, i0, i0 + 1, np.maximum(i0 - 1, 0), np.minimum(i0 + 2, n - 1), u)


@pytest.fixture(scope="module")
def catmull_rom():
    method = keybake.register_method(CatmullRom())  # registered once for the module, removed after
    yield method
    METHODS.pop(method.name, None)


@settings(max_examples=25, deadline=None)
@given(n=st.integers(3, 60), freq=st.floats(0.2, 3.0), tol=st.floats(1e-3, 0.3))
def test_a_method_that_reads_neighbouring_keys_is_repaired_to_the_bound(catmull_rom, n, freq, tol):
    times = np.arange(float(n))
    x = times / n
    track = keybake.Track(name="/cr", times=times,
                          translation=np.c_[np.sin(2 * np.pi * freq * x), x ** 2, np.cos(3 * x)] * 10)
    anim = keybake.Animation(tracks=[track])
    rep = reduce_with_report(anim, tolerance=tol, shell=1.0, method=catmull_rom.name)
    check = _checked(anim)
    # translation only (rotation and scale are constant): every shell point moves by the translation error
    err = np.linalg.norm(_catmull_rom_track(track, check) - _catmull_rom_track(rep.animation.tracks[0], check), axis=1)
    assert err.max() <= tol * (1 + 1e-9)
    assert rep.max_error == pytest.approx(err.max(), rel=1e-6, abs=1e-12)


def test_the_unreachable_tolerance_message_names_the_method_parameter_as_the_caller_spells_it():
    anim = keybake.Animation(tracks=[_eased_pose_track(11)])
    with pytest.raises(keybake.KeybakeError) as e:
        keybake.reduce(anim, tolerance=1e-9, shell=1.0, method="step", reference="slerp")
    assert "method step differs" in e.value.what
    assert "--method step differs" in e.value.render({"method": "--method", "tolerance": "--tolerance"}.get)
