"""Time samples authored straight into an Sdf layer from numpy, for crate output.

``.usdc`` output does not go through ``.usda`` text for its samples: the
layer's structure (prims, metadata, defaults, ``xformOpOrder``, attribute
declarations) is small text that Sdf parses, and each time-sampled attribute
then gets its samples through ``Sdf.Layer.SetTimeSample`` with values taken
from a ``Vt`` array built from numpy in one call.  The samples are iterated
by ``map`` at C level (no Python bytecode per sample).  Measured on the
issue-16 workload (``python bench/usd_write.py``) this is cheaper than
formatting the samples as text and having Sdf parse them, and a layer
created in the crate format exports without a copy of its data.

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
from pxr import Sdf, Vt

from .text import PRECISION_DTYPES, rounded

__all__ = ["Samples", "author_samples"]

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
        self.times = np.ascontiguousarray(times, dtype=np.float64).reshape(-1)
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
    with Sdf.ChangeBlock():
        for prim_path, s in pending:
            path = prim_path.AppendProperty(s.name)
            deque(map(set_sample, repeat(path, s.times.size), s.times.tolist(), s.cells()), 0)
