"""Immutable data model: :class:`Track` and :class:`Animation`.

Conventions
-----------
* Times are USD time codes (``timeCodesPerSecond`` per second).
* ``rotation`` is a unit quaternion, w first: shape (n, 4).
* The local transform of a key is T · R · S for column vectors
  (scale first, then rotate, then translate).
* Arrays are read-only numpy arrays; functions return new objects
  (``dataclasses.replace`` or :meth:`Track.with_keys`).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from .errors import KeybakeError, warn

__all__ = ["Track", "Animation", "EULER_ORDERS", "SPACES", "track_euler"]

#: What a track's keys are relative to: its parent prim (as read) or the world.
SPACES = ("local", "world")
#: USD rotate-op orders. rotateXYZ rotates about X first: R = Rz·Ry·Rx.
EULER_ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
#: Quaternion lengths further than this from 1 are normalised with a warning.
UNIT_TOL = 1e-6


def _channel_error(what: str, label: str, channel: str, key: int | None = None) -> KeybakeError:
    return KeybakeError(what, track=label, channel=channel, key=key)


def _num(x) -> str:
    """Shortest text that round-trips (12, 0.1, 1.8446744073709552e+19)."""
    text = repr(float(x))
    return text[:-2] if text.endswith(".0") else text


def _first(mask) -> int:
    return int(np.flatnonzero(mask)[0])


def _frozen(a, shape_tail: tuple[int, ...], n: int, name: str, label: str) -> np.ndarray:
    # read-only float64 input can be shared safely; anything else is copied
    shared = isinstance(a, np.ndarray) and a.dtype == np.float64 and not a.flags.writeable
    arr = a if shared else np.array(a, dtype=np.float64)
    if arr.ndim == len(shape_tail):
        arr = arr[None]
    if arr.ndim != 1 + len(shape_tail) or arr.shape[1:] != shape_tail:
        raise _channel_error(f"expected rows of {shape_tail[0]} numbers, got shape {arr.shape}", name, label)
    if arr.shape[0] == 1 and n != 1:
        arr = np.repeat(arr, n, axis=0)
    if arr.shape[0] != n:
        raise _channel_error(f"expected {n} rows (one per key time) or 1, got {arr.shape[0]}", name, label)
    finite = np.isfinite(arr).all(axis=1)
    if not finite.all():
        raise _channel_error("expected finite numbers, got NaN or Inf", name, label, _first(~finite))
    if arr.flags.writeable:
        arr.setflags(write=False)
    return arr


def quaternion_lengths(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lengths of quaternions without overflow or underflow, and the rows scaled by their largest component.

    Parameters
    ----------
    q : ndarray, shape (n, 4)
        Finite quaternions (any order of components).

    Returns
    -------
    scaled : ndarray, shape (n, 4)
        Each row divided by its largest absolute component (a zero row as is).
    length : ndarray, shape (n,)
        Euclidean length of each row; inf for a length beyond the doubles.
        :class:`Track` refuses a length below 1e-12 and normalises one
        further than :data:`UNIT_TOL` from 1 (readers checking in bulk use
        this same function, so their verdicts agree bit for bit).
    """
    big = np.abs(q).max(axis=1)
    scaled = q / np.where(big > 0, big, 1.0)[:, None]
    with np.errstate(over="ignore"):  # a length beyond the doubles is reported as inf, then normalised
        return scaled, big * np.linalg.norm(scaled, axis=1)


@dataclass(frozen=True, eq=False)
class Track:
    """Keyed local transforms of one prim or joint.

    Parameters
    ----------
    name : str
        Identity: the prim path (USD), or the SkelAnimation's path for joints.
    times : array_like, shape (n,)
        Strictly increasing key times in time codes.
    translation : array_like, shape (n, 3) or (3,)
    rotation : array_like, shape (n, 4) or (4,)
        Unit quaternions, w first.
    scale : array_like, shape (n, 3) or (3,)
    joint : str, optional
        Joint path inside a UsdSkelAnimation.
    parent : str, optional
        Name of the parent track.
    euler : array_like, shape (n, 3), optional
        Authored Euler angles in degrees, listed x, y, z whatever the order,
        when the rotation came from one rotate op / an ``euler`` channel.
        They keep multi-turn spins that quaternions cannot.
    euler_order : str, optional
        One of :data:`EULER_ORDERS` (or ``"X"``, ``"Y"``, ``"Z"`` for a
        single-axis op, whose other two angles are zero).
    source : str
        How the rotation was given ("quaternion", "euler", "axisAngle",
        "matrix", or a USD op description); informational.
    origin : object, optional
        The source's own evaluation of this track (``--method source``), set
        by readers whose format defines how it plays between keys (USD, glTF):
        an object with ``evaluate(times) -> (translation (m, 3), rotation
        (m, 4) w first, scale (m, 3))`` at any time codes.  It must be
        picklable (hold a file path, not an open stage).  None for JSON,
        whose source interpolation is slerp.

    baked : bool, init-only
        True for sampled output (:meth:`with_keys`): interpolating a scale
        flip (1 → −1) or a grow-in passes through 0, which is refused in
        keys but is a valid sample.

    Single-row channels are broadcast to n rows.
    """

    name: str
    times: np.ndarray
    translation: np.ndarray = None
    rotation: np.ndarray = None
    scale: np.ndarray = None
    joint: str | None = None
    parent: str | None = None
    euler: np.ndarray | None = None
    euler_order: str | None = None
    source: str = "quaternion"
    origin: Any = field(default=None, compare=False, repr=False)
    baked: dataclasses.InitVar[bool] = False

    def __post_init__(self, baked=False):
        times = np.array(self.times, dtype=np.float64).reshape(-1)
        label = self.label
        if times.size == 0:
            raise _channel_error("expected at least one key time, got none", label, "times")
        if not np.all(np.isfinite(times)):
            raise _channel_error("expected finite numbers, got NaN or Inf", label, "times", _first(~np.isfinite(times)))
        bad = np.flatnonzero(times[1:] <= times[:-1])
        if bad.size:
            i = int(bad[0])
            raise _channel_error(
                f"expected strictly increasing times, got {_num(times[i + 1])} after {_num(times[i])}", label, "times", i + 1)
        times.setflags(write=False)
        n = times.size
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        set_("times", times)
        set_("translation", _frozen(np.zeros(3) if self.translation is None else self.translation, (3,), n, label, "translation"))
        set_("rotation", _frozen(np.array([1.0, 0, 0, 0]) if self.rotation is None else self.rotation, (4,), n, label, "rotation"))
        set_("scale", _frozen(np.ones(3) if self.scale is None else self.scale, (3,), n, label, "scale"))
        self._check_rotation_and_scale(zero_scale_ok=baked)
        if self.euler is not None:
            if self.euler_order is None:
                raise KeybakeError("euler angles given without an order", track=label)
            set_("euler", _frozen(self.euler, (3,), n, label, "euler"))

    def _check_rotation_and_scale(self, zero_scale_ok: bool = False) -> None:
        scaled, norm = quaternion_lengths(self.rotation)
        if np.any(norm < 1e-12):
            i = _first(norm < 1e-12)
            raise _channel_error(f"expected a non-zero quaternion, got length {norm[i]:.3g}", self.label, "rotation", i)
        off = np.abs(norm - 1.0) > UNIT_TOL
        if np.any(off):
            i = _first(off)
            warn(f"non-unit quaternion (length {norm[i]:.9g}) normalised"
                 f"{f' (and {off.sum() - 1} more)' if off.sum() > 1 else ''}", track=self.label,
                 channel="rotation", key=i)
            rot = scaled / np.linalg.norm(scaled, axis=1)[:, None]
            rot.setflags(write=False)
            object.__setattr__(self, "rotation", rot)
        zero = np.any(self.scale == 0, axis=1)
        if np.any(zero) and not zero_scale_ok:
            raise _channel_error(f"expected a non-zero scale, got {self.scale[_first(zero)].tolist()}", self.label, "scale", _first(zero))

    @property
    def label(self) -> str:
        """Human-readable identity: ``name`` or ``name[joint]``."""
        return f"{self.name}[{self.joint}]" if self.joint else self.name

    @property
    def key_count(self) -> int:
        return int(self.times.size)

    @classmethod
    def from_computed(cls, like: "Track", times, translation, rotation, scale, euler=None) -> "Track":
        """A copy of ``like`` carrying keys the library computed and checked itself.

        The fast path for baked output (``resample`` with a method whose
        output is trusted): the per-track validation of the constructor is
        skipped, so the caller guarantees

        * ``times`` (n,) read-only float64, finite, strictly increasing;
        * ``translation`` (n, 3), ``rotation`` (n, 4) unit quaternions w first,
          ``scale`` (n, 3) without a zero row: read-only float64, finite;
        * ``euler`` (n, 3) degrees in ``like.euler_order``, or None.

        Anything else must go through :meth:`with_keys`, which checks.
        Identity, parent, source and origin of ``like`` are kept.
        """
        new = object.__new__(cls)
        for f in dataclasses.fields(like):
            object.__setattr__(new, f.name, getattr(like, f.name))
        for k, v in (("times", times), ("translation", translation), ("rotation", rotation), ("scale", scale),
                     ("euler", euler), ("euler_order", like.euler_order if euler is not None else None)):
            object.__setattr__(new, k, v)
        return new

    @classmethod
    def from_checked(cls, name: str, times, translation, rotation, scale, *, joint: str | None = None,
                     parent: str | None = None) -> "Track":
        """A quaternion track from key arrays a reader has already validated in bulk.

        The fast path of a reader that checks all its tracks' keys at once
        (the JSON reader: every track's times, rows and quaternion lengths
        in one vectorised pass, then this per track).  The constructor's
        per-track checks are skipped, so the caller guarantees what they
        would have found, with nothing to warn about:

        * ``times`` (n,) read-only float64, n >= 1, finite, strictly increasing;
        * ``translation`` (n, 3), ``rotation`` (n, 4) w first with every
          length within :data:`UNIT_TOL` of 1 (kept as given, not
          normalised), ``scale`` (n, 3) without a zero: read-only float64,
          finite, already broadcast to n rows.

        The result equals ``Track(name, times, translation, rotation, scale,
        joint=joint, parent=parent)`` with ``source="quaternion"``.
        """
        new = object.__new__(cls)
        new.__dict__.update(name=name, times=times, translation=translation, rotation=rotation, scale=scale,
                            joint=joint, parent=parent, euler=None, euler_order=None, source="quaternion",
                            origin=None)
        return new

    def with_keys(self, times, translation, rotation, scale, euler=None) -> "Track":
        """A copy carrying new keys (identity, parent and source kept).

        ``euler`` angles keep the track's Euler order (XYZ if it had none).
        """
        return dataclasses.replace(
            self, times=times, translation=translation, rotation=rotation, scale=scale, baked=True,
            # angles derived from quaternions (no authored order) are XYZ, as
            # track_euler derives them
            euler=euler, euler_order=(self.euler_order or "XYZ") if euler is not None else None,
        )


def track_euler(track: Track) -> tuple[np.ndarray, str]:
    """The Euler keys of ``track``: authored, else derived from its quaternions.

    Returns
    -------
    degrees : ndarray, shape (n, 3)
        Listed x, y, z whatever the order.  Authored angles are returned as
        they are (multi-turn spins kept); derived ones are
        :func:`~keybake.euler.euler_from_quat_filtered` in XYZ order: key by
        key the equivalent triple nearest the previous one (the
        (a+180, 180-b, c+180) twin and ±360° per axis), so consecutive keys
        never jump between equivalent solutions (issue 9 §5).
    order : str
        The track's ``euler_order`` if it has authored angles, else ``"XYZ"``.
    """
    if track.euler is not None:
        return track.euler, track.euler_order
    from .euler import euler_from_quat_filtered  # euler.py imports this module

    return euler_from_quat_filtered(track.rotation, "XYZ"), "XYZ"


@dataclass(frozen=True, eq=False)
class Animation:
    """Timing metadata plus a tuple of tracks.

    Parameters
    ----------
    tracks : sequence of Track
        Names (with joints) must be unique.
    time_codes_per_second : float
    frames_per_second : float
    start_time_code, end_time_code : float, optional
    metadata : mapping
        Extra stage metadata carried to the output (``upAxis``,
        ``metersPerUnit``); keys are USD metadata names.
    source_path : str, optional
        The file this came from (a USD overlay sublayers it).
    space : {"local", "world"}
        What the tracks' keys are: local transforms (relative to the parent
        prim, as read) or world transforms (:func:`keybake.world`), which a
        USD writer authors under ``!resetXformStack!``.
    """

    tracks: tuple = ()
    time_codes_per_second: float = 24.0
    frames_per_second: float = 24.0
    start_time_code: float | None = None
    end_time_code: float | None = None
    metadata: Mapping[str, Any] = field(default_factory=dict)
    source_path: str | None = None
    space: str = "local"

    def __post_init__(self):
        if self.space not in SPACES:
            raise KeybakeError(f"expected one of {', '.join(SPACES)}, got {self.space!r}", param="space")
        tracks = tuple(self.tracks)
        object.__setattr__(self, "tracks", tracks)
        object.__setattr__(self, "metadata", dict(self.metadata))
        # WHERE is the field's name in the files (USD layer metadata, keybake JSON)
        for attr, field in (("time_codes_per_second", "timeCodesPerSecond"), ("frames_per_second", "framesPerSecond")):
            value = getattr(self, attr)
            if not (np.isfinite(value) and value > 0):
                raise KeybakeError(f"expected a positive number, got {value:g}", where=field)
        seen = set()
        for t in tracks:
            if t.label in seen:
                raise KeybakeError(f"duplicate track {t.label!r}: expected unique track names", track=t.label)
            seen.add(t.label)

    def replace(self, **changes) -> "Animation":
        return dataclasses.replace(self, **changes)

    def track(self, label: str) -> Track:
        """The track whose label (``name`` or ``name[joint]``) is given."""
        for t in self.tracks:
            if t.label == label:
                return t
        raise KeybakeError(f"no track {label!r}; expected one of {[t.label for t in self.tracks]}")

    def key_time_range(self) -> tuple[float, float]:
        """Earliest and latest key over all tracks."""
        if not self.tracks:
            return 0.0, 0.0
        return (min(float(t.times[0]) for t in self.tracks), max(float(t.times[-1]) for t in self.tracks))
