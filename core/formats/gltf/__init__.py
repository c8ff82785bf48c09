"""glTF 2.0 (``.gltf``, ``.glb``): the format declaration.

Cheap to import: the reader and writer (pygltflib, numpy decoding) load on
first use.  See :mod:`keybake.formats.gltf.read` and
:mod:`keybake.formats.gltf.write` for the rules; docs/gltf.md for users.
"""
from __future__ import annotations

from ..base import Format, Option

__all__ = ["FORMAT"]


def _read(path, **options):
    from .read import read_gltf

    return read_gltf(path, **options)


def _write(animation, tmp_path, **options):
    from .write import write_gltf

    return write_gltf(animation, tmp_path, **options)


FORMAT = Format(
    name="gltf", title="glTF", extensions=(".gltf", ".glb"), read=_read, write=_write, stdio_extension=".glb",
    reader_options=(
        Option("animation", None, help="clip name or index (default: all clips if none overlap, else the first)"),
        Option("tcps", 24.0, type=float, help="time codes per second of the keys read (glTF times are seconds)"),
    ),
    writer_options=(
        Option("gltf_interpolation", "linear", ("linear", "step", "cubicspline"),
               help="sampler interpolation written (cubicspline: finite-difference tangents)"),
    ),
)
