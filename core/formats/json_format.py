"""keybake JSON, format version 1 (docs/json-format.md).

Reading validates the document's structure against the shipped JSON Schema
(``keybake/schema/keybake.schema.json``) and reports the first problem with a
JSON pointer.  Numeric channels are converted with numpy in one go; only a
channel that fails that conversion is walked by the schema validator, so a
large valid file never pays for per-number validation.

Writing (:mod:`keybake.formats.json_write`) is deterministic and diff-friendly;
text-level checks (encodings, duplicate keys, syntax) are in
:mod:`keybake.formats.json_text`.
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
from ..quaternion import quat_from_axis_angle
from .base import Format, Option
from .bounded import read_buffer
from .json_batch import Unusual, build_tracks, resolve
from .json_numbers import split_numbers
from .json_text import duplicate_key, not_json, pointer as _pointer, syntax_error
from .json_write import CONSTANT_TOL, dumps_json, write_json  # noqa: F401 (part of this module's API)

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


#: Every number (and every digit in a string): replaced by 0 in a track's shape.
_DIGITS = re.compile(rb"-?[0-9][0-9.eE+-]*")


def _shape(track) -> bytes:
    """A key that is equal for two tracks only if the schema judges them alike.

    The track schema constrains numbers only to be numbers and strings only
    to be non-empty (or one of the Euler orders, which hold no digit; nor does
    any known key), so replacing every run of digits by ``0`` keeps validity.
    """
    try:
        return _DIGITS.sub(b"0", orjson.dumps(track))
    except TypeError:  # pragma: no cover - parsed JSON always serialises
        return repr(track).encode()


def _structure_error(doc, keys=None):
    """The first schema violation of a skeleton document, validating each distinct track shape once.

    jsonschema costs ~5 ms a track; documents have few track shapes, so the
    top level is validated with no tracks, then one track of each shape.
    ``keys``: per track, a shape key the caller knows without looking (the
    bulk route's plain tracks), or None to use :func:`_shape`.
    """
    tracks = doc.get("tracks") if isinstance(doc, dict) else None
    if not isinstance(tracks, list):
        return _schema_error(doc)
    top = _schema_error(dict(doc, tracks=[]))
    if top is not None and (top.pointer == "/" or top.pointer.split("/")[1] < "tracks"):
        return top  # the order the whole-document validation reports in
    valid = set()
    for i, track in enumerate(tracks):
        key = keys[i] if keys is not None and keys[i] is not None else _shape(track)
        if key in valid:
            continue
        err = _schema_error(track, ("tracks", i), "#/$defs/track")
        if err is not None:
            return err
        valid.add(key)
    return top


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


def animation_from_dict(doc, label: str = "-", *, arrays=None) -> Animation:
    """Build an :class:`Animation` from a parsed keybake JSON document.

    ``arrays``: the numeric arrays :func:`~keybake.formats.json_numbers.split_numbers`
    took out of the document (placeholders in ``doc``); their tracks are
    then checked and built in bulk (:mod:`keybake.formats.json_batch`).
    Without it every track is converted and checked on its own.
    """
    with warnings.catch_warnings(record=True) as caught:
        try:
            anim = _animation_from_dict(doc, label, arrays)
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


def _animation_from_dict(doc, label: str, arrays=None) -> Animation:
    try:
        return _animation_from_dict_checked(doc, label, arrays)
    except RecursionError:
        # absurdly nested input; the schema validator recursed too deep.  Only
        # now pay for a walk of the document to say where.
        raise KeybakeError(f"expected at most {MAX_DEPTH} levels of nesting, got more", file=label,
                           pointer=_too_deep(doc) or "/") from None


def _animation_from_dict_checked(doc, label: str, arrays=None) -> Animation:
    try:
        if not isinstance(doc, dict):
            raise KeybakeError(f"expected a JSON object at the top level, got {type(doc).__name__}", pointer="/")
        if "format" not in doc and isinstance(doc.get("asset"), dict):  # a .gltf (JSON) on stdin
            raise KeybakeError("expected keybake JSON, got glTF JSON (an \"asset\" object, no \"format\")",
                               param="input_format")
        if arrays is None:
            raws, err = doc.get("tracks"), _structure_error(_skeleton(doc))
        else:
            raws, cut, keys, plain = resolve(doc, arrays)
            err = _structure_error(cut, keys)
        if err:
            raise err
        tracks = [_track(raw, i) for i, raw in enumerate(raws)] if arrays is None else build_tracks(raws, plain, _track)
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
            space=doc.get("space", "local"),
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


def loads_json(data: bytes, label: str = "-", *, per_track: bool = False) -> Animation:
    """Parse keybake JSON bytes; ``label`` names the source in errors.

    The numeric arrays are parsed from the bytes by numpy and the tracks
    checked in bulk (peak memory about the file's size plus its numbers as
    float64); a document this route does not handle plainly (a backslash, a
    syntax error, a duplicate key, ...) is read by the per-track route,
    which ``per_track=True`` forces.  Both give the same tracks, errors and
    warnings.
    """
    if not per_track:
        with _gc_paused():
            text, arrays = split_numbers(data)
            if text is not None:
                try:
                    doc = orjson.loads(text)
                except orjson.JSONDecodeError:
                    doc = None  # the per-track route words the error (positions in the real text)
                if doc is not None and duplicate_key(text, doc) is None:
                    try:
                        return animation_from_dict(doc, label, arrays=arrays)
                    except Unusual:
                        pass
            del text, arrays
    with _gc_paused():
        try:
            doc = orjson.loads(data)
        except orjson.JSONDecodeError as e:
            raise (not_json(data, label) or syntax_error(e, label)) from None
        duplicate = duplicate_key(data, doc)
        if duplicate:
            raise duplicate.with_context(file=label)
        return animation_from_dict(doc, label)


def read_json(path: str, *, label: str | None = None) -> Animation:
    return loads_json(read_buffer(path, label or path), label or path)


#: The declaration (registered by keybake.formats).
FORMAT = Format(name="json", extensions=(".json",), read=read_json, write=write_json,
                loads=loads_json, dumps=dumps_json, stdio_extension=".json",
                writer_options=(Option("sparse", False, type=bool,
                                       help="Write a channel constant over a track once (JSON: one row; USD: see --constant-tol)."),))
