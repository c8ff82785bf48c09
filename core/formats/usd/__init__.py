"""The OpenUSD format: its declaration, cheap to import.

Importing this package does not import OpenUSD (``pxr``, ~0.5 s): the reader
(:mod:`.read`) and writer (:mod:`.write`) are imported the first time
:data:`FORMAT`'s ``read`` / ``write`` is called.  Reading and writing rules
are in those modules' docstrings and in ``docs/usd.md``.
"""
from __future__ import annotations

from ..base import Format, Option

__all__ = ["FORMAT", "USD_EXTENSIONS", "USD_LAYOUTS", "USD_OPS", "PRECISIONS"]

USD_EXTENSIONS = (".usda", ".usdc", ".usd", ".usdz")
USD_WRITE_EXTENSIONS = (".usda", ".usdc", ".usd")
USD_LAYOUTS = ("overlay", "flatten", "delta")
USD_OPS = ("trs", "matrix", "euler")
PRECISIONS = ("double", "float")


def read(path, **options):
    """:func:`keybake.formats.usd.read.read_usd`, imported on first use."""
    from .read import read_usd

    return read_usd(path, **options)


def write(animation, tmp_path, **options):
    """:func:`keybake.formats.usd.write.write_usd`, imported on first use."""
    from .write import write_usd

    return write_usd(animation, tmp_path, **options)


FORMAT = Format(
    name="usd",
    title="USD",
    extensions=USD_EXTENSIONS,
    write_extensions=USD_WRITE_EXTENSIONS,
    read=read,
    write=write,
    stdio_extension=".usda",
    reads_selection=True,  # read_usd skips unselected prims; keybake.formats.load still judges the selection
    writer_options=(
        Option("usd_layout", "overlay", USD_LAYOUTS,
               help="USD output: an overlay sublayering the input, one flattened stage, or only the overs."),
        Option("usd_ops", "trs", USD_OPS,
               help="USD ops to author: translate/orient/scale, one transform matrix, or translate/rotate<order>/scale."),
        Option("precision", "double", PRECISIONS, help="Precision of authored USD values."),
    ),
)
