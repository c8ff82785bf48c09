"""Where an overlay's sublayer path points from, and how it is spelled.

OpenUSD resolves a relative sublayer path against the path the layer was
*opened with* (it does not resolve symlinks), so the asset path depends on
where the written file really lands and on how it will be opened:

* a file output: relative to the folder the file really lands in (the
  destination with every symlink resolved, which is where
  :func:`keybake.formats.atomic_output` renames it).  When the destination is
  reached through a symlink in another folder and the relative path would
  not also find the input from the link's folder, the path is absolute, so
  the overlay opens through the link and at its target alike;
* standard output (``-o -``): the file lands wherever the shell redirects it,
  which keybake cannot know, so the path is **absolute** (it opens from any
  folder on this machine; move the input and it no longer does);
* a path USD asset paths cannot carry (control characters such as a newline)
  is refused with what to do; ``@`` is carried (USD's ``@@@`` quoting, written
  by OpenUSD itself).
"""
from __future__ import annotations

import os

from pxr import Sdf

from ...errors import KeybakeError

__all__ = ["sublayer_path", "asset_text", "same_file"]


def same_file(a: str, b: str) -> bool:
    """Whether two paths name one file (symlinks resolved; a missing file compares by real path)."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def _check_chars(path: str, file: str) -> None:
    bad = [ch for ch in path if ord(ch) < 0x20 or ord(ch) == 0x7F]
    if bad:
        raise KeybakeError(f"the input path {path!r} holds a control character ({bad[0]!r}) that a USD sublayer "
                           "path cannot carry; expected a path without one (rename the input, or use "
                           "{usd_layout} flatten, which needs no sublayer)", file=file, mentions=("usd_layout",))


def _relative(target: str, folder: str) -> str:
    rel = os.path.relpath(target, folder).replace(os.sep, "/")
    return rel if rel.startswith(".") else "./" + rel


def sublayer_path(source: str, final_path: str | None, file: str) -> str:
    """The asset path an overlay written to ``final_path`` uses to sublayer ``source``.

    Parameters
    ----------
    source : str
        The input layer (absolute, as the reader recorded it).
    final_path : str or None
        Where the output is going, as the user named it; None for standard
        output (the path is then absolute).
    file : str
        The output's name in messages.
    """
    source = os.path.abspath(source)
    _check_chars(source, file)
    if final_path is None:
        return source.replace(os.sep, "/")
    named_folder = os.path.dirname(os.path.abspath(final_path))
    real_folder = os.path.dirname(os.path.realpath(final_path))
    rel = _relative(source, real_folder)
    # OpenUSD joins the anchor and the path lexically (``..`` is not resolved through symlinks)
    if named_folder != real_folder and not same_file(os.path.normpath(os.path.join(named_folder, rel)), source):
        return source.replace(os.sep, "/")
    return rel


def asset_text(path: str) -> str:
    """``@path@`` as OpenUSD writes it in ``.usda`` (``@@@…@@@`` when the path holds ``@``)."""
    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.subLayerPaths.append(path)
    text = layer.ExportToString()
    start = text.index("subLayers = [") + len("subLayers = [")
    return text[start:text.index("\n    ]", start)].strip()
