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

from ..model import UNIT_TOL, Track
from .json_numbers import PLACEHOLDER

__all__ = ["resolve", "build_tracks", "Unusual"]

#: Keys a plain quaternion track may have.
_PLAIN = frozenset(("name", "joint", "parent", "times", "translation", "rotation", "scale"))
_NUMERIC = ("times", "translation", "rotation", "scale", "axisAngle", "matrix")
#: Rows checked per numpy pass (bounds the temporaries).
BLOCK_ROWS = 1 << 20
_DEFAULT = {"translation": np.zeros(3), "rotation": np.array([1.0, 0, 0, 0]), "scale": np.ones(3)}
for _row in _DEFAULT.values():
    _row.setflags(write=False)


class Unusual(Exception):
    """A placeholder where the format has no numeric array: read the document the ordinary way."""


def _index(value):
    if isinstance(value, str) and value[:1] == PLACEHOLDER:
        return int(value[1:])
    return None


def resolve(doc, arrays):
    """The tracks of ``doc`` with their arrays, and a skeleton document for the schema.

    Returns
    -------
    tracks : list
        Each track object with every placeholder replaced by its array.
    cut : dict
        ``doc`` with each array cut to its first two rows as lists (what the
        schema check of the per-track route sees).
    """
    found = 0
    tracks = doc.get("tracks") if isinstance(doc, dict) else None
    if not isinstance(tracks, list):
        tracks = []
    full, cut = [], []
    for raw in tracks:
        if not isinstance(raw, dict):
            full.append(raw)
            cut.append(raw)
            continue
        whole, two = dict(raw), dict(raw)
        for key in _NUMERIC:
            i = _index(raw.get(key))
            if i is not None:
                whole[key], two[key] = arrays[i], arrays[i][:2].tolist()
                found += 1
        euler = raw.get("euler")
        i = _index(euler.get("degrees")) if isinstance(euler, dict) else None
        if i is not None:
            whole["euler"] = dict(euler, degrees=arrays[i])
            two["euler"] = dict(euler, degrees=arrays[i][:2].tolist())
            found += 1
        full.append(whole)
        cut.append(two)
    if found != len(arrays):
        raise Unusual
    return full, (dict(doc, tracks=cut) if isinstance(doc, dict) and "tracks" in doc and tracks else doc)


def _plain(raw) -> bool:
    return (raw.keys() <= _PLAIN and isinstance(raw.get("times"), np.ndarray)
            and all(isinstance(raw.get(k, np.empty(0)), np.ndarray) for k in _DEFAULT))


def _quiet(group, raws) -> list:
    """Which tracks of ``group`` (indices into ``raws``, all plain) the per-track checks pass without a word."""
    times = [raws[i]["times"] for i in group]
    counts = np.array([t.size for t in times])
    ok = np.ones(len(group), bool)
    for k, i in enumerate(group):  # one row or one per key (the shapes are the keys' own)
        n = times[k].size
        ok[k] = all(len(raws[i][ch]) in (1, n) for ch in _DEFAULT if ch in raws[i])
    starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
    t = np.concatenate(times)
    back = np.zeros(t.size, bool)
    back[1:] = t[1:] <= t[:-1]
    back[starts] = False  # the first key of each track has no predecessor
    ok &= ~np.logical_or.reduceat(back, starts)
    for ch, bad_row in (("rotation", _bad_quaternions), ("scale", _zero_rows)):
        rows = [raws[i][ch] for i in group if ch in raws[i]]
        if not rows:
            continue
        has = np.array([ch in raws[i] for i in group])
        sizes = np.array([len(r) for r in rows])
        bad = np.logical_or.reduceat(bad_row(np.concatenate(rows)), np.concatenate(([0], np.cumsum(sizes)[:-1])))
        ok[has] &= ~bad
    return ok.tolist()


def _bad_quaternions(q):
    """Rows the model would refuse or normalise (its own length formula, so the verdicts agree)."""
    big = np.abs(q).max(axis=1)
    scaled = q / np.where(big > 0, big, 1.0)[:, None]
    with np.errstate(over="ignore"):
        norm = big * np.linalg.norm(scaled, axis=1)
    return (norm < 1e-12) | (np.abs(norm - 1.0) > UNIT_TOL)


def _zero_rows(s):
    return np.any(s == 0, axis=1)


def _channel(raw, ch: str, n: int) -> np.ndarray:
    rows = raw.get(ch, _DEFAULT[ch])
    if rows.ndim == 1:
        rows = rows[None]
    if len(rows) == n:
        return rows
    out = np.repeat(rows, n, axis=0)
    out.setflags(write=False)
    return out


def build_tracks(raws, per_track) -> list:
    """Tracks of the resolved track objects ``raws``, in order; ``per_track(raw, i)`` builds the others."""
    plain = [i for i, raw in enumerate(raws) if _plain(raw)]
    quiet = [False] * len(raws)
    group, rows = [], 0
    for i in plain + [None]:
        if i is not None:
            group.append(i)
            rows += raws[i]["times"].size
        if group and (i is None or rows >= BLOCK_ROWS):
            for j, ok in zip(group, _quiet(group, raws)):
                quiet[j] = ok
            group, rows = [], 0
    tracks = []
    for i, raw in enumerate(raws):
        if not quiet[i]:
            tracks.append(per_track(raw, i))
            continue
        n = raw["times"].size
        tracks.append(Track.from_checked(raw["name"], raw["times"], _channel(raw, "translation", n),
                                         _channel(raw, "rotation", n), _channel(raw, "scale", n),
                                         joint=raw.get("joint"), parent=raw.get("parent")))
    return tracks
