"""The source's own evaluation of USD tracks (``Track.origin``).

An origin is a small picklable object naming a file and a prim (plus a joint
for ``UsdSkelAnimation`` tracks).  :meth:`evaluate` asks OpenUSD for the
local transform at any time codes -- ``UsdGeomXformable.GetLocalTransformation``
or ``UsdSkelAnimQuery.ComputeJointLocalTransformComponents`` -- so time
samples (USD's own lerp / slerp rules), splines (``Ts``), value clips, layer
offsets, value blocks, several rotate ops, mirrors and pivots all play
exactly as OpenUSD plays them.  ``--method source`` and the fidelity check
call it.

The origins of one read share the reader's open stage while they live (so
the file is not opened again, and a temporary stdin copy still evaluates);
an unpickled origin (another process) opens its file once per process
(:func:`cached_stage`).

Conventions: quaternions w first; matrices column-vector (``GfMatrix4d`` is
row-vector, so it is transposed); times are stage time codes.
"""
from __future__ import annotations

import contextlib
import os

import numpy as np

from ...errors import KeybakeError, warn
from ...matrix import SINGULAR_TOL, trs_from_matrix
from ...quaternion import quat_from_matrix, quat_make_continuous

__all__ = ["UsdXformOrigin", "UsdJointOrigin", "cached_stage", "remember_stage", "clear_stage_cache", "local_trs",
           "check_affine", "PROJECTIVE_TOL"]

#: A last row (column-vector form) farther than this from (0, 0, 0, 1) is projective.
PROJECTIVE_TOL = 1e-9

_STAGES: dict = {}


@contextlib.contextmanager
def _silenced():
    """Swallow OpenUSD's diagnostics (printed to stderr otherwise)."""
    from pxr import UsdUtils

    delegate = UsdUtils.CoalescingDiagnosticDelegate()
    try:
        yield
    finally:
        delegate.TakeUncoalescedDiagnostics()
        del delegate


def cached_stage(path: str):
    """The stage at ``path``, opened (fully loaded) once per process.

    Diagnostics of this second opening are swallowed: the reader already
    reported them once, with the path as the user typed it.
    """
    from pxr import Usd

    key = os.path.abspath(path)
    stage = _STAGES.get(key)
    if stage is None:
        with _silenced():
            stage = Usd.Stage.Open(key, Usd.Stage.LoadAll)
        if stage is None:
            raise KeybakeError("expected a USD file OpenUSD can open, got one it refused", file=path)
        _STAGES[key] = stage
    return stage


def _stage_of(origin):
    """The origin's own stage (held while the reader's tracks live), else the per-process cache."""
    stage = origin._stage
    return stage if stage is not None else cached_stage(origin.path)


def remember_stage(path: str, stage) -> str:
    """Cache the reader's open ``stage`` for ``path``; return the key origins use (absolute path).

    The origins of a file read through a temporary copy (stdin) evaluate
    the same open stage, in this process.
    """
    key = os.path.abspath(path)
    _STAGES[key] = stage
    return key


def clear_stage_cache() -> None:
    """Forget every cached stage (they stay open while cached)."""
    _STAGES.clear()


def check_affine(m, *, file=None, track=None, times=None) -> None:
    """Refuse projective matrices (column-vector ``m`` (n, 4, 4), last row not 0 0 0 1)."""
    last = np.asarray(m)[:, 3, :]
    off = np.abs(last - np.array([0.0, 0.0, 0.0, 1.0])).max(axis=1)
    bad = np.flatnonzero(~(off <= PROJECTIVE_TOL))  # NaN counts as bad
    if bad.size:
        i = int(bad[0])
        raise KeybakeError(
            f"expected an affine local transform (last row 0 0 0 1 in column-vector form), got a projective "
            f"one with last row {np.round(last[i], 12).tolist()}; keybake bakes translation, rotation and scale only",
            file=file, track=track, time=None if times is None else float(times[i]))


def _singular_rotation(a) -> np.ndarray:
    """Rotation matrices (k, 3, 3) of 3x3 parts ``a`` with a zero column (a scale passing through 0).

    The non-zero columns give their directions; a single zero column is
    completed by the cross product of the other two (det +1).  With two or
    more zero columns the rotation is not defined by the matrix: identity.
    """
    norms = np.linalg.norm(a, axis=1)  # (k, 3) column lengths
    big = np.maximum(norms.max(axis=1, keepdims=True), 1e-300)
    zero = norms <= 1e-12 * big
    unit = a / np.where(zero, 1.0, norms)[:, None, :]
    out = np.tile(np.eye(3), (len(a), 1, 1))
    one = zero.sum(axis=1) == 1
    for j in range(3):
        rows = one & zero[:, j]
        if rows.any():
            u = unit[rows]
            u[:, :, j] = np.cross(u[:, :, (j + 1) % 3], u[:, :, (j + 2) % 3])
            out[rows] = u
    return out


def local_trs(rows, *, file=None, track=None, times=None, zero_scale_ok: bool = False):
    """T, R, S of row-vector ``GfMatrix4d`` values (n, 4, 4), refusing projective ones.

    ``zero_scale_ok`` admits samples whose scale passes through zero (a
    1 -> -1 flip interpolated by USD): their scale is the column lengths
    and their rotation is completed from the other columns.

    Returns ``(translation (n, 3), rotation (n, 4), scale (n, 3), sheared (n,))``.
    """
    m = np.swapaxes(np.asarray(rows, dtype=np.float64).reshape(-1, 4, 4), 1, 2)
    check_affine(m, file=file, track=track, times=times)
    if zero_scale_ok and np.all(np.isfinite(m)):
        a = m[:, :3, :3]
        # |det| against the product of the column lengths: ~0 only for a (near) singular part
        norms = np.linalg.norm(a, axis=1)
        singular = np.abs(np.linalg.det(a)) <= SINGULAR_TOL * np.maximum(np.prod(norms, axis=1), 1e-300)
        if singular.any():
            return _with_singular(m, singular)
    try:
        return trs_from_matrix(m)
    except KeybakeError as exc:  # the key index of a prim is its time
        time = None if exc.key is None or times is None else float(times[exc.key])
        exc.channel = exc.key = None
        raise exc.with_context(file=file, track=track, time=time)


def _with_singular(m, singular):
    """:func:`trs_from_matrix` for the regular rows, column lengths and completed rotations for the others."""
    n = len(m)
    translation, rotation, scale = m[:, :3, 3].copy(), np.zeros((n, 4)), np.zeros((n, 3))
    sheared = np.zeros(n, bool)
    if (~singular).any():
        translation[~singular], rotation[~singular], scale[~singular], sheared[~singular] = trs_from_matrix(m[~singular])
    a = m[singular, :3, :3]
    rot = _singular_rotation(a)
    rotation[singular] = quat_from_matrix(rot)
    # signed scale along the rotation's axes: diag(Rᵀ A)
    scale[singular] = np.einsum("kij,kij->kj", rot, a)
    return translation, quat_make_continuous(rotation), scale, sheared


def _times(times) -> np.ndarray:
    return np.asarray(times, dtype=np.float64).reshape(-1)


class UsdXformOrigin:
    """OpenUSD's local transform of one xformable prim.

    Parameters
    ----------
    path : str
        The USD file (absolute path).
    prim : str
        The prim path.
    file : str, optional
        The file as the user named it, for messages.
    plays_as : str, optional
        The name of the keybake method that plays this prim between its keys
        exactly as OpenUSD does (:func:`.plays_as.plays_as_slerp`), or None.
    """

    __slots__ = ("path", "prim", "file", "plays_as", "_stage", "_samples")

    def __init__(self, path: str, prim: str, file: str | None = None, stage=None, samples=None, plays_as=None):
        self.path, self.prim, self.file = str(path), str(prim), file or str(path)
        self.plays_as = plays_as
        self._stage = stage  # the reader's open stage, while this object lives; not pickled
        # the ops' layer samples the reader read from that stage (:func:`.stack.op_values`); not pickled
        self._samples = samples if stage is not None and samples is not None else {}

    def __getstate__(self):
        return (self.path, self.prim, self.file, self.plays_as)

    def __setstate__(self, state):
        self.path, self.prim, self.file, self.plays_as = state
        self._stage = None
        self._samples = {}

    def __repr__(self) -> str:
        return f"UsdXformOrigin({self.path!r}, {self.prim!r})"

    def matrices(self, times) -> np.ndarray:
        """Row-vector ``GetLocalTransformation`` at each of ``times`` (m,) -> (m, 4, 4).

        Composed by :func:`.stack.local_rows` from the ops' values (OpenUSD's
        own interpolation of double samples, ``Get`` for the others) where the
        stack allows, bit for bit what OpenUSD returns; else OpenUSD per time.
        """
        from pxr import Tf, UsdGeom

        from .checks import local_matrices

        from .stack import composable, local_rows, op_values

        xf = UsdGeom.Xformable(_stage_of(self).GetPrimAtPath(self.prim))
        if not xf:
            raise KeybakeError("expected an xformable prim, got none at this path", file=self.file, track=self.prim)
        times = _times(times)
        with _silenced():  # the reader reported the prim's diagnostics once already
            try:
                ops = xf.GetOrderedXformOps()
                rows = None
                if composable(ops):  # each op read or interpolated once, composed as OpenUSD does
                    rows = local_rows(ops, {op.GetOpName(): op_values(op, times, self._samples) for op in ops}, len(times))
            except (Tf.ErrorException, Tf.CppException) as exc:  # the reader vetted the ops; the file changed since
                raise KeybakeError(f"OpenUSD could not evaluate the local transform: {exc}".splitlines()[0],
                                   file=self.file, track=self.prim) from None
            if rows is None:  # OpenUSD per time; a singular inverted op refused with prim, op and time
                rows = local_matrices(xf, times.tolist(), file=self.file, track=self.prim)
        return np.array(rows, dtype=np.float64).reshape(-1, 4, 4)

    def evaluate(self, times):
        """``(translation (m, 3), rotation (m, 4) w first, scale (m, 3))`` as OpenUSD plays them at ``times``."""
        times = _times(times)
        t, r, s, sheared = local_trs(self.matrices(times), file=self.file, track=self.prim, times=times,
                                     zero_scale_ok=True)
        if np.any(sheared):  # e.g. a non-uniform scale before a rotate op, or a lerped matrix
            first = int(np.flatnonzero(sheared)[0])
            warn(f"shear dropped at {int(sheared.sum())} of {len(times)} evaluated times (OpenUSD's local matrix there "
                 f"is not T·R·S)", file=self.file, track=self.prim, time=float(times[first]))
        return t, r, s


class UsdJointOrigin:
    """OpenUSD's (``UsdSkelAnimQuery``) local transform of one joint of a SkelAnimation.

    All joints of an animation are computed together, so the last evaluation
    is cached and shared by the sibling joints asking for the same times.
    """

    __slots__ = ("path", "prim", "joint", "index", "file", "_stage")
    _last: dict = {}

    def __init__(self, path: str, prim: str, joint: str, index: int, file: str | None = None, stage=None):
        self.path, self.prim, self.joint, self.index = str(path), str(prim), str(joint), int(index)
        self.file = file or str(path)
        self._stage = stage  # the reader's open stage, while this object lives; not pickled

    def __getstate__(self):
        return (self.path, self.prim, self.joint, self.index, self.file)

    def __setstate__(self, state):
        self.path, self.prim, self.joint, self.index, self.file = state
        self._stage = None

    def __repr__(self) -> str:
        return f"UsdJointOrigin({self.path!r}, {self.prim!r}, {self.joint!r})"

    def _all_joints(self, times: np.ndarray):
        from pxr import Usd, UsdSkel

        key = (self.path, self.prim, times.tobytes())
        hit = UsdJointOrigin._last.get("key")
        if hit == key:
            return UsdJointOrigin._last["value"]
        prim = _stage_of(self).GetPrimAtPath(self.prim)
        query = UsdSkel.Cache().GetAnimQuery(prim)
        if not query:
            raise KeybakeError("expected a SkelAnimation, got none at this path", file=self.file, track=self.prim)
        tr, rot, sc = [], [], []
        with _silenced():
            for t in times.tolist():
                result = query.ComputeJointLocalTransformComponents(Usd.TimeCode(t))
                if not result or len(result) != 3:
                    raise KeybakeError("OpenUSD could not compute the joint transforms", file=self.file,
                                       track=self.prim, time=t)
                a, b, c = result
                tr.append(np.asarray(a, dtype=np.float64))
                rot.append(np.asarray(b, dtype=np.float64)[:, [3, 0, 1, 2]])  # Vt.QuatfArray view is x, y, z, w
                sc.append(np.asarray(c, dtype=np.float64))
        value = (np.stack(tr), np.stack(rot), np.stack(sc))
        UsdJointOrigin._last = {"key": key, "value": value}
        return value

    def evaluate(self, times):
        """``(translation (m, 3), rotation (m, 4) w first unit, scale (m, 3))`` of this joint at ``times``."""
        times = _times(times)
        tr, rot, sc = self._all_joints(times)
        if rot.shape[1] <= self.index:
            raise KeybakeError(f"expected joint {self.joint!r} in the animation, got {rot.shape[1]} joints",
                               file=self.file, track=f"{self.prim}[{self.joint}]")
        q = rot[:, self.index]
        q = q / np.linalg.norm(q, axis=1, keepdims=True)
        return tr[:, self.index].copy(), q, sc[:, self.index].copy()
