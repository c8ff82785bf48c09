"""``cubic`` against scipy: RotationSpline (rotation, angular rate and
acceleration) and CubicSpline(bc_type="not-a-knot") (translation, scale)."""
from __future__ import annotations

import types

import numpy as np
from hypothesis import assume, given, settings
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline, Slerp

from helpers import make_track, tracks_strategy
from splinehelpers import derivative, sample

TOL = 1e-9


def _track(times, rotation, rng, name):
    n = len(times)
    return make_track(dict(times=np.asarray(times, float), rotation=rotation,
                           translation=rng.normal(size=(n, 3)) * 4, scale=rng.uniform(0.2, 3, (n, 3))), name)


def _random_quats(n, seed):
    q = Rotation.random(n, random_state=seed).as_quat(scalar_first=True)
    q[1::2] *= -1.0  # sign-flipped keys: the same rotations, opposite hemispheres
    return q


def _turns_170(n, seed):
    """Keys 170° apart about random axes (the largest steps a key-to-key spline sees)."""
    rng = np.random.default_rng(seed)
    axes = rng.normal(size=(n - 1, 3))
    steps = Rotation.from_rotvec(axes / np.linalg.norm(axes, axis=1, keepdims=True) * np.radians(170))
    rots = [Rotation.identity()]
    for s in steps:
        rots.append(rots[-1] * s)
    return Rotation.concatenate(rots).as_quat(scalar_first=True)


def _uneven(n, rng):
    return np.concatenate([[0.0], np.cumsum(rng.uniform(0.2, 9.0, n - 1))]) - 3.0


def _cases():
    rng = np.random.default_rng(11)
    tracks = []
    for i, n in enumerate((2, 3, 4, 5, 8, 23)):
        tracks.append(_track(_uneven(n, rng), _random_quats(n, i), rng, f"/rand{n}"))
    for n in (2, 3, 6):
        tracks.append(_track(_uneven(n, rng), _turns_170(n, n), rng, f"/turn170_{n}"))
    return tracks


def _samples(track):
    t = track.times
    return np.union1d(np.linspace(t[0], t[-1], 400), t)


def _check_against_scipy(tracks):
    for tr in tracks:
        ts = _samples(tr)
        t, r, s = sample("cubic", [tr], ts)
        ref = RotationSpline(tr.times, Rotation.from_quat(tr.rotation, scalar_first=True))(ts)
        angle = (Rotation.from_quat(r[0], scalar_first=True) * ref.inv()).magnitude()
        assert angle.max() <= TOL, f"{tr.name}: rotation differs from RotationSpline by {angle.max():.3g} rad"
        for got, keys, name in ((t[0], tr.translation, "translation"), (s[0], tr.scale, "scale")):
            exp = CubicSpline(tr.times, keys, bc_type="not-a-knot")(ts)
            assert np.abs(got - exp).max() <= TOL * max(1.0, np.abs(exp).max()), f"{tr.name}: {name}"


def test_cubic_equals_scipy_on_uneven_times_sign_flips_and_170_degree_steps():
    _check_against_scipy(_cases())


def test_cubic_all_tracks_together_equals_each_alone():
    """The batched (ragged) solve gives every track what a solve of that track alone gives."""
    tracks = _cases()
    ts = np.linspace(-3, 60, 777)
    together = sample("cubic", tracks, ts)
    for j, tr in enumerate(tracks):
        alone = sample("cubic", [tr], ts)
        for a, b in zip(together, alone):
            np.testing.assert_allclose(a[j], b[0], rtol=0, atol=1e-12)


def test_cubic_derivatives_equal_scipy_in_the_parent_frame():
    """scipy reports body-frame rates; keybake's parent-frame ones are R(t) times them."""
    for tr in _cases():
        ts = _samples(tr)
        spline = RotationSpline(tr.times, Rotation.from_quat(tr.rotation, scalar_first=True))
        frame = spline(ts)
        for order in (1, 2):
            lin, ang = derivative("cubic", [tr], ts, order)
            exp_ang = frame.apply(spline(ts, order))
            exp_lin = CubicSpline(tr.times, tr.translation, bc_type="not-a-knot")(ts, order)
            assert np.abs(ang[0] - exp_ang).max() <= TOL * max(1.0, np.abs(exp_ang).max()), f"{tr.name} {order}"
            assert np.abs(lin[0] - exp_lin).max() <= TOL * max(1.0, np.abs(exp_lin).max()), f"{tr.name} {order}"


def test_cubic_two_keys_is_slerp_and_linear():
    rng = np.random.default_rng(2)
    tr = _track([1.0, 7.5], _random_quats(2, 5), rng, "/two")
    ts = np.linspace(1, 7.5, 101)
    t, r, s = sample("cubic", [tr], ts)
    ref = Slerp(tr.times, Rotation.from_quat(tr.rotation, scalar_first=True))(ts)
    assert (Rotation.from_quat(r[0], scalar_first=True) * ref.inv()).magnitude().max() <= 1e-12
    u = ((ts - 1) / 6.5)[:, None]
    np.testing.assert_allclose(t[0], (1 - u) * tr.translation[0] + u * tr.translation[1], atol=1e-12)


def test_cubic_single_key_is_constant():
    tr = make_track(dict(times=np.array([4.0]), rotation=np.array([[0.5, 0.5, -0.5, 0.5]]),
                         translation=np.array([[1.0, 2, 3]]), scale=np.array([[2.0, 2, 2]])), "/one")
    t, r, s = sample("cubic", [tr], np.array([0.0, 4.0, 9.0]))
    np.testing.assert_array_equal(t[0], np.repeat(tr.translation, 3, 0))
    np.testing.assert_allclose(np.abs(r[0] @ tr.rotation[0]), 1.0, atol=1e-15)
    lin, ang = derivative("cubic", [tr], np.array([4.0]), 1)
    assert not lin.any() and not ang.any()


def test_cubic_where_scipy_diverges_is_still_a_c2_spline():
    """Half-turn steps at very uneven times: scipy's fixed-point passes diverge
    (its rates reach 1e145, then NaN); keybake detects that and solves the same
    equations by Newton's method, so the track is a finite C2 spline."""
    from keybake.methods.cubic import derivative_cubic, prepare_cubic

    q = np.array([[0.0, 0, 0, 1], [0, 1, 0, 0], [0, 0, 0, 1], [0, 0, 1, 0]])
    times = np.array([0.0, 2.0, 3.0, 3.0625])
    with np.errstate(all="ignore"):
        scipy_rates = RotationSpline(times, Rotation.from_quat(q, scalar_first=True))(times, 1)
    assert not np.all(np.abs(scipy_rates) < 1e6), "scipy converges here now: pick another example"
    keys = types.SimpleNamespace(times=times, rotation=q, translation=np.zeros((4, 3)), scale=np.ones((4, 3)),
                                 offsets=np.array([0, 4]))
    state = prepare_cubic(keys)
    assert len(state["unconverged"]) == 0
    t, r, s = sample("cubic", [make_track(dict(times=times, rotation=q))], np.linspace(0, 3.0625, 50))
    np.testing.assert_allclose(np.linalg.norm(r[0], axis=1), 1.0, atol=1e-12)
    left = types.SimpleNamespace(i0=np.array([0, 1]), i1=np.array([1, 2]), u=np.ones(2))
    right = types.SimpleNamespace(i0=np.array([1, 2]), i1=np.array([2, 3]), u=np.zeros(2))
    for order in (1, 2):
        a, b = derivative_cubic(state, left, order)[1], derivative_cubic(state, right, order)[1]
        assert np.abs(a - b).max() <= 1e-9 * np.abs(a).max(), f"order {order} jumps at a key"


@settings(max_examples=40, deadline=None)
@given(tracks_strategy(min_keys=2, max_keys=7))
def test_cubic_property_equals_scipy(d):
    q = d["rotation"] / np.linalg.norm(d["rotation"], axis=1, keepdims=True)
    # a step of exactly a half turn has two equally short directions (scipy and
    # keybake may pick different ones), and near it scipy's passes can diverge
    assume(np.all(np.abs(np.sum(q[1:] * q[:-1], axis=1)) > 0.05))
    # scipy is the oracle where its own fixed-point passes converge: its 10-pass
    # answer equals its 200-pass answer (where they diverge, keybake uses Newton)
    rots = Rotation.from_quat(q, scalar_first=True)

    class Patient(RotationSpline):
        MAX_ITER = 200

    with np.errstate(all="ignore"):
        try:
            ten, many = RotationSpline(d["times"], rots)(d["times"], 1), Patient(d["times"], rots)(d["times"], 1)
        except ValueError:  # scipy's own solve meets NaN: no oracle
            assume(False)
    assume(np.all(np.isfinite(ten)) and np.allclose(ten, many, rtol=1e-6, atol=1e-9))
    _check_against_scipy([make_track(d)])


def test_cubic_track_that_no_solver_converges_on_is_c1_with_a_warning_naming_it(monkeypatch):
    """Forced: scipy's passes diverge on this track and Newton is given no iterations."""
    import pytest

    import keybake
    from keybake.methods import cubic

    monkeypatch.setattr(cubic, "NEWTON_MAX_ITER", 0)
    q = np.array([[0.0, 0, 0, 1], [0, 1, 0, 0], [0, 0, 0, 1], [0, 0, 1, 0]])
    times = np.array([0.0, 2.0, 3.0, 3.0625])
    tr = make_track(dict(times=times, rotation=q), "/World/Lid")
    with pytest.warns(keybake.KeybakeWarning) as record:
        t, r, s = sample("cubic", [tr], np.linspace(0, 3.0625, 50))
    assert [w.message.track for w in record] == ["/World/Lid"]
    np.testing.assert_allclose(np.linalg.norm(r[0], axis=1), 1.0, atol=1e-12)
