"""The bulk JSON route gives exactly what the per-track route gives (issue 10).

``loads_json`` parses the numeric arrays from the bytes with numpy and checks
plain quaternion tracks in bulk (``keybake.formats.json_numbers``,
``json_batch``); ``loads_json(..., per_track=True)`` is the route every
message was written for: orjson, then each track converted and checked on
its own.  The oracle is that route: on random valid and invalid documents
(tests/test_fuzz.py's strategies, plus numbers spelled every way JSON and
non-JSON allow, odd whitespace, and the values the bulk checks decide on:
lengths near the unit tolerance, zero scales, repeated times, row counts),
both must give bitwise the same tracks, the same error (every field), and
the same warnings in the same order, also under ``--strict``.  Tiny batch
sizes make every batch and piece boundary happen inside small documents.

Explored on commit 8697d5e (0 failing)::

    KEYBAKE_HYPOTHESIS_RANDOM=1 KEYBAKE_FUZZ_EXAMPLES=2500 python -m pytest -q -p no:cacheprovider \
        tests/test_json_batched.py        # 20 passed: 4 properties x 2,500 examples, 15 min 42 s
"""
from __future__ import annotations

import math
import warnings

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import keybake.formats.json_batch as json_batch
import keybake.formats.json_numbers as json_numbers
from keybake.errors import LOCATION_FIELDS, KeybakeError, KeybakeWarning
from keybake.formats.json_format import loads_json

try:
    from test_fuzz import EXAMPLES, documents, mutated
except ImportError:  # pragma: no cover
    from .test_fuzz import EXAMPLES, documents, mutated

SETTINGS = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck))
FIELDS = ("what", "file") + LOCATION_FIELDS


def _outcome(data, per_track: bool, strict: bool):
    """(tracks or error, warnings) of one route, every field spelled out."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("error" if strict else "always", KeybakeWarning)
        try:
            anim = loads_json(data, "doc.json", per_track=per_track)
        except (KeybakeError, KeybakeWarning) as e:
            result = ("error", type(e).__name__, str(e), tuple(getattr(e, f) for f in FIELDS))
        else:
            result = ("animation", _animation(anim))
    said = [(w.category.__name__, str(w.message), tuple(getattr(w.message, f, None) for f in FIELDS)) for w in caught]
    return result, said


def _array(a):
    if a is None:
        return None
    assert not a.flags.writeable
    return (a.dtype.str, a.shape, a.tobytes())


def _animation(anim):
    top = (anim.time_codes_per_second, anim.frames_per_second, anim.start_time_code, anim.end_time_code,
           anim.metadata, anim.source_path, anim.space)
    tracks = [(t.name, t.joint, t.parent, t.euler_order, t.source, t.origin,
               *(_array(getattr(t, ch)) for ch in ("times", "translation", "rotation", "scale", "euler")))
              for t in anim.tracks]
    return top, tracks


def assert_same_routes(data: bytes):
    for strict in (False, True):
        expected = _outcome(data, True, strict)
        assert _outcome(data, False, strict) == expected
        assert _outcome(bytearray(data), False, strict) == expected  # as read_json reads files


# -- numbers spelled every way ------------------------------------------------------

def _spellings(x):
    """Ways to write the number x in (or just outside) JSON."""
    out = [repr(float(x)), f"{float(x):.25g}", f"{float(x):.3E}", f"{float(x):e}"]
    if float(x).is_integer() and abs(x) < 1e25:
        i = int(x)
        out += [str(i), f"{i}.0", f"{i}E0", f"{i}e+00"]
        if i == 0:
            out += ["-0", "-0.0", "0e5", "-0E-5"]
        out += ["0" + str(abs(i)), str(i) + "0" * 19]  # a leading zero (not JSON); a 19+ digit integer
    out += ["+1", ".5", "1.", "1e", "1e400", "-1e400", "1e-400", "5e-324", "123456789012345678901234567890",
            "0.000123456789012345678901", "-", "1.5.5", "1e5e5", "--1", "1-2", "true", "null", '"1"']
    return out


_SPACE = st.sampled_from(["", "", " ", "\n  ", "\t", "\r\n"])


@st.composite
def spelled(draw, doc):
    """``doc`` as JSON text, each number spelled a random way, random whitespace between tokens."""
    weird = draw(st.sampled_from([0.0, 0.02, 0.2]))

    def number(x):
        if isinstance(x, bool):
            return "true" if x else "false"
        forms = _spellings(x)
        if draw(st.floats(0, 1)) < weird:
            return draw(st.sampled_from(forms))
        return draw(st.sampled_from(forms[:4] + ([forms[4]] if float(x).is_integer() and abs(x) < 1e25 else [])))

    def text(v):
        sp = draw(_SPACE)
        if isinstance(v, dict):
            return "{" + sp + ("," + sp).join(f'"{k}"{draw(_SPACE)}:{draw(_SPACE)}{text(x)}' for k, x in v.items()) + sp + "}"
        if isinstance(v, list):
            return "[" + sp + ("," + sp).join(text(x) for x in v) + sp + "]"
        if isinstance(v, str):
            return '"' + v + '"'
        if v is None:
            return "null"
        if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
            return number(v)
        return number(v) if isinstance(v, bool) else "null"

    return text(doc).encode()


@st.composite
def edge_documents(draw):
    """Documents whose verdict hangs on the bulk checks: lengths near the tolerance, zeros, times, rows."""
    doc = draw(documents())
    for t in doc["tracks"]:
        n = len(t["times"])
        kind = draw(st.sampled_from(["none", "length", "zero-length", "zero-scale", "times", "rows", "one-row"]))
        if kind == "length" and "rotation" in t:
            k = draw(st.integers(0, len(t["rotation"]) - 1))
            f = 1 + draw(st.sampled_from([1e-6, -1e-6, 1.0000001e-6, 9.999e-7, 2e-6, 1e-12]))
            t["rotation"][k] = [1.0 * f, 0.0, 0.0, 0.0]
        elif kind == "zero-length" and "rotation" in t:
            t["rotation"][-1] = [0.0, 0.0, 0.0, draw(st.sampled_from([0.0, 1e-13, 1e-11]))]
        elif kind == "zero-scale":
            t["scale"] = [[1.0, 0.0, 1.0]] * draw(st.sampled_from([1, n]))
        elif kind == "times" and n > 1:
            k = draw(st.integers(1, n - 1))
            t["times"][k] = t["times"][k - 1]
        elif kind == "rows":
            t["translation"] = [[0.0, 1.0, 2.0]] * (n + 1)
        elif kind == "one-row":
            t["translation"] = [[0.0, 1.0, 2.0]]
    return doc


@pytest.fixture(autouse=True)
def _tiny_batches(monkeypatch, request):
    """Batch and block sizes so small that every boundary falls inside these documents."""
    monkeypatch.setattr(json_numbers, "CHUNK", 40)
    monkeypatch.setattr(json_batch, "BLOCK_ROWS", 3)
    monkeypatch.setattr(json_batch, "SHORT_ROWS", 3)


@SETTINGS
@given(doc=documents())
def test_same_tracks_on_valid_documents(doc):
    import json
    assert_same_routes(json.dumps(doc).encode())


@SETTINGS
@given(data=mutated())
def test_same_errors_on_mutated_documents(data):
    assert_same_routes(data)


@SETTINGS
@given(st.data())
def test_same_results_whatever_the_spelling(data):
    doc = data.draw(st.one_of(documents(), edge_documents()))
    assert_same_routes(data.draw(spelled(doc)))


@SETTINGS
@given(doc=edge_documents())
def test_same_verdicts_at_the_edges_of_the_bulk_checks(doc):
    import json
    assert_same_routes(json.dumps(doc).encode())


@pytest.mark.parametrize("text", [
    b'{"format": "keybake", "version": 1, "tracks": [{"name": "/a", "times": [-0, 1]}]}',
    b'{"format": "keybake", "version": 1, "tracks": [{"name": "/a", "times": [0, 12345678901234567890]}]}',
    b'{"format": "keybake", "version": 1, "tracks": [{"name": "/a", "times": [01, 2]}]}',
    b'{"format": "keybake", "version": 1, "tracks": [{"name": "/a", "times": [true, 2]}]}',
    b'{"format": "keybake", "version": 1, "tracks": [{"name": "/a", "times": [0, 1e400]}]}',
    b'{"format": "keybake", "version": 1, "tracks": [{"name": "/a\\"times\\": [1]", "times": [0, 1]}]}',
    b'{"format": "keybake", "version": 1, "times": [0, 1], "tracks": [{"name": "/a", "times": [0, 1]}]}',
    b'{"format": "keybake", "version": 1, "tracks": [{"name": "/a", "times": [0, 1], "times": [2]}]}',
    b'{"format": "keybake", "version": 1, "tracks": [{"name": "/a", "times": [0, 1], "rotation": [[1, 0, 0, 0], [0, 0, 0, 0]]}]}',
    b'{"format": "keybake", "version": 1, "tracks": [{"name": "/a", "times": [0, 1], "rotation": [[2, 0, 0, 0]]}]}',
    b'{"format": "keybake", "version": 1, "tracks": [{"name": "/a", "times": [0, 1], "rotation": [1, 0, 0, 0]}]}',
    b'{"format": "keybake", "version": 1, "tracks": [{"name": "/a", "times": [1, 1]}, {"name": "/a", "times": [0]}]}',
    b'{"format": "keybake", "version": 1, "tracks": [{"name": "/a", "times": [0], "euler": {"order": "XYZ", "degrees": [[1, 2, 3]]}}]}',
    b'{"format": "keybake", "version": 1, "tracks": [{"name": "/a", "times": [0], "matrix": [[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]]}]}',
    b'{"format": "keybake", "version": 1, "tracks": [{"name": "/a", "times": [0, 1], "scale": [[1, 1, 1], [0, 1, 1]]}]}',
])
def test_same_results_on_cases_each_route_treats_specially(text):
    assert_same_routes(text)


def test_the_bulk_route_is_taken_and_keeps_no_python_lists():
    """A plain document gets its tracks from the bulk route (views of one buffer), not the per-track one."""
    import json
    doc = {"format": "keybake", "version": 1,
           "tracks": [{"name": f"/T{i}", "times": [0, 1, 2], "rotation": [[1, 0, 0, 0]] * 3} for i in range(5)]}
    anim = loads_json(json.dumps(doc).encode())
    buffers = {id(a.base) for t in anim.tracks for a in (t.times, t.rotation)}
    assert len(buffers) == 1 and anim.tracks[0].times.base is not None
    again = loads_json(json.dumps(doc).encode(), per_track=True)
    assert len({id(t.times.base) for t in again.tracks}) == len(again.tracks)


def test_read_buffer_reads_what_read_path_reads(tmp_path, monkeypatch):
    """One buffer of the file's size; a file that grew after the size check is read the capped way."""
    import os

    import keybake.formats.bounded as bounded
    path = tmp_path / "a.json"
    for content in (b"", b"{}", bytes(range(256)) * 1000):
        path.write_bytes(content)
        assert bytes(bounded.read_buffer(str(path))) == bounded.read_path(str(path)) == content
    real = bounded.check_readable

    def smaller(p, limit=None):  # as if the file had grown by 10 bytes since the stat
        st = real(p, limit)
        return os.stat_result((st.st_mode, *st[1:6], st.st_size - 10, *st[7:]))

    monkeypatch.setattr(bounded, "check_readable", smaller)
    assert bytes(bounded.read_buffer(str(path))) == content
