"""keybake JSON, format version 1 (SPEC §3).

Reading validates the document's structure against the shipped JSON Schema
(``keybake/schema/keybake.schema.json``) and reports the first problem with a
JSON pointer.  Numeric channels are converted with numpy in one go; only a
channel that fails that conversion is walked by the schema validator, so a
large valid file never pays for per-number validation.

Writing is deterministic (same animation, same bytes) and diff-friendly: one
sample per line, shortest round-trip float text, sign-continuous quaternions.
"""
from __future__ import annotations

import contextlib
import functools
import gc
import json
import os
import re
import warnings
from importlib import resources

import numpy as np
import orjson

from ..errors import KeybakeError, KeybakeWarning, warn
from ..euler import quat_from_euler
from ..matrix import trs_from_matrix
from ..model import Animation, Track
from ..quaternion import quat_from_axis_angle, quat_make_continuous
from .base import Format, Option

__all__ = ["read_json", "write_json", "loads_json", "dumps_json", "schema", "schema_text", "FORMAT"]

ROTATION_FORMS = ("rotation", "euler", "axisAngle", "matrix")
CHANNEL_WIDTH = {"translation": 3, "rotation": 4, "scale": 3, "axisAngle": 4}


def schema_text() -> str:
    """The JSON Schema of format version 1, as shipped in the package (its exact text)."""
    return resources.files("keybake").joinpath("schema/keybake.schema.json").read_text()


@functools.lru_cache(maxsize=1)
def schema() -> dict:
    """The JSON Schema of format version 1, parsed."""
    return json.loads(schema_text())


@functools.lru_cache(maxsize=1)
def _validator():
    import jsonschema

    return jsonschema.Draft202012Validator(schema())


def _pointer(parts) -> str:
    return "/" + "/".join(str(p).replace("~", "~0").replace("/", "~1") for p in parts) if parts else "/"


def _describe(error) -> str:
    """Rewrite a jsonschema error as 'expected …, got …'."""
    got = json.dumps(error.instance)[:60]
    v = error.validator
    if v == "type":
        return f"expected {error.validator_value}, got {got}"
    if v == "const":
        return f"expected {json.dumps(error.validator_value)}, got {got}"
    if v == "enum":
        return f"expected one of {', '.join(map(str, error.validator_value))}, got {got}"
    if v == "required":
        return error.message.replace("is a required property", "is required but missing")
    if v == "additionalProperties":
        known = error.schema.get("properties", {})
        extra = [k for k in error.instance if k not in known]
        return f"unexpected field(s): {', '.join(map(repr, extra))} {'was' if len(extra) == 1 else 'were'} unexpected"
    if v in ("minItems", "maxItems"):
        n = len(error.instance)
        return f"expected {'at least' if v == 'minItems' else 'at most'} {error.validator_value} items, got {n}"
    if v in ("exclusiveMinimum", "minLength"):
        return f"expected a value above {error.validator_value}, got {got}" if v == "exclusiveMinimum" else f"expected a non-empty string, got {got}"
    return f"{error.message}"


def _schema_error(doc, base=(), schema_ref=None):
    """The first schema violation of ``doc`` (found at the pointer parts ``base``) as a KeybakeError, or None."""
    validator = _validator()
    if schema_ref is not None:
        validator = validator.evolve(schema={"$ref": schema_ref, "$defs": schema()["$defs"]})
    error = next(iter(sorted(validator.iter_errors(doc), key=lambda e: list(e.absolute_path))), None)
    if error is None:
        return None
    return KeybakeError(_describe(error), pointer=_pointer(list(base) + list(error.absolute_path)))


def _skeleton(doc):
    """``doc`` with long numeric arrays cut to two rows (structure only)."""
    if not isinstance(doc, dict) or not isinstance(doc.get("tracks"), list):
        return doc
    cut = dict(doc)
    cut["tracks"] = [
        {k: (v[:2] if isinstance(v, list) else v) for k, v in t.items()} if isinstance(t, dict) else t
        for t in doc["tracks"]
    ]
    for t, full in zip(cut["tracks"], doc["tracks"]):
        if isinstance(t, dict) and isinstance(full.get("euler"), dict) and isinstance(full["euler"].get("degrees"), list):
            t["euler"] = dict(full["euler"], degrees=full["euler"]["degrees"][:2])
    return cut


def _numbers(value, parts: tuple, ref: str, tail: tuple) -> np.ndarray:
    """Convert the channel at pointer ``parts`` to float64 with shape (rows,) + tail, strictly."""
    arr = None
    try:
        arr = np.array(value)
    except (ValueError, TypeError):
        pass
    if arr is None or arr.dtype.kind not in "fiu" or arr.shape[1:] != tail or arr.ndim != 1 + len(tail):
        err = _schema_error(value, parts, ref)
        raise err or KeybakeError(f"expected rows of {tail} numbers, got {json.dumps(value)[:60]}",
                                  pointer=_pointer(parts))
    arr = arr.astype(np.float64)
    bad = ~np.isfinite(arr.reshape(len(arr), -1)).all(axis=1)
    if bad.any():
        raise KeybakeError("expected finite numbers, got NaN or Inf", pointer=_pointer(parts + (int(np.flatnonzero(bad)[0]),)))
    return arr


def _rotation(raw: dict, at: tuple):
    """Rotation (and for matrices translation/scale) of the track at pointer parts ``at``."""
    forms = [f for f in ROTATION_FORMS if f in raw]
    if len(forms) > 1:
        raise KeybakeError(f"expected at most one rotation form, got {' and '.join(forms)}", pointer=_pointer(at))
    extra = {}
    if "euler" in raw:
        degrees = _numbers(raw["euler"]["degrees"], at + ("euler", "degrees"), "#/$defs/rows3", (3,))
        order = raw["euler"]["order"]
        extra = dict(euler=degrees, euler_order=order, source=f"euler:{order}")
        return quat_from_euler(degrees, order), extra
    if "axisAngle" in raw:
        aa = _numbers(raw["axisAngle"], at + ("axisAngle",), "#/$defs/rows4", (4,))
        zero = np.all(aa[:, :3] == 0, axis=1)
        if zero.any():
            raise KeybakeError("expected a non-zero axis, got (0, 0, 0)",
                               pointer=_pointer(at + ("axisAngle", int(np.flatnonzero(zero)[0]))))
        return quat_from_axis_angle(aa[:, :3], np.radians(aa[:, 3])), dict(source="axisAngle")
    if "matrix" in raw:
        for ch in ("translation", "scale"):
            if ch in raw:
                raise KeybakeError(f"expected matrix alone, got matrix and {ch}", pointer=_pointer(at))
        m = _numbers(raw["matrix"], at + ("matrix",), "#/$defs/matrix4", (4, 4))
        try:
            t, q, s, sheared = trs_from_matrix(m)
        except KeybakeError as e:  # the model names the key; the pointer says where it is in the document
            raise e.with_context(pointer=_pointer(at + ("matrix",) + (() if e.key is None else (e.key,))))
        if sheared.any():
            i = int(np.flatnonzero(sheared)[0])
            warn(f"shear dropped from {int(sheared.sum())} matrix key(s)", pointer=_pointer(at + ("matrix", i)))
        return q, dict(translation=t, scale=s, source="matrix")
    if "rotation" in raw:
        return _numbers(raw["rotation"], at + ("rotation",), "#/$defs/rows4", (4,)), {}
    return None, {}


#: Where the model's ``rotation`` channel lives in a track object, per rotation form.
_ROTATION_FIELD = {"euler": ("euler", "degrees"), "axisAngle": ("axisAngle",), "matrix": ("matrix",)}


def _track(raw: dict, i: int) -> Track:
    at = ("tracks", i)
    times = _numbers(raw["times"], at + ("times",), "#/$defs/track/properties/times", ())
    rotation, extra = _rotation(raw, at)
    channels = {ch: _numbers(raw[ch], at + (ch,), "#/$defs/rows3", (3,)) for ch in ("translation", "scale") if ch in raw}
    channels.update({k: v for k, v in extra.items() if k in ("translation", "scale")})

    def locate(e):
        """Point an error or warning at the JSON value, from the channel and key the model set."""
        field = (e.channel,) if e.channel else ()
        if e.channel == "rotation":
            field = next((_ROTATION_FIELD[f] for f in _ROTATION_FIELD if f in raw), field)
        return e.with_context(pointer=_pointer(at + field + (() if e.key is None else (e.key,))))

    try:
        with warnings.catch_warnings(record=True) as caught:
            track = Track(
                name=raw["name"], joint=raw.get("joint"), parent=raw.get("parent"), times=times,
                rotation=rotation, euler=extra.get("euler"), euler_order=extra.get("euler_order"),
                source=extra.get("source", "quaternion"), **channels,
            )
    except (KeybakeError, KeybakeWarning) as e:  # a warning is raised under --strict
        raise locate(e)
    for w in caught:
        if isinstance(w.message, KeybakeWarning):
            w.message = locate(w.message)
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return track


def animation_from_dict(doc, label: str = "-") -> Animation:
    """Build an :class:`Animation` from a parsed keybake JSON document."""
    with warnings.catch_warnings(record=True) as caught:
        try:
            anim = _animation_from_dict(doc, label)
        except KeybakeWarning as e:  # --strict
            raise e.with_context(file=label)
    for w in caught:  # re-issue, naming the file
        if isinstance(w.message, KeybakeWarning):
            w.message.with_context(file=label)
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return anim


#: Deepest nesting a keybake document has (/tracks/i/matrix/k/row/col) plus slack.
MAX_DEPTH = 16


def _too_deep(doc, limit: int = MAX_DEPTH):
    """JSON pointer of the first value nested deeper than ``limit`` (iterative), or None."""
    stack = [(doc, ())]
    while stack:
        value, path = stack.pop()
        if len(path) > limit:
            return _pointer(path[:limit + 1])
        if isinstance(value, dict):
            stack.extend((v, path + (k,)) for k, v in value.items())
        elif isinstance(value, list):
            stack.extend((v, path + (i,)) for i, v in enumerate(value))
    return None


def _animation_from_dict(doc, label: str) -> Animation:
    try:
        return _animation_from_dict_checked(doc, label)
    except RecursionError:
        # absurdly nested input; the schema validator recursed too deep.  Only
        # now pay for a walk of the document to say where.
        raise KeybakeError(f"expected at most {MAX_DEPTH} levels of nesting, got more", file=label,
                           pointer=_too_deep(doc) or "/") from None


def _animation_from_dict_checked(doc, label: str) -> Animation:
    try:
        if not isinstance(doc, dict):
            raise KeybakeError(f"expected a JSON object at the top level, got {type(doc).__name__}", pointer="/")
        err = _schema_error(_skeleton(doc))
        if err:
            raise err
        tracks = [_track(raw, i) for i, raw in enumerate(doc["tracks"])]
        seen = {}
        for i, t in enumerate(tracks):
            if t.label in seen:
                raise KeybakeError(f"duplicate track {t.label!r}, first at /tracks/{seen[t.label]}; expected unique names",
                                   pointer=_pointer(("tracks", i, "name")))
            seen[t.label] = i
        meta = {k: doc[k] for k in ("upAxis", "metersPerUnit") if k in doc}
        return Animation(
            tracks=tracks,
            time_codes_per_second=doc.get("timeCodesPerSecond", 24.0),
            frames_per_second=doc.get("framesPerSecond", doc.get("timeCodesPerSecond", 24.0)),
            start_time_code=doc.get("startTimeCode"), end_time_code=doc.get("endTimeCode"),
            metadata=meta, source_path=None if label == "-" else os.path.abspath(label),
        )
    except KeybakeError as e:
        raise e.with_context(file=label)


@contextlib.contextmanager
def _gc_paused():
    """Pause the cyclic GC: parsing creates millions of lists (one per row), each of
    which would count towards a collection that can find nothing to free; on a
    3 M-sample file the collections cost as much as the parsing itself."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def loads_json(data: bytes, label: str = "-") -> Animation:
    """Parse keybake JSON bytes; ``label`` names the source in errors."""
    with _gc_paused():
        try:
            doc = orjson.loads(data)
        except orjson.JSONDecodeError as e:
            signed = isinstance(e.doc, str) and 0 < e.pos <= len(e.doc) and e.doc[e.pos - 1] == "-" and e.colno > 1
            raise KeybakeError(_syntax_message(e), file=label, where=f"{e.lineno}:{e.colno - signed}") from None
        return animation_from_dict(doc, label)


_NON_FINITE = re.compile(r"-?(NaN|nan|Infinity|infinity|inf|Inf)\b")
_NUMBER = re.compile(r"-?\d[\d.eE+-]*")


def _syntax_message(e) -> str:
    """orjson's reason, reworded for the non-finite numbers people do write."""
    msg = e.msg  # orjson's reason, without its "line L column C (char N)"
    doc = e.doc if isinstance(e.doc, str) else ""
    pos = e.pos - 1 if 0 < e.pos <= len(doc) and doc[e.pos - 1] == "-" else e.pos  # -Infinity
    token = _NON_FINITE.match(doc, pos) if doc else None
    if token:
        return f"expected a finite number, got {token.group(0)} (JSON has no NaN or Infinity)"
    if "infinity when parsed" in msg:
        number = _NUMBER.match(doc, pos)
        got = number.group(0)[:40] if number else "a number"
        return f"expected a finite number, got {got} (too large for a double)"
    if "zero-length" in msg:
        return "expected a JSON document, got an empty file"
    if "unexpected end of data" in msg:
        return "invalid JSON: expected more, got the end of the data (truncated file?)"
    return f"invalid JSON: {msg}"


def read_json(path: str, *, label: str | None = None) -> Animation:
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise KeybakeError(f"cannot read: {e.strerror}", file=label or path) from None
    anim = loads_json(data, label or path)
    return anim


# -- writing ----------------------------------------------------------------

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


#: The declaration (registered by keybake.formats).
FORMAT = Format(name="json", extensions=(".json",), read=read_json, write=write_json,
                loads=loads_json, dumps=dumps_json, stdio_extension=".json",
                writer_options=(Option("sparse", False, type=bool,
                                       help="Write a channel constant over a track once (JSON: one row; USD: see --constant-tol)."),))
