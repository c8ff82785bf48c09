"""The bake's fast paths give what the plain per-track / per-sample paths give, bit for bit.

* ``build_sorted_query`` (keys searched among sorted, held sample times) against
  ``build_query`` of each track's ``extrapolate_times`` (samples searched among keys);
* block-by-block sign continuity (whole tracks, or a long track sliced into blocks)
  against ``quat_make_continuous`` of the whole track;
* the NaN/Inf scan skipped for bounded slerp/screw tables still refuses keys that overflow.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import keybake
from keybake.methods import METHODS, build_keys, build_query
from keybake.methods.base import Query, Scratch, build_sorted_query, key_crossings
from keybake.methods.linear import slerp_plain
from keybake.quaternion import quat_make_continuous
from keybake.sampling import extrapolate_times

resample_module = __import__("keybake.resample", fromlist=["_blocks"])


def _tracks(rng, n, keys=(2, 7), integer_times=False):
    out = []
    for j in range(n):
        k = int(rng.integers(*keys))
        t = np.cumsum(rng.uniform(0.1, 3.0, k)) + rng.uniform(-3.0, 3.0)
        if integer_times:
            t = np.round(t) + np.arange(k)
        q = rng.normal(size=(k, 4))
        out.append(keybake.Track(name=f"/t{j}", times=t, rotation=q / np.linalg.norm(q, axis=1)[:, None],
                                 translation=rng.normal(size=(k, 3)), scale=rng.uniform(0.5, 2.0, (k, 3))))
    return out


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), n=st.integers(1, 5), m=st.integers(1, 40),
       integer=st.booleans(), repeated=st.booleans())
@example(seed=171, n=3, m=12, integer=True, repeated=False)  # sample -0.0 at a key at 0.0: stays -0.0
def test_sorted_query_equals_the_per_track_query(seed, n, m, integer, repeated):
    rng = np.random.default_rng(seed)
    tracks = _tracks(rng, n, integer_times=integer)
    keys = build_keys(tracks, euler=False)
    times = rng.uniform(-5.0, 15.0, m)
    if integer:
        times = np.round(times)  # samples on key times, and -0.0
    if repeated:
        times = np.concatenate([times, times[: m // 2]])
    times = np.sort(times)
    j0 = int(rng.integers(0, n))
    j1 = int(rng.integers(j0 + 1, n + 1))
    scratch = Scratch()
    for _ in range(2):  # the second call reuses the scratch arrays
        want = build_query(keys, [extrapolate_times(times, t.times[0], t.times[-1], "hold") for t in tracks[j0:j1]],
                           range(j0, j1))
        got = build_sorted_query(keys, times, j0, j1, scratch)
        for f in dataclasses.fields(Query):
            a, b = getattr(want, f.name), getattr(got, f.name)
            assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), f.name
        crossings = key_crossings(got)
        per_track = len(times)
        changed = np.flatnonzero(np.r_[False, want.i0[1:] != want.i0[:-1]])
        np.testing.assert_array_equal(crossings, changed[changed % per_track != 0])


def test_a_query_rebuilt_from_its_fields_is_not_marked_sorted():
    keys = build_keys(_tracks(np.random.default_rng(0), 2), euler=False)
    q = build_sorted_query(keys, np.linspace(0, 5, 9), 0, 2, Scratch())
    assert key_crossings(q) is not None
    assert key_crossings(Query(*(getattr(q, f.name) for f in dataclasses.fields(Query)))) is None


@pytest.mark.parametrize("name", sorted(set(METHODS) - {"source"}))  # source: needs tracks with an origin
@pytest.mark.parametrize("extrapolate", ["hold", "loop"])
def test_blocks_of_any_size_give_the_same_bake(monkeypatch, name, extrapolate):
    """Tiny blocks slice every track (sign continuity carried across slices); the bytes do not change."""
    rng = np.random.default_rng(5)
    tracks = _tracks(rng, 4, keys=(1, 9))
    times = np.linspace(-2.0, 30.0, 301)
    want = keybake.evaluate(tracks, times, method=name, extrapolate=extrapolate)
    monkeypatch.setattr(resample_module, "CHUNK_SAMPLES", 7)
    got = keybake.evaluate(tracks, times, method=name, extrapolate=extrapolate)
    for a, b in zip(want, got):
        assert (a is None and b is None) or a.tobytes() == b.tobytes()


@pytest.mark.parametrize("samples", [3, 7, 33, 2001])
def test_slerp_output_is_the_plain_formula_made_continuous(samples):
    """Sparse samples jump across keys (flips needed), dense ones do not; both match the plain route."""
    rng = np.random.default_rng(9)
    tracks = _tracks(rng, 6, keys=(20, 21))  # random keys: sparse samples are often more than a half turn apart
    times = np.linspace(tracks[0].times[0] - 1, max(t.times[-1] for t in tracks) + 1, samples)
    _, got, _, _ = keybake.evaluate(tracks, times, method="slerp")
    keys = build_keys(tracks, euler=False)
    q = build_query(keys, [extrapolate_times(times, t.times[0], t.times[-1], "hold") for t in tracks])
    out = np.empty((len(q.u), 3)), np.empty((len(q.u), 4)), np.empty((len(q.u), 3))
    slerp_plain(keys, q, *out)
    raw = out[1].reshape(len(tracks), samples, 4)
    want = quat_make_continuous(raw, axis=1)
    flips = int(np.sum(np.einsum("tsi,tsi->ts", raw[:, 1:], raw[:, :-1]) < 0))
    assert flips > 0 if samples < 100 else flips == 0
    np.testing.assert_allclose(got, want, atol=1e-12, rtol=0)
    np.testing.assert_array_equal(np.sign(np.einsum("tsi,tsi->ts", got, want)), 1.0)


@pytest.mark.parametrize("name", ["slerp", "screw"])
def test_keys_beyond_the_bound_are_still_scanned_and_refused(name):
    """Bounded tables skip the output scan; keys at 1e308 are not bounded, and an overflow is refused."""
    track = keybake.Track(name="/A", times=np.array([0.0, 24.0]),
                          translation=np.array([[1e308, 1e308, 0], [-1e308, 1e308, 0]]),
                          rotation=np.array([[1.0, 0, 0, 0], [0, 0, 0, 1]]))
    method = METHODS[name]
    with np.errstate(over="ignore", invalid="ignore"):  # as evaluate() prepares
        assert not method.finite_output(method.prepare(build_keys([track], euler=False)))
    small = keybake.Track(name="/B", times=np.array([0.0, 24.0]), translation=np.array([[1e300, 0, 0], [-1e300, 0, 0]]))
    assert method.finite_output(method.prepare(build_keys([small], euler=False)))
    with pytest.raises(keybake.KeybakeError, match="overflows"):
        keybake.evaluate([track], np.linspace(0, 24, 97), method=name)
