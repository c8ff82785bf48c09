"""Whether an output (or a side file such as ``--report``) would replace an input.

* :func:`check_not_input` -- an output that is an input, by any path
  (``./``, symlinks, hard links), or an existing layer of a USD input
  (a sublayer, a reference), is refused unless ``force``; a USD overlay or
  delta over either never.
* :func:`check_side_file` -- a report that is an input or an output is
  refused, ``force`` or not.
"""
from __future__ import annotations

import os

from ..errors import KeybakeError

__all__ = ["check_not_input", "check_side_file"]


def _same_file(a: str, b: str) -> bool:
    """Whether paths ``a`` and ``b`` name one file (symlinks, ``./``, hard links)."""
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist yet
        return False


#: USD layouts that can never be written over their own input, and why.
_NEVER_OVER_INPUT = {"overlay": "an overlay would sublayer itself",
                     "delta": "a delta holds only the baked overs and would replace the scene with them"}


def check_not_input(path: str, inputs=(), *, force: bool = False, usd_layout: str | None = None) -> None:
    """Refuse an output that is one of ``inputs`` (the same file by any path), unless ``force``.

    Called before anything is read, by single runs and batches alike (and by
    :func:`save` with the animation's own source).  A USD overlay or delta
    over its own input is refused even with ``force``: the overlay would
    sublayer itself, the delta would replace the scene with its overs (the
    USD writer refuses both too, for any layer of the input).

    Raises
    ------
    KeybakeError
        ``file`` = the output, ``param="force"`` (or ``"usd_layout"`` for
        an overlay or delta, which ``force`` cannot allow).
    """
    if str(path) == "-":
        return
    for src in inputs:
        if src is None or str(src) == "-":
            continue
        if not _same_file(str(path), str(src)):
            layer = _layer_of(str(src), str(path))
            if layer is None:
                continue
            _refuse_layer(str(path), str(src), layer, force, usd_layout)
            continue
        if usd_layout in _NEVER_OVER_INPUT:
            # worded as the USD writer words it (core/formats/usd/write.py), plus force
            raise KeybakeError(f"the output is the input: {_NEVER_OVER_INPUT[usd_layout]}; expected another "
                               "output path (or {usd_layout} flatten {force} to replace the input)",
                               file=str(path), param="usd_layout", mentions=("usd_layout", "force"))
        if not force:
            raise KeybakeError(f"writing would replace the input {src}; expected another output path, "
                               "or {force} to replace it", file=str(path), param="force", mentions=("force",))


def _layer_of(src: str, path: str) -> str | None:
    """The layer of USD input ``src`` that existing USD file ``path`` is (a sublayer, a reference), or None."""
    from . import FORMATS, extension  # the registry (this module is imported by it)

    usd = FORMATS.get("usd")
    if usd is None or extension(path) not in usd.extensions or extension(src) not in usd.extensions:
        return None
    if not (os.path.isfile(path) and os.path.isfile(src)):
        return None  # a new output replaces nothing
    from .usd.diagnostics import layer_files

    return next((layer for layer in layer_files(src) if _same_file(layer, path)), None)


def _refuse_layer(path: str, src: str, layer: str, force: bool, usd_layout: str | None) -> None:
    """An output over a layer of the input (not its root): as over the input itself, the layer named."""
    if usd_layout in _NEVER_OVER_INPUT:
        raise KeybakeError(f"the output is a layer of the input ({layer}): {_NEVER_OVER_INPUT[usd_layout]}; "
                           "expected another output path (or {usd_layout} flatten {force} to replace it)",
                           file=path, param="usd_layout", mentions=("usd_layout", "force"))
    if not force:
        raise KeybakeError(f"writing would replace {layer}, a layer of the input {src}; expected another output "
                           "path, or {force} to replace it", file=path, param="force", mentions=("force",))


def check_side_file(path, *, inputs=(), outputs=(), param: str = "report", what: str = "the report") -> None:
    """Refuse a side file (``--report FILE``) that is one of the inputs or outputs (the same file by any path).

    A report written over an input destroys it; one written over the bake
    replaces it.  ``force`` does not allow either.  ``"-"`` passes (stdout
    is checked against ``-o -`` by the commands).

    Raises
    ------
    KeybakeError
        ``file`` = the side file, ``param`` = ``param``.
    """
    if path is None or str(path) == "-":
        return
    for kind, paths in (("input", inputs), ("output", outputs)):
        for other in paths:
            if other is not None and str(other) != "-" and _same_file(str(path), str(other)):
                raise KeybakeError(f"{what} would replace the {kind} {other}; expected another file",
                                   file=str(path), param=param)
