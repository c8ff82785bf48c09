"""OpenUSD diagnostics and stage opening, shared by the USD reader and writer.

pxr prints its warnings to stderr and decorates its messages with internal
namespaces; keybake collects them instead (:func:`captured_diagnostics`),
cleans them (:func:`clean`) and reports them as ``KeybakeWarning`` s or
``KeybakeError`` s naming the user's file.
"""
from __future__ import annotations

import contextlib
import re

from pxr import Pcp, Tf, Usd, UsdUtils

from ...errors import KeybakeError, warn

__all__ = ["clean", "tf_messages", "captured_diagnostics", "open_stage"]

_PXR_NOISE = re.compile(r"pxrInternal_v\d+_\d+__pxrReserved__(::|_)")
# The text parser names the PEGTL grammar rule it was matching; users need the place only.
_PARSE_RULE = re.compile(r"parse error matching .*? at '", flags=re.S)


def clean(text: str) -> str:
    return _PARSE_RULE.sub("parse error at '", _PXR_NOISE.sub("", str(text))).strip()


def tf_messages(exc: Exception) -> str:
    """The human part of a ``Tf.ErrorException``: each error's quoted text."""
    parts = re.findall(r" : '(.*?)'(?=\n\tError in |$)", str(exc), flags=re.S)
    return "; ".join(clean(p) for p in parts) or clean(exc) or type(exc).__name__


@contextlib.contextmanager
def captured_diagnostics():
    """Collect pxr warnings/statuses instead of letting them print to stderr.

    Yields a list that is filled with the cleaned commentaries on exit.
    """
    delegate = UsdUtils.CoalescingDiagnosticDelegate()
    messages: list[str] = []
    try:
        yield messages
    finally:
        messages.extend(clean(d.commentary) for d in delegate.TakeUncoalescedDiagnostics())
        del delegate


def open_stage(path: str, file: str) -> Usd.Stage:
    """Open ``path`` fully loaded; refuse unreadable files and missing sublayers."""
    with captured_diagnostics() as messages:
        try:
            stage = Usd.Stage.Open(path, Usd.Stage.LoadAll)
        except Tf.ErrorException as exc:
            raise KeybakeError(f"expected a USD file OpenUSD can open, got: {tf_messages(exc)}", file=file) from None
    if stage is None:
        raise KeybakeError("expected a USD file OpenUSD can open, got one it refused", file=file)
    for err in stage.GetCompositionErrors():
        text = clean(err).replace(path, file)
        if isinstance(err, Pcp.ErrorInvalidSublayerPath):
            raise KeybakeError(f"expected every sublayer to open, got: {text}", file=file)
        warn(f"OpenUSD composition error: {text}", file=file)
    for text in dict.fromkeys(messages):  # keep order, drop repeats
        if "sublayer" not in text:
            warn(f"OpenUSD: {text}", file=file)
    return stage
