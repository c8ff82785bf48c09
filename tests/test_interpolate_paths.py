"""The per-interval fast paths of slerp and screw agree with the plain per-sample formulas.

The plain formulas (``slerp_plain``, ``screw_plain``) are the fallback for queries that do
not bracket consecutive keys, and the readable statement of each method.
"""
from __future__ import annotations

import numpy as np
import pytest

import keybake
from keybake.methods import METHODS, build_keys, build_query
from keybake.methods.linear import slerp_plain
from keybake.methods.screw import screw_plain
from keybake.sampling import extrapolate_times


def _tracks(seed):
    rng = np.random.default_rng(seed)
    out = []
    for j in range(5):
        n = int(rng.integers(1, 8))
        q = rng.normal(size=(n, 4))
        q[1::2] *= -1  # sign flips
        if n > 2:
            q[2] = q[1] + 1e-10  # a tiny arc
        out.append(keybake.Track(
            name=f"/t{j}", times=np.cumsum(rng.uniform(0.1, 3, n)), rotation=q / np.linalg.norm(q, axis=1)[:, None],
            translation=rng.normal(scale=5, size=(n, 3)), scale=rng.uniform(0.5, 2, (n, 3))))
    return out


@pytest.mark.parametrize("name, plain", [("slerp", slerp_plain), ("screw", screw_plain)])
@pytest.mark.parametrize("seed", range(5))
def test_fast_path_equals_plain_formula(name, plain, seed):
    tracks = _tracks(seed)
    keys = build_keys(tracks, euler=False)
    times = np.linspace(-1, 25, 997)
    query = build_query(keys, [extrapolate_times(times, t.times[0], t.times[-1], "hold") for t in tracks])
    m = len(query.u)
    fast = np.empty((m, 3)), np.empty((m, 4)), np.empty((m, 3))
    method = METHODS[name]
    method.evaluate(method.prepare(keys), query, *fast)
    ref = np.empty((m, 3)), np.empty((m, 4)), np.empty((m, 3))
    plain(keys, query, *ref)
    for got, want in zip(fast, ref):
        np.testing.assert_allclose(got, want, atol=1e-12, rtol=0)
