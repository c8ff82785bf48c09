"""Text-level checks of keybake JSON: what orjson cannot say.

Data that is not UTF-8 JSON at all (UTF-16/32, a byte order mark, USD text
or crate data on stdin), duplicate object keys (orjson keeps the last one
silently), and syntax errors reworded for the numbers people do write
(NaN, Infinity).  Each returns a :class:`~keybake.errors.KeybakeError` with
FILE and WHERE, or None.
"""
from __future__ import annotations

import json
import re

from ..errors import KeybakeError

__all__ = ["not_json", "duplicate_key", "syntax_error", "pointer"]


def pointer(parts) -> str:
    return "/" + "/".join(str(p).replace("~", "~0").replace("/", "~1") for p in parts) if parts else "/"


def syntax_error(e, label: str) -> KeybakeError:
    signed = isinstance(e.doc, str) and 0 < e.pos <= len(e.doc) and e.doc[e.pos - 1] == "-" and e.colno > 1
    return KeybakeError(_syntax_message(e), file=label, where=f"{e.lineno}:{e.colno - signed}")


#: Leading bytes of data that is not UTF-8 JSON, and what it is.
_NOT_JSON = ((b"\x00\x00\xfe\xff", "expected UTF-8 JSON, got UTF-32"), (b"\xff\xfe\x00\x00", "expected UTF-8 JSON, got UTF-32"),
             (b"\xfe\xff", "expected UTF-8 JSON, got UTF-16"), (b"\xff\xfe", "expected UTF-8 JSON, got UTF-16"),
             (b"\xef\xbb\xbf", "expected UTF-8 JSON without a byte order mark, got one"))


def not_json(data: bytes, label: str) -> KeybakeError | None:
    """A clearer refusal than a syntax error for bytes in another encoding or format, or None."""
    head = bytes(data[:8])
    if head.startswith(b"PXR-USDC"):
        return KeybakeError("expected keybake JSON, got binary USD (.usdc) data", file=label, param="input_format")
    if head.startswith(b"#usda"):
        return KeybakeError("expected keybake JSON, got USD text (.usda)", file=label, param="input_format")
    if head.startswith(b"glTF"):  # the GLB container's magic
        return KeybakeError("expected keybake JSON, got binary glTF (.glb) data", file=label, param="input_format")
    for bom, what in _NOT_JSON:
        if head.startswith(bom):
            return KeybakeError(what, file=label, where="1:1")
    if len(head) >= 2 and (head[0] == 0) != (head[1] == 0):  # ASCII in 16-bit units, no BOM
        return KeybakeError("expected UTF-8 JSON, got UTF-16", file=label, where="1:1")
    return None


#: A string followed by a colon: a key (or, rarely, an escaped quote inside a
#: string followed by a colon, which only sends us down the slow path).
_KEY_END = re.compile(rb'"[ \t\r\n]*:')


def _parsed_keys(doc) -> int:
    """Keys in the objects where keybake JSON has them (top level, tracks, euler)."""
    if not isinstance(doc, dict):
        return 0
    count = len(doc)
    tracks = doc.get("tracks")
    for t in tracks if isinstance(tracks, list) else ():
        if isinstance(t, dict):
            count += len(t) + (len(t["euler"]) if isinstance(t.get("euler"), dict) else 0)
    return count


class _Pairs(dict):
    duplicate = None


def _pairs(pairs):
    obj = _Pairs()
    for k, v in pairs:
        if k in obj and obj.duplicate is None:
            obj.duplicate = k
        obj[k] = v
    return obj


def duplicate_key(data: bytes, doc) -> KeybakeError | None:
    """A key given twice in one object, with its pointer, or None.

    orjson keeps the last of duplicate keys silently.  A count of the key
    ends in the text against the keys parsed finds that cheaply (one regex
    pass); only when they differ is the document parsed again, keeping the
    pairs, to say where.
    """
    # (a plain count of '":' is not enough: a spaced duplicate '"k" :' would
    # hide the key it collapsed)
    if len(_KEY_END.findall(data)) == _parsed_keys(doc):
        return None
    try:
        pairs = json.loads(bytes(data).decode("utf-8"), object_pairs_hook=_pairs)
    except (RecursionError, ValueError):
        return None
    stack = [(pairs, ())]
    while stack:  # depth first, in document order
        value, path = stack.pop()
        if isinstance(value, _Pairs):
            if value.duplicate is not None:
                return KeybakeError(f"expected each key once in an object, got {value.duplicate!r} more than once",
                                    pointer=pointer(path + (value.duplicate,)))
            stack.extend(reversed([(v, path + (k,)) for k, v in value.items()]))
        elif isinstance(value, list) and value and isinstance(value[0], (list, dict)):
            stack.extend(reversed([(v, path + (i,)) for i, v in enumerate(value)]))
    return None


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
