"""Continuity measured, not claimed: one-sided finite differences of dense
samples on both sides of every interior key give the jump in angular and
linear velocity (and acceleration); methods must show the continuity they
claim and the C0 methods must show jumps (so the measurement can fail)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from helpers import make_track
from splinehelpers import sample

# one-sided stencils, error O(δ³): f'(0) from f(0), f(∓δ), f(∓2δ), f(∓3δ); f''(0) from five points
D1 = np.array([11.0, -18.0, 9.0, -2.0]) / 6.0
D2 = np.array([35.0, -104.0, 114.0, -56.0, 11.0]) / 12.0
STEP = {1: 1e-4, 2: 1e-3}


def _tracks():
    rng = np.random.default_rng(21)
    out = []
    for j in range(3):
        n = 7
        times = np.cumsum(rng.uniform(1.0, 6.0, n))
        rots = [Rotation.from_rotvec(rng.normal(size=3))]
        for s in Rotation.from_rotvec(rng.normal(size=(n - 1, 3)) * 0.7):
            rots.append(rots[-1] * s)
        out.append(make_track(dict(times=times, rotation=Rotation.concatenate(rots).as_quat(scalar_first=True),
                                   translation=rng.normal(size=(n, 3)) * 3), f"/T{j}"))
    return out


def _one_sided(method, track, order):
    """(left, right) linear and angular derivatives of ``order`` at each interior key: 4 arrays (k, 3)."""
    keys = track.times[1:-1]
    d = STEP[order]
    stencil = D1 if order == 1 else D2
    j = np.arange(len(stencil))
    out = []
    for sign in (-1.0, 1.0):  # left: samples before the key; right: after
        ts = (keys[:, None] + sign * d * j[None, :]).ravel()
        t, r, _ = sample(method, [track], ts)
        t, r = t[0].reshape(len(keys), len(j), 3), r[0].reshape(len(keys), len(j), 4)
        rot = Rotation.from_quat(r.reshape(-1, 4), scalar_first=True)
        at_key = Rotation.from_quat(np.repeat(r[:, 0], len(j), axis=0), scalar_first=True)
        x = (rot * at_key.inv()).as_rotvec().reshape(len(keys), len(j), 3)  # parent-frame increments
        p = t - t[:, :1]
        scale = (sign * d) ** order  # left differences run backwards in time
        lin = np.einsum("j,kjc->kc", stencil, p) / scale
        ang = np.einsum("j,kjc->kc", stencil, x) / scale
        out.append((lin, ang))
    return out


def _relative_jumps(method, order):
    """Largest |left − right| / (largest |derivative| of that channel) over all keys of all tracks."""
    worst = {"linear": 0.0, "angular": 0.0}
    for track in _tracks():
        (ll, la), (rl, ra) = _one_sided(method, track, order)
        for name, a, b in (("linear", ll, rl), ("angular", la, ra)):
            size = max(np.abs(a).max(), np.abs(b).max())
            worst[name] = max(worst[name], np.abs(a - b).max() / size)
    return worst


CLAIMS = {"slerp": 0, "screw": 0, "squad": 1, "cubic": 2, "screw-spline": 2}


@pytest.mark.parametrize("method", sorted(CLAIMS))
def test_measured_continuity_is_what_the_method_claims(method):
    claim = CLAIMS[method]
    for order in (1, 2):
        jumps = _relative_jumps(method, order)
        for channel, jump in jumps.items():
            if order <= claim:
                assert jump <= 1e-6, f"{method}: {channel} derivative {order} jumps by {jump:.2e} at a key"
            else:
                assert jump >= 1e-2, f"{method}: {channel} derivative {order} is continuous ({jump:.2e}), C{claim} claimed"
