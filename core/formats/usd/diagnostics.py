"""OpenUSD diagnostics and stage opening, shared by the USD reader and writer.

pxr prints its warnings to stderr and decorates its messages with internal
namespaces; keybake collects them instead (:func:`captured_diagnostics`),
cleans them (:func:`clean`) and reports them as ``KeybakeWarning`` s or
``KeybakeError`` s naming the user's file.
"""
from __future__ import annotations

import contextlib
import functools
import os
import re

# OpenUSD memory-maps .usdc files; one truncated while it is read would kill
# the process with SIGBUS.  With pread it raises an error we report instead.
# OpenUSD reads the setting when it first opens a crate file, so setting it
# here, before any stage is opened, is enough; a value the user set is kept.
os.environ.setdefault("USDC_USE_PREAD", "1")

from pxr import Pcp, Sdf, Tf, Usd, UsdUtils  # noqa: E402

from ...errors import KeybakeError, warn  # noqa: E402
from ..streams import stream_folder  # noqa: E402

__all__ = ["layer_files", "stream_stage", "clean", "tf_messages", "captured_diagnostics", "open_stage", "warn_once", "forget_warnings"]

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


#: (real path, message) of the OpenUSD warnings already issued in this process:
#: the writer reopens the reader's stage, and each is reported once.
_WARNED: set = set()
# "In </A>: <text> (instantiating stage on stage @a.usda@ <0x55d…>)" repeats a composition error
_INSTANTIATING = re.compile(r"^In <[^>]*>: (.*?)(?: \(instantiating stage on stage @.*@ <0x[0-9a-f]+>\))?$", re.S)


def forget_warnings(path: str) -> None:
    """A new read of ``path`` reports its warnings again."""
    real = os.path.realpath(path)
    for key in [k for k in _WARNED if k[0] == real]:
        _WARNED.discard(key)


def warn_once(path: str, file: str, text: str) -> None:
    """Warn ``text`` about ``file`` unless it was already said about the same real file."""
    key = (os.path.realpath(path), text)
    if key not in _WARNED:
        _WARNED.add(key)
        warn(text, file=file)


def _anchored(layer: Sdf.Layer, folder: str) -> Sdf.Layer:
    """``layer`` with its relative asset paths (sublayers, references, payloads, asset values) made absolute
    against ``folder``, as if the layer were a file there.

    ``./x`` and ``../x`` are anchored always; a bare ``x.usda`` (which
    OpenUSD tries next to the layer, then on its search path) only when
    ``folder/x.usda`` exists.  Absolute paths, URIs and package paths are
    left alone.
    """
    def anchor(asset: str) -> str:
        if not asset or os.path.isabs(asset) or "://" in asset or asset.startswith("["):
            return asset
        candidate = os.path.normpath(os.path.join(folder, asset))
        return candidate if asset.startswith(("./", "../")) or os.path.exists(candidate.split("[")[0]) else asset

    UsdUtils.ModifyAssetPaths(layer, anchor)
    return layer


def open_stage(path: str, file: str) -> Usd.Stage:
    """Open ``path`` fully loaded; refuse unreadable files and missing sublayers.

    OpenUSD's warnings are reported once per file and process (a second
    opening of the same file, e.g. by the writer, repeats none), and a
    diagnostic that only repeats a composition error is dropped.
    """
    with captured_diagnostics() as messages:
        try:
            # a layer still open in this process (a live stage holds it) is
            # re-read if the file changed since: a read reads what is on disk now
            layer = Sdf.Layer.Find(path)
            if layer is not None:
                layer.Reload()
            folder = stream_folder()
            if folder is None:
                stage = Usd.Stage.Open(path, Usd.Stage.LoadAll)
            else:  # stdin's temporary copy: its relative asset paths point where the user is
                layer = layer or Sdf.Layer.FindOrOpen(path)
                stage = None if layer is None else Usd.Stage.Open(_anchored(layer, folder), Usd.Stage.LoadAll)
        except Tf.ErrorException as exc:
            text = tf_messages(exc).replace(os.path.abspath(path), file).replace(path, file)
            raise KeybakeError(f"expected a USD file OpenUSD can open, got: {text}", file=file) from None
    if stage is None:
        raise KeybakeError("expected a USD file OpenUSD can open, got one it refused", file=file)
    composition = []
    for err in stage.GetCompositionErrors():
        text = clean(err).replace(path, file)
        if isinstance(err, Pcp.ErrorInvalidSublayerPath):
            raise KeybakeError(f"expected every sublayer to open, got: {text}", file=file)
        composition.append(clean(err))
        warn_once(path, file, f"OpenUSD composition error: {text}")
    for text in dict.fromkeys(messages):  # keep order, drop repeats
        repeat = _INSTANTIATING.match(text)
        if "sublayer" in text or (repeat and repeat.group(1).strip() in composition):
            continue
        warn_once(path, file, f"OpenUSD: {text.replace(path, file)}")
    return stage


def stream_stage(animation, usd_layout: str, file: str):
    """The stage an animation was read from when it came from standard input (its tracks' origins keep it
    open), for ``flatten``; None otherwise.

    An overlay or delta of such an animation has no file to sublayer: it
    holds only the baked prims, which is said in a warning.
    """
    stage = next((getattr(t.origin, "_stage", None) for t in animation.tracks
                  if getattr(t.origin, "_stage", None) is not None), None)
    if stage is None or usd_layout == "flatten":
        return stage
    warn(f"the input came from standard input, which a USD {usd_layout} cannot sublayer: the output holds only "
         f"the baked prims (use {{usd_layout}} flatten to keep the whole stage, or read the input by its path)",
         file=file, mentions=("usd_layout",))
    return None


@functools.lru_cache(maxsize=256)
def _layer_files(real: str, mtime_ns: int) -> tuple:
    with captured_diagnostics():  # the read reports what is wrong with the file
        try:
            layers, _assets, _unresolved = UsdUtils.ComputeAllDependencies(real)
        except Tf.ErrorException:
            return ()
    return tuple(layer.realPath for layer in layers if layer.realPath)


def layer_files(path: str) -> tuple:
    """Real paths of every layer USD file ``path`` is made of (itself, sublayers, references, payloads).

    Cached per file and modification time: a batch checks each of its
    outputs against every input.
    """
    real = os.path.realpath(path)
    try:
        mtime = os.stat(real).st_mtime_ns
    except OSError:
        return ()
    return _layer_files(real, mtime)
