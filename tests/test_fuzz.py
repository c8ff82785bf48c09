"""Fuzzing the loader and ``keybake resample`` with hypothesis (issue 4).

Random keybake JSON documents — valid ones built by a strategy, and ones
mutated from valid ones (keys dropped, types changed, NaN-like strings and
tokens inserted, bytes truncated, times shuffled or near-duplicated, numbers
replaced by 1e300 / 1e-300, antipodal quaternions) — go through
``keybake.formats.json_format.loads_json`` and ``keybake.resample``, and
through ``keybake resample - -o -`` in-process.  Every run either succeeds
with finite, unit-norm, sign-continuous output, or fails with KeybakeError
(CLI: exit 2 and exactly one ``keybake: error:`` line); nothing else may
escape, and finite keys never produce NaN or Inf.

The normal suite runs a bounded, derandomized set of examples per test (200,
the same on every run; see tests/conftest.py).  Explore new ones with, e.g.::

    KEYBAKE_HYPOTHESIS_RANDOM=1 KEYBAKE_FUZZ_EXAMPLES=10000 python -m pytest -q tests/test_fuzz.py -p no:cacheprovider

(``-W error::RuntimeWarning`` additionally fails on any unsuppressed numpy
overflow.)  Examples found by long runs are kept below as explicit
regression tests (``REGRESSIONS``, ``test_last_sample_is_not_past_the_end``,
``test_huge_and_tiny_axes_mean_the_x_axis``).

Long runs so far (10,000 examples per fuzz test, ``-k "not regressions"``):
they found the bugs fixed in the commits marked "found by fuzzing" —
``--method euler``/``step`` on quaternion tracks, overflow in linear / screw /
dlb interpolation and in quaternion and axis lengths, a sample count beyond
the doubles, animations without tracks, a last sample past ``--end``.
The final run on commit 7076c77 —
``KEYBAKE_FUZZ_EXAMPLES=10000 python -m pytest -q tests/test_fuzz.py -p no:cacheprovider
-k "not regressions and not axes and not past_the_end" --hypothesis-show-statistics`` —
passed 60,000 examples (6 tests x 10,000) with no failure, in 7 min 45 s.

Issue 10 strategies (stdin garbage behind valid prefixes, duplicate keys,
output names up to NAME_MAX with random USD writer options and --force), on
commit b2adb9e::

    KEYBAKE_FUZZ_EXAMPLES=7000 python -m pytest -q -p no:cacheprovider tests/test_fuzz.py \
        -k "prefixed or duplicate_keys" --hypothesis-show-statistics        # 2 passed, 7 min
    KEYBAKE_FUZZ_EXAMPLES=6000 python -m pytest -q -p no:cacheprovider tests/test_fuzz.py \
        -k "output_names" --hypothesis-show-statistics                      # 1 passed, 4 min 40 s

20,000 passing examples (7000 + 7000 + 6000), 0 failing.  An earlier run
found ``#usda 1.0\n\x80`` on stdin giving an internal error (OpenUSD's
error text could not be decoded): now a refusal naming the file.
"""
from __future__ import annotations

import copy
import json
import math
import os
import warnings

import numpy as np
import orjson
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

import keybake
from keybake.errors import KeybakeError, KeybakeWarning
from keybake.formats.json_format import dumps_json, loads_json

try:
    from errorcases import GOOD, doc_bytes, run_cli
except ImportError:  # pragma: no cover
    from .errorcases import GOOD, doc_bytes, run_cli

EXAMPLES = int(os.environ.get("KEYBAKE_FUZZ_EXAMPLES", "200"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.filter_too_much, HealthCheck.large_base_example])
#: Keeps every fuzzed bake small (and exercises the guard).
MAX_SAMPLES = 20_000
METHODS = list(keybake.interpolate.METHODS)

# -- strategies -----------------------------------------------------------------

extreme = st.sampled_from([1e300, -1e300, 1e-300, -1e-300, 5e-324, 1.7976931348623157e308, -0.0, 1e15, 1e-15])
moderate = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
wide = st.floats(allow_nan=False, allow_infinity=False, width=64)
number = st.one_of(moderate, moderate, moderate, extreme, wide)
nonzero = number.filter(lambda x: x != 0)


@st.composite
def key_times(draw):
    n = draw(st.integers(1, 6))
    start = draw(st.one_of(moderate, extreme, st.integers(-100, 100).map(float)))
    times = [start]
    for _ in range(n - 1):
        kind = draw(st.sampled_from(["step", "step", "ulp", "tiny", "huge"]))
        t = times[-1]
        if kind == "step":
            nxt = t + draw(st.floats(0.01, 50))
        elif kind == "ulp":
            nxt = math.nextafter(t, math.inf)
        elif kind == "tiny":
            nxt = t + abs(t) * 1e-12 + 1e-300
        else:
            nxt = t + draw(st.floats(1e6, 1e300))
        if not math.isfinite(nxt) or nxt <= t:
            break
        times.append(float(nxt))
    return times


@st.composite
def quaternions(draw, n):
    rows = []
    for i in range(n):
        kind = draw(st.sampled_from(["random", "random", "unit", "antipodal", "same", "identity"]))
        if kind == "antipodal" and rows:
            rows.append([-x for x in rows[-1]])
        elif kind == "same" and rows:
            rows.append(list(rows[-1]))
        elif kind == "identity":
            rows.append([1.0, 0.0, 0.0, 0.0])
        else:
            v = draw(st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4))
            if kind == "unit":
                norm = math.sqrt(sum(x * x for x in v))
                assume(norm > 1e-6)
                v = [x / norm for x in v]
            rows.append(v)
    return rows


def rows_of(n, width, element=number):
    row = st.lists(element, min_size=width, max_size=width)
    return st.one_of(st.lists(row, min_size=n, max_size=n), st.lists(row, min_size=1, max_size=1))


@st.composite
def tracks(draw, name):
    times = draw(key_times())
    n = len(times)
    track = {"name": name, "times": times}
    if draw(st.booleans()):
        track["translation"] = draw(rows_of(n, 3))
    form = draw(st.sampled_from(["rotation", "rotation", "rotation", "euler", "axisAngle", "matrix", "none"]))
    if form == "rotation":
        track["rotation"] = draw(quaternions(n))
    elif form == "euler":
        track["euler"] = {"order": draw(st.sampled_from(list(keybake.EULER_ORDERS))),
                          "degrees": draw(rows_of(n, 3, st.one_of(moderate, st.floats(-1e5, 1e5))))}
    elif form == "axisAngle":
        track["axisAngle"] = draw(rows_of(n, 4, moderate))
    elif form == "matrix":
        track.pop("translation", None)
        mats = []
        for _ in range(n):
            m = draw(st.lists(st.lists(moderate, min_size=4, max_size=4), min_size=3, max_size=3))
            mats.append(m + [[0, 0, 0, 1]])
        track["matrix"] = mats
    if form != "matrix" and draw(st.booleans()):
        track["scale"] = draw(rows_of(n, 3, st.one_of(st.floats(0.01, 100), nonzero)))
    return track


@st.composite
def documents(draw):
    count = draw(st.integers(1, 3))
    doc = {"format": "keybake", "version": 1}
    if draw(st.booleans()):
        doc["timeCodesPerSecond"] = draw(st.sampled_from([24, 30, 1, 1e-6, 1e6, 23.976]))
    if draw(st.booleans()):
        doc["framesPerSecond"] = draw(st.sampled_from([24, 60, 0.5, 1000]))
    doc["tracks"] = [draw(tracks(f"/World/T{i}")) for i in range(count)]
    if draw(st.booleans()):
        first = min(t["times"][0] for t in doc["tracks"])
        doc["startTimeCode"] = first
        doc["endTimeCode"] = first + draw(st.sampled_from([0, 1, 24, 100]))
    return doc


# -- mutations ---------------------------------------------------------------------

JUNK = st.sampled_from(["NaN", "Infinity", "-Infinity", "nan", "", "1e999", None, True, [], {}, [[]], "0x10", 1e300,
                        -1e300, 1e-300, -0.0, 2**64, -(2**63), [1, 2], {"a": 1}])


def _paths(value, prefix=()):
    yield prefix
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _paths(v, prefix + (i,))


def _get(doc, path):
    for p in path:
        doc = doc[p]
    return doc


@st.composite
def mutated(draw):
    """(bytes, description) of a document changed in one to three ways."""
    doc = draw(documents())
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p in _paths(doc) if p]
        path = draw(st.sampled_from(paths))
        parent, key = _get(doc, path[:-1]), path[-1]
        op = draw(st.sampled_from(["drop", "junk", "junk", "shuffle", "duplicate", "extreme", "antipodal"]))
        if op == "drop":
            del parent[key]
        elif op == "junk":
            parent[key] = copy.deepcopy(draw(JUNK))  # JUNK's lists are shared between examples
        elif op == "shuffle" and isinstance(parent[key], list):
            parent[key] = draw(st.permutations(parent[key]))
        elif op == "duplicate" and isinstance(parent[key], list) and parent[key]:
            parent[key] = parent[key] + parent[key][-1:]
        elif op == "extreme" and isinstance(parent[key], (int, float)) and not isinstance(parent[key], bool):
            parent[key] = draw(extreme)
        elif op == "antipodal" and isinstance(parent[key], list) and all(isinstance(x, (int, float)) for x in parent[key]):
            parent[key] = [-x for x in parent[key]]
    data = json.dumps(doc, indent=draw(st.sampled_from([None, 1]))).encode()
    text_op = draw(st.sampled_from(["none", "none", "truncate", "nan-token", "garbage"]))
    if text_op == "truncate":
        data = data[: draw(st.integers(0, max(len(data) - 1, 0)))]
    elif text_op == "nan-token" and b"1.0" in data:
        data = data.replace(b"1.0", draw(st.sampled_from([b"NaN", b"Infinity", b"-Infinity", b"1e999"])), 1)
    elif text_op == "garbage":
        at = draw(st.integers(0, len(data)))
        data = data[:at] + draw(st.binary(min_size=1, max_size=4)) + data[at:]
    return data


# -- checks ------------------------------------------------------------------------

def check_animation(anim, *, baked: bool):
    for t in anim.tracks:
        for name in ("times", "translation", "rotation", "scale"):
            a = getattr(t, name)
            assert np.all(np.isfinite(a)), f"{t.label} {name} not finite: {a}"
        assert np.all(np.diff(t.times) > 0)
        norm = np.linalg.norm(t.rotation, axis=1)
        assert np.allclose(norm, 1.0, atol=1e-9), f"{t.label}: non-unit rotation {norm}"
        if baked and len(t.rotation) > 1:
            dots = np.einsum("ij,ij->i", t.rotation[:-1], t.rotation[1:])
            assert np.all(dots >= -1e-12), f"{t.label}: sign flip in output {dots.min()}"


def load_and_bake(data: bytes, method: str, fps=None):
    """Load then resample; returns None if keybake refused (KeybakeError)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", KeybakeWarning)
        try:
            anim = loads_json(data, "fuzz.json")
        except KeybakeError as e:
            assert e.file == "fuzz.json" and e.what
            return None
        check_animation(anim, baked=False)
        try:
            baked = keybake.resample(anim, method=method, fps=fps, max_samples=MAX_SAMPLES)
        except KeybakeError as e:
            assert e.what
            return None
    check_animation(baked, baked=True)
    check_document(orjson.loads(dumps_json(baked)))
    if not any(np.any(t.scale == 0) for t in baked.tracks):
        # what we write, we read (a zero-scale sample, e.g. the crossing of a
        # flip, is valid output but refused as a key: see docs/errors.md)
        again = loads_json(dumps_json(baked), "again.json")
        assert len(again.tracks) == len(baked.tracks)
    return baked


def check_document(doc):
    """A written keybake document: finite, unit-norm, sign-continuous."""
    assert doc["format"] == "keybake" and doc["version"] == 1
    for t in doc["tracks"]:
        times = np.array(t["times"], dtype=float)
        assert np.all(np.isfinite(times)) and np.all(np.diff(times) > 0)
        for ch in ("translation", "rotation", "scale"):
            a = np.array(t[ch], dtype=float)
            assert a.shape == (len(times), 4 if ch == "rotation" else 3), (ch, a.shape)
            assert np.all(np.isfinite(a)), (t["name"], ch)
        q = np.array(t["rotation"], dtype=float)
        assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-9)
        assert np.all(np.einsum("ij,ij->i", q[:-1], q[1:]) >= -1e-12), "sign flip in output"


# -- library -----------------------------------------------------------------------

@FUZZ
@given(doc=documents(), method=st.sampled_from(METHODS), fps=st.sampled_from([None, 24, 7.5, 1000]))
# found by fuzzing: keys 1.7e-18 apart made the cubic spline's Newton fallback solve singular (LinAlgError)
@example(doc={"format": "keybake", "version": 1, "tracks": [{
    "name": "/World/T0", "times": [0.0078125, 0.007812500000000002, 1.0078125, 2.0078125],
    "rotation": [[0.0, 0.0, 0.5, 1.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.5, 1.0], [0.0, 0.0, 0.0, 1.0]]}]},
    method="cubic", fps=None)
# found by fuzzing: keys an ulp apart (rates of 1e16 rad/s) made the cubic's polynomial cancel to a non-unit quaternion
@example(doc={"format": "keybake", "version": 1, "tracks": [{
    "name": "/World/T1", "times": [1.0, 1.0000000000000002, 2.0],
    "rotation": [[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 1.0, 0.75], [-0.0, -0.0, -1.0, -0.75]]}]},
    method="cubic", fps=None)
def test_fuzz_valid_documents(doc, method, fps):
    load_and_bake(doc_bytes(doc), method, fps)


@FUZZ
@given(data=mutated(), method=st.sampled_from(METHODS))
def test_fuzz_mutated_documents(data, method):
    load_and_bake(data, method)


@FUZZ
@given(data=st.one_of(st.binary(max_size=200), st.text(max_size=200).map(str.encode)))
def test_fuzz_arbitrary_bytes(data):
    with pytest.raises(KeybakeError):
        loads_json(data, "junk.json")  # nothing short and random is a keybake document


@FUZZ
@given(start=st.one_of(number, st.floats()), end=st.one_of(number, st.floats()),
       step=st.one_of(st.none(), number, st.floats()), times=st.one_of(st.none(), st.lists(number, max_size=20)),
       keys=st.one_of(st.none(), st.lists(number, max_size=20)), tracks=st.integers(0, 1000),
       limit=st.sampled_from([1, 10, 1000, MAX_SAMPLES]))
def test_fuzz_sample_times(start, end, step, times, keys, tracks, limit):
    """Any options: a KeybakeError naming the parameter, or a small, increasing, finite array."""
    from keybake.sampling import sample_times

    if times is None and step is None:
        step = 1.0
    try:
        out = sample_times(start=start, end=end, step=None if times is not None else step, times=times,
                           key_times=keys, tracks=tracks, max_samples=limit)
    except KeybakeError as e:
        assert e.param in ("start", "end", "step", "times", "max_samples") and e.what, (e.location(), e.what)
        return
    assert out.ndim == 1 and out.size * max(tracks, 1) <= limit
    assert np.all(np.isfinite(out)) and np.all(np.diff(out) > 0)
    assert out.size == 0 or (out[0] >= start and out[-1] <= end)


def _unit_longdouble(v):
    """v / |v| in extended precision (its exponent range holds 1e308 squared)."""
    v = np.asarray(v, dtype=np.longdouble)
    return (v / np.sqrt(np.sum(v * v))).astype(np.float64)


component = st.one_of(st.floats(-1, 1), extreme, wide)


@pytest.mark.skipif(np.finfo(np.longdouble).maxexp <= 1024, reason="needs an extended long double as oracle")
@FUZZ
@given(v=st.lists(component, min_size=4, max_size=4), degrees=moderate)
def test_fuzz_keys_are_what_was_given(v, degrees):
    """Finite quaternions and axes of any magnitude give the rotation they denote (no silent identity)."""
    assume(any(x != 0 for x in v))
    doc = {"format": "keybake", "version": 1, "tracks": [
        {"name": "/q", "times": [0], "rotation": [v]}]}
    if any(x != 0 for x in v[:3]):
        doc["tracks"].append({"name": "/aa", "times": [0], "axisAngle": [v[:3] + [degrees]]})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", KeybakeWarning)
        try:
            anim = loads_json(doc_bytes(doc))
        except KeybakeError as e:
            assert "non-zero quaternion" in e.what and e.location() == "/tracks/0/rotation/0"  # length < 1e-12
            return
    q = anim.tracks[0].rotation[0]
    assert np.allclose(q, _unit_longdouble(v), atol=1e-12), (q, v)
    if len(anim.tracks) > 1:
        half = math.radians(degrees) / 2
        expect = np.concatenate([[math.cos(half)], math.sin(half) * _unit_longdouble(v[:3])])
        got = anim.tracks[1].rotation[0]
        assert np.allclose(got, expect, atol=1e-9) or np.allclose(got, -expect, atol=1e-9), (got, expect)


# -- the command line ----------------------------------------------------------------

def check_cli(data: bytes, args):
    result = run_cli(["resample", "-", "-o", "-", "--max-samples", str(MAX_SAMPLES), *args], input=data)
    assert "Traceback" not in result.stderr, result.stderr
    lines = result.stderr.splitlines()
    if result.code == 0:
        assert all(line.startswith("keybake: warning: ") for line in lines), lines
        check_document(orjson.loads(result.stdout))
    else:
        assert result.code == 2, result.stderr
        # warnings found before the refusal may precede it; the refusal is one line, last
        assert all(line.startswith("keybake: warning: ") for line in lines[:-1]), lines
        assert lines and lines[-1].startswith("keybake: error: "), lines
        assert "internal error" not in lines[-1], lines[-1]
        assert result.stdout == b""


@FUZZ
@given(data=st.one_of(documents().map(doc_bytes), mutated()), method=st.sampled_from(METHODS),
       extra=st.sampled_from([[], ["--keep-keys"], ["--extrapolate", "loop"], ["--extrapolate", "pingpong"],
                              ["--fps", "1000"], ["--step", "0.25"], ["--times", "0,1,2.5"], ["--strict"]]))
def test_fuzz_cli(data, method, extra):
    check_cli(data, ["--method", method, *extra])


# -- regressions found by fuzzing (kept explicitly) ----------------------------------

def test_last_sample_is_not_past_the_end():
    """Found by fuzzing: start 1e-15, end 1, step 1 gave a last sample 1.000000000000001."""
    from keybake.sampling import sample_times

    out = sample_times(start=1e-15, end=1.0, step=1.0)
    assert out.tolist() == [1e-15, 1.0]


def _regression_doc(track, **top):
    return doc_bytes({"format": "keybake", "version": 1, **top, "tracks": [dict(name="/R", **track)]})


REGRESSIONS = {
    "good": doc_bytes(GOOD),
    # --method euler/step refused every quaternion-sourced track ("euler angles given without an order")
    "euler-method-on-quaternion-track": _regression_doc({"times": [0.0], "rotation": [[0.0, 0.0, 0.0, 0.5]]}),
    # a sample count beyond the doubles made the guard's message raise OverflowError
    "sample-count-beyond-doubles": doc_bytes({"format": "keybake", "version": 1, "tracks": [
        {"name": "/a", "times": [0.0]}, {"name": "/b", "times": [1.7976931348623157e308]}]}),
    # an animation without tracks crashed evaluate() (reshape of an empty array)
    "no-tracks": doc_bytes({"format": "keybake", "version": 1, "tracks": []}),
    # linear, screw and dlb overflowed to Inf/NaN between translations of opposite huge sign
    "opposite-huge-translations": _regression_doc(
        {"times": [0, 10], "translation": [[1.7976931348623157e308, 0, 5e-324], [-1.7976931348623157e308, 1e-300, 0]],
         "scale": [[1e300, 1, 1], [-1e300, 1, 1]]}),
    # a quaternion [1e300, 0, 0, 0] was "normalised" to zero (its length overflowed)
    "huge-quaternion": _regression_doc({"times": [0.0, 1.0], "rotation": [[1e300, 0, 0, 0], [0, 1.7e308, 1.7e308, 0]]}),
    # an axisAngle axis of (1e300, 0, 0) silently gave the identity; (1e-300, 0, 0) was refused as zero
    "huge-and-tiny-axes": doc_bytes({"format": "keybake", "version": 1, "tracks": [
        {"name": "/a", "times": [0], "axisAngle": [[1e300, 0, 0, 90]]},
        {"name": "/b", "times": [0], "axisAngle": [[1e-300, 0, 0, 90]]}]}),
    # the zero-scale sample at the crossing of a flip was refused
    "scale-flip": _regression_doc({"times": [0, 24], "scale": [[1, 1, 1], [-1, 1, 1]]}),
}


@pytest.mark.parametrize("name", list(REGRESSIONS))
@pytest.mark.parametrize("method", METHODS)
def test_fuzz_regressions(name, method):
    load_and_bake(REGRESSIONS[name], method)
    check_cli(REGRESSIONS[name], ["--method", method])


def test_huge_and_tiny_axes_mean_the_x_axis():
    anim = loads_json(REGRESSIONS["huge-and-tiny-axes"])
    for t in anim.tracks:
        assert np.allclose(t.rotation[0], [math.sqrt(0.5), math.sqrt(0.5), 0, 0])


# -- issue 10: names, byte garbage behind valid prefixes, writer options ------------------

#: Prefixes that make a reader think it knows what follows.
PREFIXES = [b"", b"PXR-USDC", b"#usda 1.0\n", b"\xef\xbb\xbf", b"\xff\xfe", b"\xfe\xff", b"\xff\xfe\x00\x00",
            b'{"format": "keybake", "version": 1, ', b'{"format": "keybake", "version": 1, "tracks": [',
            b'{"format": "keybake", "version": 1, "tracks": [], "tracks": ']


@st.composite
def prefixed_garbage(draw):
    """Bytes that start like something (a crate file, a BOM, a keybake document) and go on as garbage."""
    head = draw(st.sampled_from(PREFIXES))
    body = draw(st.one_of(st.binary(max_size=64), documents().map(doc_bytes),
                          documents().map(lambda d: json.dumps(d).encode("utf-16"))))
    return head + body


@st.composite
def duplicated_keys(draw):
    """A valid document with one key of one of its objects written twice (text level), and that key's pointer."""
    doc = draw(documents())
    objects = [((), doc)] + [(("tracks", i), t) for i, t in enumerate(doc["tracks"])]
    where, obj = draw(st.sampled_from(objects))
    key = draw(st.sampled_from(sorted(obj)))
    value = draw(st.sampled_from([obj[key], [], 0, "x"]))
    spacing = draw(st.sampled_from([":", " : ", "\n:\t"]))
    text = json.dumps(obj)[:-1] + ", " + json.dumps(key) + spacing + json.dumps(value) + "}"
    if where:
        tracks = [json.dumps(t) if i != where[1] else text for i, t in enumerate(doc["tracks"])]
        top = {k: v for k, v in doc.items() if k != "tracks"}
        data = json.dumps(top)[:-1] + ', "tracks": [' + ", ".join(tracks) + "]}"
    else:
        data = text
    return data.encode(), "/" + "/".join(str(p) for p in where + (key,))  # keybake keys hold no / or ~


@FUZZ
@given(data=prefixed_garbage(), fmt=st.sampled_from([[], ["--input-format", "usd"], ["--input-format", "json"]]))
def test_fuzz_prefixed_garbage_on_stdin(data, fmt):
    """Anything on stdin: a bake or one error line, never an internal error or a traceback."""
    result = run_cli(["inspect", "-", *fmt], input=data)
    assert "Traceback" not in result.stderr, result.stderr
    if result.code != 0:
        assert result.code == 2, result.stderr
        lines = result.stderr.splitlines()
        assert lines and lines[-1].startswith("keybake: error: -: ") and "internal error" not in lines[-1], lines


@FUZZ
@given(case=duplicated_keys())
def test_fuzz_duplicate_keys_are_refused_with_the_pointer(case):
    data, pointer = case
    with pytest.raises(KeybakeError) as e:
        loads_json(data, "dup.json")
    assert "more than once" in e.value.what, e.value.what
    assert e.value.pointer == pointer and e.value.file == "dup.json"


#: Characters that file systems and USD treat specially, and some that are just long in UTF-8.
NAME_CHARS = st.sampled_from(list("abc.-_ é漢{}[]@#:;'\"\\\n\t") + ["\U0001F600"])


@st.composite
def output_names(draw):
    """A file name of at most 255 bytes (NAME_MAX) with a written extension."""
    ext = draw(st.sampled_from([".json", ".usda", ".usdc", ".JSON"]))
    stem = draw(st.text(NAME_CHARS, min_size=0, max_size=130))
    while len(os.fsencode(stem + ext)) > 255:
        stem = stem[:-1]
    return (stem + ext).replace("/", "_")


WRITER_OPTIONS = st.fixed_dictionaries({}, optional={
    "--usd-layout": st.sampled_from(["overlay", "flatten", "delta"]),
    "--usd-ops": st.sampled_from(["trs", "matrix", "euler"]),
    "--precision": st.sampled_from(["double", "float", "half"]),
})


@st.composite
def plain_documents(draw):
    """GOOD with moderate random keys: what varies is the name and the options, not the values
    (extreme values against the output precision are the USD writer's own tests)."""
    doc = copy.deepcopy(GOOD)
    track = doc["tracks"][0]
    track["translation"] = draw(st.lists(st.lists(st.floats(-100, 100), min_size=3, max_size=3), min_size=3, max_size=3))
    track["scale"] = draw(st.lists(st.lists(st.floats(0.5, 2), min_size=3, max_size=3), min_size=3, max_size=3))
    return doc


@FUZZ
@given(name=output_names(), options=WRITER_OPTIONS, same=st.booleans(), force=st.booleans(),
       doc=plain_documents())
def test_fuzz_output_names_and_writer_options(tmp_path_factory, name, options, same, force, doc):
    """Any legal output name and writer options: a bake that reopens, or one error line with every file kept.

    ``same`` writes over the input itself: refused unless ``--force`` (always for a USD overlay).
    """
    folder = tmp_path_factory.mktemp("names")
    src = os.path.join(str(folder), "in.json")
    with open(src, "wb") as f:
        f.write(doc_bytes(doc))
    out = "in.json" if same else name
    usd_out = out.lower().endswith((".usda", ".usdc"))
    args = ["resample", "in.json", "-o", out, "--max-samples", str(MAX_SAMPLES)]
    if usd_out:
        for flag, value in options.items():
            args += [flag, value]
    if force:
        args.append("--force")
    before = {n: open(os.path.join(str(folder), n), "rb").read() for n in os.listdir(str(folder))}
    result = run_cli(args, cwd=str(folder))
    assert "Traceback" not in result.stderr, result.stderr
    leftovers = [n for n in os.listdir(str(folder)) if ".keybake-tmp" in n]
    assert leftovers == [], leftovers
    lines = result.stderr.splitlines()
    if result.code != 0:
        assert result.code == 2, result.stderr
        assert lines[-1].startswith("keybake: error: ") and "internal error" not in lines[-1], lines[-1]
        after = {n: open(os.path.join(str(folder), n), "rb").read() for n in os.listdir(str(folder))}
        assert after == before, "a failed run changed a file"
        if same and not force:
            assert "--force: writing would replace the input" in lines[-1]
        return
    assert not (same and not force), "the input was replaced without --force"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", KeybakeWarning)
        again = keybake.load(os.path.join(str(folder), out))  # what keybake wrote, keybake reads
    assert len(again.tracks) <= len(doc["tracks"])
