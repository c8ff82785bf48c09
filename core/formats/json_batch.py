"""Building the tracks of a keybake JSON document in bulk (the fast route of :func:`loads_json`).

The per-track route (:func:`keybake.formats.json_format.animation_from_dict`)
converts and checks each track on its own; with 100,000 tracks the per-track
Python dominates.  Here the numeric arrays come already parsed
(:mod:`keybake.formats.json_numbers`), and the checks a plain quaternion
track needs -- strictly increasing times, one row or one per key,
quaternion lengths, zero scales -- run vectorised over the keys of many
tracks at once.  A track that passes is built by :meth:`Track.from_checked`;
a track with anything to say (an error, a warning) or any other form
(Euler angles, axis-angle, matrices, values orjson had to parse) goes the
per-track route, in document order, so every message and warning is the one
that route gives.
"""
from __future__ import annotations

import numpy as np

from ..model import UNIT_TOL, Track, quaternion_lengths
from .json_numbers import PLACEHOLDER

__all__ = ["resolve", "build_tracks", "Unusual"]

#: Keys a plain quaternion track may have.
_PLAIN = frozenset(("name", "joint", "parent", "times", "translation", "rotation", "scale"))
_NAMES = frozenset(("name", "joint", "parent"))
_NUMERIC = ("times", "translation", "rotation", "scale", "axisAngle", "matrix")
#: Rows checked per numpy pass (bounds the temporaries).
BLOCK_ROWS = 1 << 16
#: Arrays shorter than this are checked concatenated with their neighbours; longer ones in blocks.
SHORT_ROWS = 1 << 12
_DEFAULT = {"translation": np.zeros(3), "rotation": np.array([1.0, 0, 0, 0]), "scale": np.ones(3)}
for _row in _DEFAULT.values():
    _row.setflags(write=False)


class Unusual(Exception):
    """A placeholder where the format has no numeric array: read the document the ordinary way."""


def _cut(value):
    """What the per-track route's skeleton keeps of a track value: two rows of an array or list."""
    if isinstance(value, np.ndarray):
        return value[:2].tolist()
    return value[:2] if isinstance(value, list) else value


def _euler(euler, arrays):
    """(resolved, cut, placeholders) of a track's ``euler`` object."""
    degrees = euler.get("degrees")
    if isinstance(degrees, str) and degrees[:1] == PLACEHOLDER:
        degrees = arrays[int(degrees[1:])]
        return dict(euler, degrees=degrees), dict(euler, degrees=degrees[:2].tolist()), 1
    return euler, (dict(euler, degrees=degrees[:2]) if isinstance(degrees, list) else euler), 0


def _track(raw, arrays, seen):
    """(resolved, cut, shape key or None, placeholders) of one track object."""
    whole, key, found = {}, [], 0
    for k, v in raw.items():
        part = None
        if type(v) is str and v[:1] == PLACEHOLDER and k in _NUMERIC:
            v = arrays[int(v[1:])]
            found += 1
            part = (k, 0)  # a clean array of the key's own shape: valid whatever its numbers
        elif type(v) is str and v and k in _NAMES:
            part = (k, 1)  # a non-empty string is all the schema asks of these
        elif k == "euler" and isinstance(v, dict):
            v, _, n = _euler(v, arrays)
            found += n
        if key is not None:
            key = None if part is None else key + [part]
        whole[k] = v
    key = None if key is None else tuple(key)
    if key is not None and key in seen:
        return whole, whole, key, found  # its shape is validated with an earlier track: never looked at
    if key is not None:
        seen.add(key)
    cut = {k: _cut(v) for k, v in whole.items()}
    if isinstance(raw.get("euler"), dict):
        cut["euler"] = _euler(raw["euler"], arrays)[1]
    return whole, cut, key, found


def resolve(doc, arrays):
    """The tracks of ``doc`` with their arrays, a skeleton document for the schema, and shape keys.

    Returns
    -------
    tracks : list
        Each track object with every placeholder replaced by its array.
    cut : dict
        The skeleton the per-track route's schema check sees: ``doc`` with
        each track array cut to two rows, as lists.
    keys : list
        Per track, a shape key for the schema check (names and arrays
        only), or None to let it compute one.
    plain : list of bool
        Per track, whether it has only names and clean arrays of times,
        translation, rotation and scale (see :func:`build_tracks`).
    """
    tracks = doc.get("tracks")
    if not isinstance(tracks, list) or not tracks:
        if arrays:
            raise Unusual
        return tracks, doc, None, []  # no tracks, or not a list (the schema check refuses that first)
    full, cut, keys, plain, found, seen = [], [], [], [], 0, set()
    for raw in tracks:
        if isinstance(raw, dict):
            whole, two, key, n = _track(raw, arrays, seen)
        else:
            whole, two, key, n = raw, raw, None, 0
        full.append(whole)
        cut.append(two)
        keys.append(key)
        plain.append(key is not None and "times" in whole and whole.keys() <= _PLAIN)
        found += n
    if found != len(arrays):
        raise Unusual  # a numeric array where the format has none: the per-track route words it
    return full, dict(doc, tracks=cut), keys, plain


def _starts(sizes) -> np.ndarray:
    return np.concatenate(([0], np.cumsum(sizes)[:-1])).astype(np.intp)


def _flags(arrays, bad, overlap: int = 0) -> np.ndarray:
    """Per array, whether ``bad`` (rows -> bool per row) finds a bad row in it.

    Short arrays are concatenated and judged by one call; long ones (at
    least :data:`SHORT_ROWS`) in blocks of :data:`BLOCK_ROWS` rows, so the
    temporaries stay small.  ``overlap``: rows a block shares with the
    previous one (1 for a test between neighbours, whose first row is never bad).
    """
    out = np.zeros(len(arrays), bool)
    short = [k for k, a in enumerate(arrays) if len(a) < SHORT_ROWS]
    if short:
        rows = [arrays[k] for k in short]
        starts = _starts([len(a) for a in rows])
        out[short] = np.logical_or.reduceat(bad(np.concatenate(rows), starts), starts)
    for k, a in enumerate(arrays):
        if len(a) >= SHORT_ROWS:
            out[k] = any(bad(a[max(at - overlap, 0):at + BLOCK_ROWS], np.zeros(1, np.intp)).any()
                         for at in range(0, len(a), BLOCK_ROWS))
    return out


def _backwards(t, starts):
    """Per key, whether it is not after its predecessor in the same track (``starts``: each track's first)."""
    back = np.zeros(t.size, bool)
    back[1:] = t[1:] <= t[:-1]
    back[starts] = False
    return back


def _group(group, raws) -> dict:
    """The tracks of ``group`` (indices into ``raws``, all plain) that the per-track checks pass without a word.

    Checked together: times strictly increasing, one row or one per key,
    quaternion lengths within the unit tolerance, no zero scale.  Single
    rows and absent channels are broadcast by one ``numpy.repeat`` per channel.
    """
    times = [raws[i]["times"] for i in group]
    ns = [t.size for t in times]
    ok = np.array([all(len(raws[i][ch]) in (1, n) for ch in _DEFAULT if ch in raws[i]) for i, n in zip(group, ns)])
    ok &= ~_flags(times, _backwards, overlap=1)
    channels = {}
    for ch, bad_row in (("translation", None), ("rotation", _bad_quaternions), ("scale", _zero_rows)):
        rows = [raws[i].get(ch) for i in group]
        given = [r for r in rows if r is not None]
        if bad_row is not None and given:
            ok[np.array([r is not None for r in rows])] &= ~_flags(given, bad_row)
        channels[ch] = _broadcast(rows, ns, _DEFAULT[ch])
    return {i: Track.from_checked(raws[i]["name"], times[k], channels["translation"][k], channels["rotation"][k],
                                  channels["scale"][k], joint=raws[i].get("joint"), parent=raws[i].get("parent"))
            for k, i in enumerate(group) if ok[k]}


def _broadcast(rows, ns, default) -> list:
    """Each track's channel as n rows: given rows as they are, one row or none (the default) repeated."""
    out = list(rows)
    short = [k for k, (r, n) in enumerate(zip(rows, ns)) if r is None or (len(r) == 1 and n != 1)]
    if not short:
        return out
    single = np.concatenate([default[None] if rows[k] is None else rows[k] for k in short])
    counts = [ns[k] for k in short]
    full = np.repeat(single, counts, axis=0)
    full.setflags(write=False)
    for k, at, n in zip(short, _starts(counts).tolist(), counts):
        out[k] = full[at:at + n]
    return out


def _bad_quaternions(q, starts=None):
    """Rows the model would refuse or normalise (its own length function, so the verdicts agree)."""
    norm = quaternion_lengths(q)[1]
    return (norm < 1e-12) | (np.abs(norm - 1.0) > UNIT_TOL)


def _zero_rows(s, starts=None):
    return np.any(s == 0, axis=1)


def build_tracks(raws, plain, per_track) -> list:
    """The tracks of the resolved track objects ``raws``, in document order.

    ``plain[i]``: track i has only a name (joint, parent) and clean arrays of
    times, translation, rotation (quaternions), scale.  Plain tracks are
    checked in groups of about :data:`BLOCK_ROWS` keys; the others, and
    every plain track with anything to say, are built by ``per_track(raw, i)``
    in order, so errors and warnings come as that route gives them.
    """
    built, group, rows = {}, [], 0
    for i in [i for i, p in enumerate(plain) if p] + [None]:
        if i is not None:
            group.append(i)
            rows += raws[i]["times"].size
        if group and (i is None or rows >= BLOCK_ROWS):
            built.update(_group(group, raws))
            group, rows = [], 0
    return [built[i] if i in built else per_track(raw, i) for i, raw in enumerate(raws)]
