"""Track names as USD prim paths, checked before anything is written.

A track's ``name`` becomes a prim path and a SkelAnimation's ``joint`` a
token in its ``joints`` array.  Both are checked for the whole animation
first, so a bad name is refused before any output is touched, and two tracks
that would land on one prim are refused instead of merged:

* a name must be an absolute prim path exactly as USD spells it
  (``/World/Arm``): no relative names, no property paths (``/A.b``), no
  variant selections (``/World{v=a}Arm``), nothing USD's parser would cut
  short or change (``/A\\nB`` parses as ``/A``);
* one path is either a transform track or a SkelAnimation, not both;
* a joint is a non-empty path token (``Hip/Knee``) as UsdSkel requires,
  unique within its SkelAnimation.
"""
from __future__ import annotations

from pxr import Sdf

from ...errors import KeybakeError

__all__ = ["prim_path", "check_joint", "group_tracks", "usda_string"]


def _parses_exactly(text: str) -> bool:
    """Whether ``text`` is a path string USD reads back as exactly ``text``."""
    ok = Sdf.Path.IsValidPathString(text)
    if isinstance(ok, tuple):  # (False, reason): truthy, so look inside
        ok = ok[0]
    if not ok:
        return False
    return Sdf.Path(text).pathString == text


def prim_path(track) -> Sdf.Path:
    """The absolute prim path of ``track.name``, or a KeybakeError naming the track."""
    name = track.name
    if not isinstance(name, str) or not _parses_exactly(name):
        raise KeybakeError(f"expected a USD prim path like /World/Arm as the track name, got {name!r}",
                           track=track.label)
    p = Sdf.Path(name)
    if not p.IsAbsolutePath() or p == Sdf.Path.absoluteRootPath:
        raise KeybakeError(f"expected an absolute USD prim path like /World/Arm as the track name, got {name!r}",
                           track=track.label)
    if not p.IsPrimPath() or p.ContainsPrimVariantSelection():
        raise KeybakeError(f"expected a USD prim path (names joined by '/', no '.', '{{' or '['), got {name!r}",
                           track=track.label)
    return p


def check_joint(track) -> str:
    """``track.joint`` if UsdSkel can carry it as a joint path token."""
    joint = track.joint
    if not isinstance(joint, str) or not joint or not _parses_exactly(joint) or not Sdf.Path(joint).IsPrimPath():
        raise KeybakeError(f"expected a joint path like Hip/Knee, got {joint!r}", track=track.label)
    return joint


def group_tracks(tracks) -> tuple[dict, dict]:
    """Check every name; return ``({path: track}, {path: [joint tracks]})`` in input order.

    Raises
    ------
    KeybakeError
        An invalid name or joint, a transform track and a SkelAnimation on
        one path, or a joint given twice in one SkelAnimation.
    """
    xforms: dict = {}
    skels: dict = {}
    for track in tracks:
        path = prim_path(track)
        if track.joint is None:
            if path in xforms:
                raise KeybakeError(f"expected one track per prim, got two for {path}", track=track.label)
            xforms[path] = track
            continue
        check_joint(track)
        group = skels.setdefault(path, [])
        if any(t.joint == track.joint for t in group):
            raise KeybakeError(f"expected each joint once per SkelAnimation, got {track.joint!r} twice",
                               track=track.label)
        group.append(track)
    for path in xforms.keys() & skels.keys():
        raise KeybakeError(f"expected a prim to be a transform track or a SkelAnimation, got both at {path}",
                           track=str(path))
    return xforms, skels


_ESCAPES = {"\\": "\\\\", '"': '\\"', "\n": "\\n", "\r": "\\r", "\t": "\\t"}


def usda_string(text: str) -> str:
    """``text`` as a double-quoted ``.usda`` string (backslash escapes; control characters as ``\\xHH``)."""
    out = []
    for ch in text:
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\x{ord(ch):02x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'
