"""The numeric arrays of a keybake JSON document, parsed from its bytes into numpy.

orjson (like any JSON parser) makes a Python list per row and a Python float
per number: about 6x the size of the file before numpy sees a number.  Here
the arrays that hold the numbers (``"times"``, ``"translation"``,
``"rotation"``, ``"scale"``, ``"degrees"``, ``"axisAngle"``, ``"matrix"``) are
found in the bytes by one regular-expression pass, their brackets checked to
have exactly the shape the format gives the key, and their numbers parsed
batch by batch (about :data:`CHUNK` bytes of text each) by orjson, as a
flat list numpy converts at once and drops, into one float64 buffer.  The
rest of the document, each such array replaced by a placeholder string, is
small and is parsed by orjson as usual (:func:`split_numbers`).

Nothing here decides validity: a value that is not plainly an array of JSON
numbers in its key's shape (a ``true``, a leading zero, a number too large
for a double, a ragged row) is left in the text, so orjson and the schema
word it as always; a document with a backslash anywhere (where a quote could
hide) goes the ordinary route whole.

Conventions: rows as in the file (quaternions w, x, y, z; matrices row-major).
"""
from __future__ import annotations

import re

import numpy as np
import orjson

__all__ = ["split_numbers", "PLACEHOLDER", "WIDTH", "CHUNK"]

#: Bytes of text parsed per numpy call: bounds the temporaries to a few times this.
CHUNK = 8 * 1024 ** 2
#: The first character of a placeholder string (a document without backslashes has no NUL in a string).
PLACEHOLDER = "\x00"
#: Row width per key (0: a flat list of numbers; 16: a list of 4x4 matrices).
WIDTH = {b"times": 0, b"translation": 3, b"scale": 3, b"degrees": 3, b"rotation": 4, b"axisAngle": 4, b"matrix": 16}

_WS = rb"[ \t\n\r]*"
#: A key of a numeric array, then a run of the characters numeric arrays are made of, then ``,`` or ``}``.
_RUN = re.compile(rb'"(' + b"|".join(WIDTH) + rb')"' + _WS + b":" + _WS
                  + rb"(\[[-0-9.eE+,\[\] \t\n\r]*\])(?=" + _WS + rb"[,}])")
_NUMBER_CHARS = b"0123456789.eE+- \t\n\r"
#: Integers from here on may be typed uint64 or float by ``numpy.array`` depending on their
#: neighbours, so a batch holding one is parsed run by run (as the per-track route sees them).
_BIG_INT = 2.0 ** 63
_ROW = {w: b"[" + b"," * (w - 1) + b"]" for w in (3, 4)}
_ROW[16] = b"[" + b",".join([_ROW[4]] * 4) + b"]"


def _rows(skeleton: bytes, width: int) -> int | None:
    """Rows of a run whose brackets and commas are ``skeleton``, if it has the key's shape, else None."""
    if width == 0:
        ok = skeleton[:1] == b"[" and skeleton[-1:] == b"]" and skeleton.count(b",") == len(skeleton) - 2
        return len(skeleton) - 1 if ok else None
    unit = _ROW[width]
    rows, rest = divmod(len(skeleton) - 1, len(unit) + 1)
    if rest or rows < 1 or skeleton != b"[" + (unit + b",") * (rows - 1) + unit + b"]":
        return None
    return rows


def _numbers(text: bytes, count: int) -> np.ndarray | None:
    """The ``count`` JSON numbers separated by commas in ``text`` as float64, or None if it is anything else.

    orjson parses them (the same parser, so the same bits, as the per-track
    route) into a list of at most about :data:`CHUNK` bytes' worth of
    numbers, which numpy converts and drops.
    """
    try:
        values = orjson.loads(b"[" + text + b"]")
    except orjson.JSONDecodeError:  # not plain JSON numbers: left for the ordinary route to word
        return None
    if len(values) != count:
        return None
    array = np.array(values)
    return array.astype(np.float64, copy=False) if array.dtype.kind in "fiu" else None


def _pieces(data: bytes, start: int, end: int):
    """(start, end) spans of at most about :data:`CHUNK` bytes covering a run, cut just before commas."""
    while end - start > CHUNK:
        cut = data.find(b",", start + CHUNK, end)
        if cut < 0:
            break
        yield start, cut
        start = cut + 1
    yield start, end


def _shape(key: bytes, skeleton: bytes, cache={}) -> tuple | None:  # noqa: B006 (a deliberate memo)
    """(array shape, number count) of a run of ``key`` whose brackets and commas are ``skeleton``, or None."""
    found = cache.get((key, skeleton), False)
    if found is False:
        width = WIDTH[key]
        rows = _rows(skeleton, width)
        shape = None if rows is None else (rows,) if width == 0 else (rows, 4, 4) if width == 16 else (rows, width)
        found = None if shape is None else (shape, rows * max(width, 1))
        if len(skeleton) < 256:  # short runs repeat (tracks of equal length); long ones are seen once
            cache[(key, skeleton)] = found
    return found


class _Runs:
    """Every numeric-array value of a document: its span and shape, then its numbers.

    The numbers of all runs go into one float64 buffer in document order, so
    a batch of consecutive short runs is parsed by one numpy call and stored
    by one slice assignment; each run's array is a view of the buffer.
    """

    def __init__(self, data: bytes):
        self.data = data
        self.spans, self.shapes, self.offsets = [], [], []
        quotes, pos, total = 0, 0, 0
        for m in _RUN.finditer(data):
            start, end = m.span(2)
            quotes += data.count(b'"', pos, start)  # the key's two included
            pos = start
            if quotes % 2:  # inside a string after all (no backslashes, so no escaped quotes)
                continue
            if end - start > CHUNK:
                skeleton = b",".join(data[s:e].translate(None, _NUMBER_CHARS) for s, e in _pieces(data, start, end))
            else:
                skeleton = data[start:end].translate(None, _NUMBER_CHARS)
            found = _shape(bytes(m.group(1)), bytes(skeleton))  # bytes: a bytearray's slices cannot be keys
            if found is None:  # not the shape this key has: left to orjson and the schema
                continue
            self.spans.append((start, end))
            self.shapes.append(found[0])
            self.offsets.append(total)
            total += found[1]
        self.offsets.append(total)
        self.buffer = np.empty(total)
        self.clean = [True] * len(self.spans)
        self.overflow = False

    def fill(self) -> None:
        """Parse every run into the buffer, in batches of about CHUNK bytes of text."""
        first, size = 0, 0
        for i, (start, end) in enumerate(self.spans):
            if end - start > CHUNK:
                self._batch(first, i)
                self._big(i)
                first, size = i + 1, 0
                continue
            size += end - start
            if size > CHUNK:
                self._batch(first, i + 1)
                first, size = i + 1, 0
        self._batch(first, len(self.spans))

    def _put(self, lo: int, hi: int, values) -> None:
        """Store the numbers of runs lo..hi-1 (None: they are not clean)."""
        if values is None:
            self.clean[lo:hi] = [False] * (hi - lo)
            return
        if not np.isfinite(values).all():
            self.overflow = True  # a number beyond the doubles: orjson refuses the document
        self.buffer[self.offsets[lo]:self.offsets[hi]] = values

    def _batch(self, lo: int, hi: int) -> None:
        if lo >= hi:
            return
        texts = [self.data[s:e] for s, e in self.spans[lo:hi]]
        values = _numbers(b",".join(texts).translate(None, b"[]"), self.offsets[hi] - self.offsets[lo])
        if values is not None and hi - lo > 1 and values.size and np.abs(values).max() >= _BIG_INT:
            values = None  # parse run by run, as numpy types each run's own list
        if values is not None or hi - lo == 1:
            self._put(lo, hi, values)
            return
        for i, text in enumerate(texts, lo):  # find the culprits one by one
            self._put(i, i + 1, _numbers(text.translate(None, b"[]"), self.offsets[i + 1] - self.offsets[i]))

    def _big(self, i: int) -> None:
        at = self.offsets[i]
        for s, e in _pieces(self.data, *self.spans[i]):
            n = self.data.count(b",", s, e) + 1
            values = _numbers(self.data[s:e].translate(None, b"[]"), n)
            if values is None or at + n > self.offsets[i + 1] or np.abs(values).max() >= _BIG_INT:
                self.clean[i] = False
                return
            self._put_at(at, values)
            at += n
        self.clean[i] = at == self.offsets[i + 1]

    def _put_at(self, at: int, values) -> None:
        if not np.isfinite(values).all():
            self.overflow = True
        self.buffer[at:at + values.size] = values

    def array(self, i: int) -> np.ndarray:
        return self.buffer[self.offsets[i]:self.offsets[i + 1]].reshape(self.shapes[i])


def split_numbers(data: bytes):
    """Split ``data`` into the rest of the document and its numeric arrays.

    Returns
    -------
    text : bytes or None
        ``data`` with each clean numeric array replaced by the JSON string
        ``"\\u0000K"`` (K its index); None when the document should go the
        ordinary route (a backslash, a number beyond the doubles).
    arrays : list of ndarray
        Array K, read-only float64 views of one buffer: shape (n,) for
        ``times``, (n, 3) or (n, 4) for rows, (n, 4, 4) for ``matrix``.  Each
        equals ``numpy.array`` of the list orjson would parse, as float64,
        bit for bit.
    """
    if b"\\" in data:
        return None, []
    runs = _Runs(data)
    runs.fill()
    if runs.overflow:
        return None, []
    runs.buffer.setflags(write=False)
    keep = [i for i, clean in enumerate(runs.clean) if clean]
    bounds = [0] + [p for i in keep for p in runs.spans[i]] + [len(data)]
    between = [data[a:b] for a, b in zip(bounds[::2], bounds[1::2])]  # the text around the arrays (small)
    text = b"".join(_interleave(between, [b'"\\u0000%d"' % k for k in range(len(keep))]))
    buffer, offsets, shapes = runs.buffer, runs.offsets, runs.shapes
    return text, [buffer[offsets[i]:offsets[i + 1]].reshape(shapes[i]) for i in keep]


def _interleave(outer, inner):
    """outer[0], inner[0], outer[1], ..., outer[-1] (len(outer) == len(inner) + 1)."""
    out = [None] * (len(outer) + len(inner))
    out[::2], out[1::2] = outer, inner
    return out
