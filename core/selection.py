"""What a ``select`` pattern matches: ``PATH`` globs, ``PATH[JOINT]`` for a SkelAnimation joint, ``PATH/**`` for a subtree.

Patterns are fnmatch globs on track names (prim paths; ``*`` also crosses
``/``), extended in two ways:

* ``PATH[JOINT]`` -- a track of a SkelAnimation (``name`` PATH, ``joint``
  JOINT): PATH and JOINT are globs, JOINT matched against the joint's full
  path (``hip/knee``) or its last element (``knee``).  A track without a
  joint is matched against the whole pattern as a glob, so ``[12]`` keeps
  its character-class meaning there.
* ``PATH/**`` -- the prim PATH itself and every prim below it.

:func:`keybake.formats.select_tracks` applies them (the one place a
selection is judged); :func:`prim_globs` is what a reader that skips
unselected prims is given, so it never skips a prim a pattern can match.
"""
from __future__ import annotations

import fnmatch
import re

__all__ = ["track_matches", "prim_globs", "split_joint"]

#: ``PATH[JOINT]``: the last bracket group, holding no ``[`` or ``]`` itself, at the end.
_JOINT = re.compile(r"^(?P<path>.+?)\[(?P<joint>[^\[\]]+)\]$")


def split_joint(pattern: str):
    """``("/Anim", "knee")`` for ``/Anim[knee]``; ``(pattern, None)`` otherwise."""
    m = _JOINT.match(pattern)
    return (m.group("path"), m.group("joint")) if m else (pattern, None)


def _name_matches(name: str, pattern: str) -> bool:
    if pattern.endswith("/**"):
        root = pattern[:-3]
        return fnmatch.fnmatchcase(name, root) or fnmatch.fnmatchcase(name, root + "/*")
    return fnmatch.fnmatchcase(name, pattern)


def track_matches(name: str, joint: str | None, pattern: str) -> bool:
    """Whether the track ``name`` (``joint`` for a SkelAnimation joint, else None) is selected by ``pattern``."""
    path, joint_glob = split_joint(pattern)
    if joint is not None and joint_glob is not None:
        return _name_matches(name, path) and (fnmatch.fnmatchcase(joint, joint_glob)
                                              or fnmatch.fnmatchcase(joint.rsplit("/", 1)[-1], joint_glob))
    return _name_matches(name, pattern)


def prim_globs(patterns) -> list:
    """Plain prim-path globs covering every prim ``patterns`` can select (for readers that pre-filter)."""
    out = []
    for pattern in patterns:
        path, joint_glob = split_joint(pattern)
        candidates = [pattern] + ([path] if joint_glob is not None else [])
        for c in candidates:
            out.extend([c[:-3], c[:-3] + "/*"] if c.endswith("/**") else [c])
    return list(dict.fromkeys(out))
