"""``squad``: through the keys, Shoemake's formula on even spacing (written
here independently), slerp for two keys, and local (4 keys per sample)."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from scipy.spatial.transform import Rotation, Slerp

from helpers import make_track, tracks_strategy
from splinehelpers import derivative, sample


def _qmul(p, q):
    pw, pv, qw, qv = p[0], p[1:], q[0], q[1:]
    return np.r_[pw * qw - pv @ qv, pw * qv + qw * pv + np.cross(pv, qv)]


def _qlog(q):  # unit quaternion -> pure quaternion log (3-vector), w >= 0 branch
    q = q if q[0] >= 0 else -q
    s = np.linalg.norm(q[1:])
    return np.zeros(3) if s == 0 else q[1:] / s * np.arctan2(s, q[0])


def _qexp(v):
    a = np.linalg.norm(v)
    return np.r_[1.0, 0, 0, 0] if a == 0 else np.r_[np.cos(a), np.sin(a) * v / a]


def _slerp4(a, b, u):  # great-arc interpolation on S³, no sign flip (as Shoemake's squad)
    th = np.arccos(np.clip(a @ b, -1, 1))
    return a if th < 1e-15 else (np.sin((1 - u) * th) * a + np.sin(u * th) * b) / np.sin(th)


def _shoemake(q, i, u):
    """Shoemake (1987) squad on evenly spaced keys: s_i = q_i exp(−(log(q_i⁻¹q_{i+1}) + log(q_i⁻¹q_{i−1}))/4)."""
    conj = lambda x: x * np.r_[1, -1, -1, -1]  # noqa: E731

    def inner(k):
        if k == 0 or k == len(q) - 1:
            return q[k]
        return _qmul(q[k], _qexp(-(_qlog(_qmul(conj(q[k]), q[k + 1])) + _qlog(_qmul(conj(q[k]), q[k - 1]))) / 4))

    return _slerp4(_slerp4(q[i], q[i + 1], u), _slerp4(inner(i), inner(i + 1), u), 2 * u * (1 - u))


def _walk(n, seed, step=0.8):
    rng = np.random.default_rng(seed)
    rots = [Rotation.from_rotvec(rng.normal(size=3))]
    for s in Rotation.from_rotvec(rng.normal(size=(n - 1, 3)) * step):
        rots.append(rots[-1] * s)
    q = Rotation.concatenate(rots).as_quat(scalar_first=True)
    for k in range(1, n):  # the oracle slerps on S³: give it sign-continuous keys
        if q[k] @ q[k - 1] < 0:
            q[k] *= -1
    return q, rng


def test_squad_on_even_spacing_is_shoemakes_formula():
    q, rng = _walk(7, 1)
    times = np.arange(7) * 2.5 + 1.0
    tr = make_track(dict(times=times, rotation=q))
    ts = np.linspace(times[0], times[-1], 241)
    _, r, _ = sample("squad", [tr], ts)
    for k, t in enumerate(ts):
        i = min(int((t - 1.0) // 2.5), 5)
        exp = _shoemake(q, i, (t - times[i]) / 2.5)
        assert min(np.abs(r[0, k] - exp).max(), np.abs(r[0, k] + exp).max()) <= 1e-12, t


def test_squad_translation_on_even_spacing_is_uniform_catmull_rom():
    rng = np.random.default_rng(3)
    p = rng.normal(size=(6, 3))
    times = np.arange(6) * 4.0
    tr = make_track(dict(times=times, translation=p))
    ts = np.linspace(4.0, 16.0, 97)  # interior intervals (both neighbours exist)
    t, _, _ = sample("squad", [tr], ts)
    basis = 0.5 * np.array([[0, 2, 0, 0], [-1, 0, 1, 0], [2, -5, 4, -1], [-1, 3, -3, 1]])  # Catmull-Rom matrix
    for k, x in enumerate(ts):
        i = min(int(x // 4.0), 3)
        u = (x - times[i]) / 4.0
        exp = np.array([1, u, u * u, u ** 3]) @ basis @ p[i - 1:i + 3]
        np.testing.assert_allclose(t[0, k], exp, atol=1e-12)


def test_squad_two_keys_is_slerp():
    q, _ = _walk(2, 5, step=2.0)
    tr = make_track(dict(times=np.array([0.0, 3.0]), rotation=q, translation=np.array([[0.0, 0, 0], [3, 6, 9]])))
    ts = np.linspace(0, 3, 31)
    t, r, _ = sample("squad", [tr], ts)
    ref = Slerp([0, 3], Rotation.from_quat(q, scalar_first=True))(ts)
    assert (Rotation.from_quat(r[0], scalar_first=True) * ref.inv()).magnitude().max() <= 1e-12
    np.testing.assert_allclose(t[0], ts[:, None] * [1, 2, 3], atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(tracks_strategy(min_keys=1, max_keys=7))
def test_squad_passes_through_every_key(d):
    tr = make_track(d)
    t, r, s = sample("squad", [tr], tr.times)
    assert np.abs(t[0] - tr.translation).max() <= 1e-12 * max(1.0, np.abs(tr.translation).max())
    assert np.abs(np.abs(np.sum(r[0] * tr.rotation, axis=1)) - 1).max() <= 1e-12


def test_squad_is_local_each_sample_depends_on_four_keys():
    q, rng = _walk(8, 9)
    times = np.cumsum(rng.uniform(1, 3, 8))
    p = rng.normal(size=(8, 3))
    base = make_track(dict(times=times, rotation=q, translation=p))
    q2, p2 = q.copy(), p.copy()
    q2[0] = Rotation.random(random_state=2).as_quat(scalar_first=True)
    p2[0] += 10
    moved = make_track(dict(times=times, rotation=q2, translation=p2))
    ts = np.linspace(times[2], times[-1], 200)  # intervals 2.. never see key 0
    a, b = sample("squad", [base], ts), sample("squad", [moved], ts)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_allclose(np.abs(np.sum(a[1][0] * b[1][0], axis=1)), 1.0, atol=1e-15)
    ts_near = np.linspace(times[0], times[2], 50)[1:-1]  # ... while intervals 0 and 1 do
    assert np.abs(sample("squad", [base], ts_near)[0] - sample("squad", [moved], ts_near)[0]).max() > 1e-3


def test_squad_derivatives_match_finite_differences_of_its_samples():
    q, rng = _walk(6, 4)
    times = np.cumsum(rng.uniform(0.5, 3, 6))
    tr = make_track(dict(times=times, rotation=q, translation=rng.normal(size=(6, 3))))
    ts = np.linspace(times[0] + 0.05, times[-1] - 0.05, 50)
    h = 1e-5
    (tp, rp, _), (tm, rm, _) = sample("squad", [tr], ts + h), sample("squad", [tr], ts - h)
    lin, ang = derivative("squad", [tr], ts, 1)
    spatial = Rotation.from_quat(rp[0], scalar_first=True) * Rotation.from_quat(rm[0], scalar_first=True).inv()
    np.testing.assert_allclose(lin[0], (tp[0] - tm[0]) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(ang[0], spatial.as_rotvec() / (2 * h), atol=1e-7)
    (lp, ap), (lm, am) = derivative("squad", [tr], ts + h, 1), derivative("squad", [tr], ts - h, 1)
    lin2, ang2 = derivative("squad", [tr], ts, 2)
    np.testing.assert_allclose(ang2[0], (ap[0] - am[0]) / (2 * h), atol=1e-5)
    np.testing.assert_allclose(lin2[0], (lp[0] - lm[0]) / (2 * h), atol=1e-6)
