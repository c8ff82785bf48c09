"""Writing keybake JSON: deterministic (same animation, same bytes) and diff-friendly.

One sample per line, shortest round-trip float text (orjson), sign-continuous
quaternions; the document is streamed in pieces, never copied whole.
"""
from __future__ import annotations

import numpy as np
import orjson

from ..model import Animation, Track
from ..quaternion import quat_make_continuous

__all__ = ["dumps_json", "write_json", "CONSTANT_TOL"]


_INDENT = b"\n        "


def _rows(a):
    """Pieces of ``[[..],\n [..]]``, one row per line, shortest round-trip floats (no big copies)."""
    body = orjson.dumps(np.ascontiguousarray(a, dtype=np.float64) + 0.0, option=orjson.OPT_SERIALIZE_NUMPY)
    return [b"[" + _INDENT, memoryview(body.replace(b"],[", b"]," + _INDENT + b"["))[1:-1], b"\n      ]"]


def _times(a):
    body = orjson.dumps(np.ascontiguousarray(a, dtype=np.float64) + 0.0, option=orjson.OPT_SERIALIZE_NUMPY)
    return [b"[" + _INDENT, memoryview(body.replace(b",", b"," + _INDENT))[1:-1], b"\n      ]"]


def _scalar(v) -> bytes:
    return orjson.dumps(float(v) + 0.0 if isinstance(v, float) else v)


#: A channel is constant (``sparse``) when every row is within this of the first,
#: relative to its magnitude (absolute below 1).
CONSTANT_TOL = 1e-12


def _constant(a) -> bool:
    return bool(np.all(np.abs(a - a[0]) <= CONSTANT_TOL * np.maximum(1.0, np.abs(a[0]))))


def _track_pieces(track: Track, sparse: bool = False):
    """Byte pieces of one track object (joined, they are its text).

    ``sparse`` writes a channel constant over the track as its first row only
    (the format broadcasts a single row to every key time).
    """
    head = [b'"name": ' + orjson.dumps(track.name)]
    if track.joint:
        head.append(b'"joint": ' + orjson.dumps(track.joint))
    if track.parent:
        head.append(b'"parent": ' + orjson.dumps(track.parent))
    out = [b"    {\n      " + b",\n      ".join(head)]
    channels = {"translation": track.translation, "rotation": quat_make_continuous(track.rotation), "scale": track.scale}
    if sparse:
        channels = {k: v[:1] if _constant(v) else v for k, v in channels.items()}
    for name, pieces in ((b"times", _times(track.times)), *((k.encode(), _rows(v)) for k, v in channels.items())):
        out.append(b',\n      "' + name + b'": ')
        out.extend(pieces)
    out.append(b"\n    }")
    return out


def _pieces(animation: Animation, sparse: bool = False):
    """The document as a sequence of byte pieces (bytes or memoryviews)."""
    head = {"format": "keybake", "version": 1,
            "timeCodesPerSecond": animation.time_codes_per_second,
            "framesPerSecond": animation.frames_per_second}
    if animation.start_time_code is not None:
        head["startTimeCode"] = animation.start_time_code
    if animation.end_time_code is not None:
        head["endTimeCode"] = animation.end_time_code
    for k in ("upAxis", "metersPerUnit"):
        if k in animation.metadata:
            head[k] = animation.metadata[k]
    if animation.space != "local":  # world keys read back as local would compose under their prim's ancestors
        head["space"] = animation.space
    lines = [b'  "' + k.encode() + b'": ' + _scalar(v) for k, v in head.items()]
    if not animation.tracks:
        yield b"{\n" + b",\n".join(lines + [b'  "tracks": []']) + b"\n}\n"
        return
    yield b"{\n" + b",\n".join(lines + [b'  "tracks": [\n'])
    for i, track in enumerate(animation.tracks):
        if i:
            yield b",\n"
        yield from _track_pieces(track, sparse)
    yield b"\n  ]\n}\n"


def dumps_json(animation: Animation, *, sparse: bool = False) -> bytes:
    """Serialise ``animation`` as canonical keybake JSON (bytes, ends with a newline).

    ``sparse``: a channel constant over a track (within :data:`CONSTANT_TOL`) is one row.
    """
    return b"".join(_pieces(animation, sparse))


def write_json(animation: Animation, tmp_path: str, *, final_path: str | None = None, sparse: bool = False) -> None:
    with open(tmp_path, "wb") as f:
        for piece in _pieces(animation, sparse):  # streamed: no whole-document copy in memory
            f.write(piece)
