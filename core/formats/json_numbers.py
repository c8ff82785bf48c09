"""The numeric arrays of a keybake JSON document, parsed from its bytes into numpy.

orjson (like any JSON parser) makes a Python list per row and a Python float
per number: about 6x the size of the file before numpy sees a number.  Here
the arrays that hold the numbers (``"times"``, ``"translation"``,
``"rotation"``, ``"scale"``, ``"degrees"``, ``"axisAngle"``, ``"matrix"``) are
found in the bytes, checked to be plain JSON numbers in exactly the shape the
format gives them, and parsed with numpy straight into one float64 buffer per
key.  The rest of the document, each such array replaced by a placeholder
string, is small and is parsed by orjson as usual (:func:`split_numbers`).

Nothing here decides validity: a value that is not plainly a clean array of
JSON numbers (a ``true``, a leading zero, ``-0`` or a 19-digit integer, which
``numpy.array`` of the parsed list would type differently, a number too large
for a double, a backslash anywhere in the document) is either left in the
text for orjson, or the whole document is handed back to the ordinary route,
so every message stays the one that route gives.

Conventions: rows as in the file (quaternions w, x, y, z; matrices row-major).
"""
from __future__ import annotations

import re
import warnings

import numpy as np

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
#: digits -> 0, E -> e, whitespace -> space
_ONE = bytes.maketrans(b"0123456789E\t\n\r", b"0000000000e   ")
#: the digit 0 -> z (to see leading zeros), other digits -> 0
_ZERO = bytes.maketrans(b"0123456789E", b"z000000000e")
#: A leading zero (01, -00), or the integer -0 (numpy makes +0.0 of the parsed int), as spelled
#: through _ZERO without whitespace, with a comma added at both ends.
_ZERO_BAD = (b",z0", b",zz", b",-z0", b",-zz", b",-z,")
#: An integer of 19 digits or more (it may lie beyond int64, which numpy types differently).
_LONG = b"0" * 19
_LONG_INT = re.compile(rb"[, ]-?0{19,}[, ]")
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
    """The ``count`` JSON numbers separated by commas in ``text``, or None if it is anything else."""
    one = text.translate(_ONE)
    if one.count(b".") != one.count(b"0.0") or one.count(b"+") != one.count(b"e+"):
        return None  # a long number, a dot without digits on both sides, a '+' outside an exponent
    if _LONG in one and _LONG_INT.search(b"," + one + b","):
        return None
    zero = b"," + text.translate(_ZERO, b" \t\n\r") + b","  # "0 1" becomes "01": refused, as it should be
    if any(bad in zero for bad in _ZERO_BAD):
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        try:  # numpy's strtod is correctly rounded, as orjson's parser is
            values = np.fromstring(text, sep=",")
        except (ValueError, DeprecationWarning):  # a token numpy cannot read: not clean
            return None
    return values if values.size == count else None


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
    """The array shape of a run of ``key`` whose brackets and commas are ``skeleton``, or None."""
    shape = cache.get((key, skeleton), False)
    if shape is False:
        width = WIDTH[key]
        rows = _rows(skeleton, width)
        shape = None if rows is None else (rows,) if width == 0 else (rows, 4, 4) if width == 16 else (rows, width)
        if len(skeleton) < 256:  # short runs repeat (tracks of equal length); long ones are seen once
            cache[(key, skeleton)] = shape
    return shape


def _size(shape: tuple) -> int:
    n = 1
    for d in shape:
        n *= d
    return n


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
            shape = _shape(m.group(1), skeleton)
            if shape is None:  # not the shape this key has: left to orjson and the schema
                continue
            self.spans.append((start, end))
            self.shapes.append(shape)
            self.offsets.append(total)
            total += _size(shape)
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
            if values is None or at + n > self.offsets[i + 1]:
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
    view = memoryview(data)
    parts, arrays, pos = [], [], 0
    for i, (s, e) in enumerate(runs.spans):
        if not runs.clean[i]:
            continue
        parts += [view[pos:s], b'"\\u0000%d"' % len(arrays)]
        arrays.append(runs.array(i))
        pos = e
    parts.append(view[pos:])
    return b"".join(parts), arrays
