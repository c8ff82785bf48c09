"""glTF animation samplers evaluated as the specification defines them.

glTF 2.0 §3.11 and Appendix C: between keys ``t_k <= t < t_{k+1}``,

* ``STEP`` holds ``v_k``;
* ``LINEAR`` lerps, and slerps rotations (the short way round);
* ``CUBICSPLINE`` is the cubic Hermite spline
  ``p(s) = (2s³-3s²+1) v_k + td (s³-2s²+s) b_k + (-2s³+3s²) v_{k+1} + td (s³-s²) a_{k+1}``
  with ``td = t_{k+1} - t_k`` in seconds, ``a`` the in-tangents and ``b`` the
  out-tangents; a rotation is normalised after evaluation.

Before the first key and after the last the end values hold.  The objects
here are plain data (numpy arrays), so they pickle for worker processes.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...quaternion import quat_slerp

__all__ = ["Curve", "GltfOrigin", "INTERPOLATIONS"]

INTERPOLATIONS = ("LINEAR", "STEP", "CUBICSPLINE")


@dataclass(frozen=True, eq=False)
class Curve:
    """One glTF sampler bound to a TRS path.

    Parameters
    ----------
    path : str
        ``translation``, ``rotation`` or ``scale``.
    interpolation : str
        One of :data:`INTERPOLATIONS`.
    seconds : ndarray, shape (k,)
        Sampler input, strictly increasing.
    times : ndarray, shape (k,)
        The same keys in time codes (``seconds * tcps``).
    values : ndarray, shape (k, w)
        Key values; rotations w first (reordered from glTF's x, y, z, w), unit.
    in_tangents, out_tangents : ndarray, shape (k, w), optional
        ``CUBICSPLINE`` only (same component order as ``values``).
    pointer : str
        JSON pointer of the sampler in its file (``/animations/0/samplers/2``), for messages.
    """

    path: str
    interpolation: str
    seconds: np.ndarray
    times: np.ndarray
    values: np.ndarray
    in_tangents: np.ndarray | None = None
    out_tangents: np.ndarray | None = None
    pointer: str = ""

    def evaluate(self, times: np.ndarray) -> np.ndarray:
        """Values at ``times`` (time codes, shape (m,)) -> shape (m, w)."""
        times = np.asarray(times, dtype=np.float64).reshape(-1)
        v = self.values
        if len(self.times) == 1:
            return np.repeat(v, len(times), axis=0)
        k = np.clip(np.searchsorted(self.times, times, side="right") - 1, 0, len(self.times) - 2)
        span = self.times[k + 1] - self.times[k]
        u = np.clip((times - self.times[k]) / span, 0.0, 1.0)
        if self.interpolation == "STEP":
            return np.where((u < 1.0)[:, None], v[k], v[k + 1])
        if self.interpolation == "LINEAR":
            if self.path == "rotation":
                return quat_slerp(v[k], v[k + 1], u)
            return v[k] + u[:, None] * (v[k + 1] - v[k])
        td = (self.seconds[k + 1] - self.seconds[k])[:, None]
        s = u[:, None]
        s2, s3 = s * s, s * s * s
        p = ((2 * s3 - 3 * s2 + 1) * v[k] + td * (s3 - 2 * s2 + s) * self.out_tangents[k]
             + (-2 * s3 + 3 * s2) * v[k + 1] + td * (s3 - s2) * self.in_tangents[k + 1])
        if self.path == "rotation":
            p = p / np.linalg.norm(p, axis=1, keepdims=True)
        return p


@dataclass(frozen=True, eq=False)
class GltfOrigin:
    """How one glTF node plays: its channels' samplers over its rest TRS.

    ``evaluate(times)`` takes time codes and returns ``(translation (m, 3),
    rotation (m, 4) w first unit, scale (m, 3))``, the node's local
    transform exactly as a glTF player computes it (``--method source``).

    Parameters
    ----------
    node : int
        Index of the node in the source asset (informational).
    curves : tuple of Curve
        At most one per path.
    rest : tuple of ndarray
        The node's rest translation (3,), rotation (4,) w first, scale (3,).
    """

    node: int
    curves: tuple
    rest: tuple

    def curve(self, path: str) -> Curve | None:
        return next((c for c in self.curves if c.path == path), None)

    def key_times(self) -> np.ndarray:
        """Union of the channels' key times (time codes), sorted."""
        return np.unique(np.concatenate([c.times for c in self.curves]))

    def evaluate(self, times):
        times = np.asarray(times, dtype=np.float64).reshape(-1)
        out = []
        for path, rest in zip(("translation", "rotation", "scale"), self.rest):
            curve = self.curve(path)
            out.append(curve.evaluate(times) if curve is not None else np.tile(rest, (len(times), 1)))
        return tuple(out)
