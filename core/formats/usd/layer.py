"""The in-memory layer of ``.usdc`` output (and of a flatten's session layer).

``.usdc`` output does not go through ``.usda`` text for its samples: the
layer's structure (prims, metadata, defaults, ``xformOpOrder``, attribute
declarations) is small text that Sdf parses, and each time-sampled attribute
then gets its samples through ``Sdf.Layer.SetTimeSample`` with values taken
from a ``Vt`` array built from numpy in one call.  The samples are iterated
by ``map`` at C level (no Python bytecode per sample).

The file itself is ``Sdf.Layer.CreateNew`` at the output path in the crate
format, the structure moved in with ``TransferContent`` (so the layer's data
stays crate data; parsing text straight into it would replace that with
Sdf's generic data), the samples authored, then ``Save``: crate data saves
without the copy ``Export`` makes into fresh crate data.  Measured on the
issue-16 workload (``python bench/usd_write.py``), this is below OpenUSD's
own parse-and-export of the same layer's text.

Values are rounded to the attribute's precision exactly as the text route
rounds them (:func:`.text.rounded`), so both routes hold the same numbers;
``Sdf.Layer.SetTimeSample`` casts a sample to the attribute's type (a Python
float to ``half``), which is exact after that rounding.

Quaternions: keybake's (w, x, y, z) rows are reordered to ``Vt.Quat*Array``'s
memory layout (x, y, z, w).
"""
from __future__ import annotations

from collections import deque
from itertools import repeat

import numpy as np
from pxr import Sdf, Tf, Vt

from ...errors import KeybakeError
from .diagnostics import captured_diagnostics, tf_messages
from .text import PRECISION_DTYPES, rounded

__all__ = ["Samples", "author_samples", "parse_text", "write_crate", "session_layer", "export"]

#: Attribute value type (without ``[]``) -> Vt array of one value per sample.
_VT_ARRAY = {
    "double": Vt.DoubleArray, "float": Vt.FloatArray, "half": Vt.HalfArray,
    "double3": Vt.Vec3dArray, "float3": Vt.Vec3fArray, "half3": Vt.Vec3hArray,
    "quatd": Vt.QuatdArray, "quatf": Vt.QuatfArray, "quath": Vt.QuathArray,
    "matrix4d": Vt.Matrix4dArray,
}
_XYZW = [1, 2, 3, 0]


class Samples:
    """Time samples of one attribute, to be authored: ``times`` (n,), ``values`` (n, …) as for text."""

    __slots__ = ("name", "type_name", "times", "values", "precision")

    def __init__(self, name: str, type_name: str, times, values, precision: str):
        self.name, self.type_name, self.precision = name, type_name, precision
        times = np.ascontiguousarray(times, dtype=np.float64)
        self.times = times if times.ndim == 1 else times.reshape(-1)  # the track's own array when it can be
        self.values = values

    def cells(self):
        """One ``Vt``/``Gf`` value per sample, in the attribute's type."""
        array = self.type_name.endswith("[]")
        base = self.type_name[:-2] if array else self.type_name
        a = rounded(self.values, self.precision, native=True)
        if base.startswith("quat"):
            a = a[..., _XYZW]
        a = np.ascontiguousarray(a, dtype=PRECISION_DTYPES[self.precision])
        vt = _VT_ARRAY[base]
        return map(vt.FromNumpy, a) if array else vt.FromNumpy(a)  # an array type: one Vt array per sample


def author_samples(layer: Sdf.Layer, pending) -> None:
    """Author every ``(prim path, Samples)`` of ``pending`` into ``layer`` (the attributes are declared).

    One ``Sdf.ChangeBlock`` around all of it: Sdf sends its notices once.
    """
    set_sample = layer.SetTimeSample
    as_floats: dict = {}  # the ops of a track share its times: one list of floats for all of them
    with Sdf.ChangeBlock():
        for prim_path, s in pending:
            path = prim_path.AppendProperty(s.name)
            times = as_floats.get(id(s.times))  # pending keeps every array alive, so ids are not reused
            if times is None:
                times = as_floats[id(s.times)] = s.times.tolist()
            deque(map(set_sample, repeat(path, len(times)), times, s.cells()), 0)


def parse_text(text: str, file: str) -> Sdf.Layer:
    """An anonymous layer holding ``text`` (keybake's own ``.usda``)."""
    layer = Sdf.Layer.CreateAnonymous(".usda")
    with captured_diagnostics():
        try:
            ok = layer.ImportFromString(text)
        except Tf.ErrorException as exc:  # pragma: no cover - our own text should always parse
            raise KeybakeError(f"internal error: generated USD text did not parse: {tf_messages(exc)}", file=file) from None
    if not ok:  # pragma: no cover
        raise KeybakeError("internal error: generated USD text did not parse", file=file)
    return layer


def session_layer(text: list, pending, file: str) -> Sdf.Layer:
    """An anonymous layer: ``text`` (bytes pieces of the structure) parsed, then the ``pending`` samples."""
    layer = parse_text(b"".join(text).decode("utf-8"), file)
    author_samples(layer, pending)
    return layer


def write_crate(text: list, pending, path: str, file: str) -> None:
    """Write the layer of ``text`` + ``pending`` samples to ``path`` as crate (see the module docstring)."""
    structure = parse_text(b"".join(text).decode("utf-8"), file)
    with captured_diagnostics():
        try:
            layer = Sdf.Layer.CreateNew(path, args={"format": "usdc"})
        except Tf.ErrorException as exc:
            raise KeybakeError(f"could not write the USD layer: {tf_messages(exc)}", file=file) from None
    if layer is None:  # pragma: no cover - CreateNew reports through Tf errors
        raise KeybakeError("could not write the USD layer", file=file)
    layer.TransferContent(structure)
    author_samples(layer, pending)
    _checked(layer.Save, file)


def export(layer: Sdf.Layer, path: str, file: str) -> None:
    """``layer`` exported to ``path`` (crate unless ``path`` ends in ``.usda``)."""
    _checked(lambda: layer.Export(path, args={"format": "usdc"} if not path.lower().endswith(".usda") else {}), file)


def _checked(write, file: str) -> None:
    with captured_diagnostics():
        try:
            ok = write()
        except Tf.ErrorException as exc:
            raise KeybakeError(f"could not write the USD layer: {tf_messages(exc)}", file=file) from None
    if not ok:
        raise KeybakeError("could not write the USD layer", file=file)
