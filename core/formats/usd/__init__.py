"""The OpenUSD format: its declaration, cheap to import.

Importing this package does not import OpenUSD (``pxr``, ~0.5 s): the reader
(:mod:`.read`) and writer (:mod:`.write`) are imported the first time
:data:`FORMAT`'s ``read`` / ``write`` is called.  Reading and writing rules
are in those modules' docstrings and in ``docs/usd.md``.
"""
from __future__ import annotations

from ..base import Format, Option

__all__ = ["FORMAT", "USD_EXTENSIONS", "USD_LAYOUTS", "USD_OPS", "PRECISIONS", "CONSTANT_TOL"]

USD_EXTENSIONS = (".usda", ".usdc", ".usd", ".usdz")
USD_WRITE_EXTENSIONS = (".usda", ".usdc", ".usd")
USD_LAYOUTS = ("overlay", "flatten", "delta")
USD_OPS = ("trs", "matrix", "euler")
PRECISIONS = ("source", "double", "float")
#: Default ``constant_tol`` of sparse writing (relative; absolute below magnitude 1).
CONSTANT_TOL = 1e-12


def read(path, **options):
    """:func:`keybake.formats.usd.read.read_usd`, imported on first use."""
    from .read import read_usd

    return read_usd(path, **options)


def write(animation, tmp_path, **options):
    """:func:`keybake.formats.usd.write.write_usd`, imported on first use."""
    from .write import write_usd

    return write_usd(animation, tmp_path, **options)


def dumps(animation, **options) -> bytes:
    """:func:`keybake.formats.usd.write.dumps_usd` (standard output), imported on first use."""
    from .write import dumps_usd

    return dumps_usd(animation, **options)


FORMAT = Format(
    name="usd",
    title="USD",
    extensions=USD_EXTENSIONS,
    write_extensions=USD_WRITE_EXTENSIONS,
    read=read,
    write=write,
    dumps=dumps,
    stdio_extension=".usda",
    reads_selection=True,  # read_usd skips unselected prims; keybake.formats.load still judges the selection
    writer_options=(
        Option("usd_layout", "overlay", USD_LAYOUTS,
               help="USD output: an overlay sublayering the input, one flattened stage, or only the overs."),
        Option("usd_ops", "trs", USD_OPS,
               help="USD ops to author: translate/orient/scale, one transform matrix, or translate/rotate<order>/scale."),
        Option("precision", "source", PRECISIONS,
               help="USD value types: each source op's own type (widened to double where a value does not fit), "
                    "or all double / all float."),
        Option("sparse", False, type=bool,
               help="USD: write a channel constant over the bake once (a default value) and add no identity op "
                    "the source lacks."),
        Option("constant_tol", CONSTANT_TOL, type=float,
               help="USD --sparse: a channel is constant when every sample is within this of the first "
                    "(relative; absolute below magnitude 1)."),
    ),
)
