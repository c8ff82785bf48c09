"""Properties of resampling that must hold for any input (hypothesis)."""
from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
import pytransform3d.transformations as pt
from hypothesis import assume, given, settings, strategies as st

import keybake
from helpers import R, continuous, exact_grid, make_anim, make_track, rot_err_deg, tracks_strategy, unit_quats

METHODS = ("slerp", "nlerp", "screw", "dlb", "euler", "step")
SMOOTH = ("slerp", "nlerp", "screw", "dlb", "euler")
FEW = settings(max_examples=60, deadline=None)


def _eval(d, times, method, extrapolate="hold"):
    t, r, s, _ = keybake.evaluate([make_track(d)], np.asarray(times, float), method=method, extrapolate=extrapolate)
    return t[0], r[0], s[0]


def _inside(times, n=25):
    return np.linspace(times[0], times[-1], n)


def _same_rotation(a, b, tol):
    """Quaternions equal up to sign, componentwise within tol."""
    return np.minimum(np.abs(a - b).max(axis=-1), np.abs(a + b).max(axis=-1)).max() <= tol


@pytest.mark.parametrize("method", METHODS)
@FEW
@given(d=tracks_strategy(), extra=st.lists(st.floats(-200, 200), min_size=1, max_size=10))
def test_every_output_quaternion_is_unit_and_sign_continuous(method, d, extra):
    s = np.union1d(_inside(d["times"]), extra)
    t, r, sc = _eval(d, s, method)
    np.testing.assert_allclose(np.linalg.norm(r, axis=1), 1.0, atol=1e-12)
    assert np.all(np.sum(r[1:] * r[:-1], axis=1) >= 0)
    assert np.all(np.isfinite(t)) and np.all(np.isfinite(sc))


@pytest.mark.parametrize("method", METHODS)
@FEW
@given(d=tracks_strategy())
def test_sampling_exactly_at_key_times_returns_the_keys(method, d):
    t, r, sc = _eval(d, d["times"], method)
    scale = max(1.0, np.abs(d["translation"]).max())
    assert _same_rotation(r, d["rotation"], 1e-12)
    np.testing.assert_allclose(t, d["translation"], rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(sc, d["scale"], rtol=0, atol=1e-12 * 5)


def _interval_samples(d, k, n=9):
    t0, t1 = d["times"][k], d["times"][k + 1]
    return t0 + (t1 - t0) * np.arange(n) / (n - 1)


@FEW
@given(d=tracks_strategy(min_keys=2, max_keys=4), k=st.integers(0, 2))
def test_slerp_has_constant_angular_speed_within_an_interval(d, k):
    assume(k < len(d["times"]) - 1)
    _, r, _ = _eval(d, _interval_samples(d, k), "slerp")
    steps = keybake.quat_angle(r[:-1], r[1:])
    np.testing.assert_allclose(steps, steps[0], atol=1e-9)


@FEW
@given(d=tracks_strategy(min_keys=2, max_keys=4), k=st.integers(0, 2))
def test_screw_is_constant_speed_rigid_increment_with_linear_angle_and_slide(d, k):
    assume(k < len(d["times"]) - 1)
    q = continuous(d["rotation"])
    assume(abs(np.dot(q[k], q[k + 1])) > 1e-6)  # exact half turns have no unique axis
    t, r, _ = _eval(d, _interval_samples(d, k), "screw")
    dq = np.array([pt.dual_quaternion_from_pq(np.r_[t[i], r[i]]) for i in range(len(t))])
    # every step is the same rigid motion (in the moving frame): σ_i⁻¹ σ_{i+1} constant
    inc = np.array([pt.concatenate_dual_quaternions(pt.dq_q_conj(dq[i]), dq[i + 1]) for i in range(len(dq) - 1)])
    inc *= np.where(inc[:, :1] < 0, -1.0, 1.0)
    scale = max(1.0, np.abs(d["translation"]).max())
    np.testing.assert_allclose(inc, np.repeat(inc[:1], len(inc), 0), atol=1e-9 * scale)
    # screw parameters of σ0⁻¹σ(u): rotation angle and slide along the axis linear in u
    u = np.arange(len(t)) / (len(t) - 1)
    angles, slides = [], []
    for i in range(len(t)):
        rel = pt.concatenate_dual_quaternions(pt.dq_q_conj(dq[0]), dq[i])
        rel = rel if rel[0] >= 0 else -rel
        _, s_axis, h, theta = pt.screw_parameters_from_dual_quaternion(rel)
        angles.append(theta)
        slides.append(h * theta if np.isfinite(h) else np.linalg.norm(pt.pq_from_dual_quaternion(rel)[:3]))
    angles = np.array(angles)
    assume(angles[-1] > 1e-3)  # pytransform3d's axis/pitch is ill-conditioned near zero angle
    np.testing.assert_allclose(angles, u * angles[-1], atol=1e-9)
    np.testing.assert_allclose(np.abs(slides), u * abs(slides[-1]), atol=1e-7 * scale)


@FEW
@given(d=tracks_strategy())
def test_dlb_rotation_equals_nlerp_of_key_rotations(d):
    s = _inside(d["times"], 31)
    _, r_dlb, _ = _eval(d, s, "dlb")
    _, r_nlerp, _ = _eval(d, s, "nlerp")
    assert _same_rotation(r_dlb, r_nlerp, 1e-12)


@settings(max_examples=30, deadline=None)
@given(q=unit_quats(), tv=st.lists(st.floats(-3, 3), min_size=3, max_size=3),
       q0=unit_quats(), t0=st.lists(st.floats(-3, 3), min_size=3, max_size=3))
def test_dlb_converges_to_sclerp_at_least_quadratically_as_keys_get_close(q, tv, q0, t0):
    axis, angle = keybake.axis_angle_from_quat(q)
    assume(angle > 0.3 and np.linalg.norm(tv) > 0.3)
    u = np.linspace(0, 1, 21)
    errors = []
    for eps in (1e-1, 1e-2):
        dq1 = keybake.quat_from_axis_angle(axis, angle * eps)
        q1 = keybake.quat_multiply(q0, dq1)
        t1 = np.array(t0) + eps * np.array(tv)
        d = dict(times=np.array([0.0, 1.0]), rotation=np.array([q0, q1]), translation=np.array([t0, t1]))
        tb, rb, _ = _eval(d, u, "dlb")
        ts, rs, _ = _eval(d, u, "screw")
        errors.append(np.linalg.norm(tb - ts, axis=1).max() + np.radians(rot_err_deg(rb, rs)).max())
    assume(errors[0] > 1e-12)
    assert errors[1] <= errors[0] * 10 ** -2.0 * 1.5  # 10x closer keys: >= ~100x smaller error


@pytest.mark.parametrize("method", METHODS)
@settings(max_examples=40, deadline=None)
@given(q=unit_quats(), mag=st.sampled_from([1e-12, 1.0, 1e9, 1e12]), gap=st.sampled_from([1e-9, 1e-6, 1.0]))
def test_no_nan_or_inf_for_extreme_but_finite_inputs(method, q, mag, gap):
    d = dict(times=np.array([0.0, gap, gap * 2, gap * 3]),
             rotation=np.array([q, -q, q, keybake.quat_multiply(q, [0, 1.0, 0, 0])]),  # antipodal, then a half turn
             translation=np.array([[0, 0, 0], [mag, -mag, mag], [mag, mag, -mag], [0, 0, 0]]))
    s = np.linspace(-gap, gap * 4, 33)
    for ext in ("hold", "loop", "pingpong"):
        t, r, sc = _eval(d, s, method, ext)
        assert np.all(np.isfinite(t)) and np.all(np.isfinite(r)) and np.all(np.isfinite(sc))
        np.testing.assert_allclose(np.linalg.norm(r, axis=1), 1.0, atol=1e-12)


@pytest.mark.parametrize("method", ["slerp", "screw"])
@FEW
@given(d=tracks_strategy(min_keys=2, max_keys=5), x=st.floats(0.001, 0.999), cycles=st.integers(1, 3))
def test_loop_repeats_the_key_range(method, d, x, cycles):
    first, last = d["times"][0], d["times"][-1]
    period = last - first
    inside = first + x * period  # the last key itself is inside the range, never looped
    t_in, r_in, s_in = _eval(d, [inside], method)
    for c in (cycles, -cycles):
        t, r, s = _eval(d, [inside + c * period], method, "loop")
        assert _same_rotation(r, r_in, 1e-9)
        np.testing.assert_allclose(t, t_in, atol=1e-9 * max(1, np.abs(d["translation"]).max()))


@pytest.mark.parametrize("method", ["slerp", "screw"])
@FEW
@given(d=tracks_strategy(min_keys=2, max_keys=5), x=st.floats(0.001, 0.999))
def test_pingpong_plays_backwards_after_the_last_key_and_before_the_first(method, d, x):
    first, last = d["times"][0], d["times"][-1]
    period = last - first
    delta = x * period
    ref = lambda t: _eval(d, [t], method)  # noqa: E731
    scale = 1e-9 * max(1, np.abs(d["translation"]).max())
    for outside, mirror in ((last + delta, last - delta), (first - delta, first + delta),
                            (last + period + delta, first + delta)):
        t, r, _ = _eval(d, [outside], method, "pingpong")
        t_ref, r_ref, _ = ref(mirror)
        assert _same_rotation(r, r_ref, 1e-9)
        np.testing.assert_allclose(t, t_ref, atol=scale)


@FEW
@given(d=tracks_strategy(min_keys=2, max_keys=5), delta=st.floats(0.01, 100))
def test_hold_keeps_the_end_keys_outside_the_range(d, delta):
    t, r, s = _eval(d, [d["times"][0] - delta, d["times"][-1] + delta], "slerp", "hold")
    assert _same_rotation(r, d["rotation"][[0, -1]], 1e-12) or _same_rotation(r[:1], d["rotation"][:1], 1e-12) and _same_rotation(r[1:], d["rotation"][-1:], 1e-12)
    np.testing.assert_allclose(t, d["translation"][[0, -1]], atol=1e-12 * max(1, np.abs(d["translation"]).max()))


@FEW
@given(d=tracks_strategy(min_keys=2, max_keys=6), step=st.floats(0.01, 7.0), keep=st.booleans())
def test_sample_times_are_start_plus_k_step_and_keep_keys_adds_every_key(d, step, keep):
    anim = make_anim(d)
    start = float(d["times"][0]) - 0.5
    end = float(d["times"][-1])
    out = keybake.resample(anim, step=step, start=start, end=end, keep_keys=keep)
    times = out.tracks[0].times
    # exact start + k·step (within one ulp for a start of many digits), plus the end (issue 9 §7)
    grid = exact_grid(start, end, step)

    ulp = 4 * np.spacing(max(abs(start), abs(end), step))  # rounding of the terms start, k·step

    def near(a, b):  # every time of a within a few ulps (of the terms) of some time of b
        b = np.asarray(sorted(b))
        i = np.clip(np.searchsorted(b, a), 1, len(b) - 1)
        gap = np.minimum(np.abs(b[i] - a), np.abs(b[i - 1] - a))
        return bool(np.all(gap <= ulp))

    if keep:
        assert set(d["times"].tolist()) <= set(times.tolist())
        assert near(grid, times)
        assert near(times, np.concatenate([grid, d["times"]]))
    else:
        assert len(times) == len(grid) and near(times, grid)
    assert np.all(np.diff(times) > 0)
    assert out.start_time_code == times[0] and out.end_time_code == times[-1]


def test_sample_times_do_not_accumulate_error_over_many_steps():
    anim = make_anim(dict(times=np.array([0.0, 1e5])))
    times = keybake.resample(anim, step=0.1).tracks[0].times
    assert len(times) == 1_000_001
    assert times[-1] == 1e5  # accumulation would drift by ~1e-6
    assert times[777_777] == float(Fraction(777_777, 10))  # correctly rounded, not 777_777 * 0.1


@pytest.mark.parametrize("method", ["euler", "step"])
def test_euler_and_step_resample_quaternion_tracks(method):
    q = R(np.array([[1.0, 0, 0, 0], [0.5, 0.5, 0.5, 0.5]])).as_quat(scalar_first=True)
    anim = make_anim(dict(times=np.array([0.0, 10.0]), rotation=q))
    out = keybake.resample(anim, step=5.0, method=method)
    assert out.tracks[0].rotation.shape == (3, 4)
    assert _same_rotation(out.tracks[0].rotation[[0, 2]], q, 1e-12)


def test_euler_method_keeps_multi_turn_spins_that_slerp_cannot():
    track = keybake.Track(name="/Spin", times=[0.0, 8.0], euler=[[0, 0, 0], [0, 0, 720.0]], euler_order="XYZ",
                          rotation=keybake.quat_from_euler([[0, 0, 0], [0, 0, 720.0]], "XYZ"))
    out = keybake.resample(keybake.Animation(tracks=[track]), step=1.0, method="euler").tracks[0]
    z = R(out.rotation).as_euler("xyz", degrees=True)[:, 2]
    np.testing.assert_allclose(np.unwrap(z, period=360), 90.0 * np.arange(9), atol=1e-9)
    still = keybake.resample(keybake.Animation(tracks=[track]), step=1.0, method="slerp").tracks[0]
    assert rot_err_deg(still.rotation, np.tile([1.0, 0, 0, 0], (9, 1))).max() < 1e-9  # slerp sees no motion
