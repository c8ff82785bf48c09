"""Readers and writers behind one interface, chosen by extension or name.

A :class:`Format` reads a path (or bytes, for stdin) into an
:class:`~keybake.model.Animation` and writes one to a path.  Every write goes
through :func:`atomic_output`: a temporary file in the destination folder,
flushed and fsynced, then renamed over the destination, so a failed run leaves
an existing output untouched and no partial file.
"""
from __future__ import annotations

import contextlib
import fnmatch
import errno
import io
import os
import shutil
import stat
import sys
import tempfile

from ..errors import KeybakeError, warn
from ..model import Animation
from .base import Format, Option

__all__ = ["Format", "Option", "register", "format_for", "load", "save", "atomic_output", "check_destination", "FORMATS"]


FORMATS: dict[str, Format] = {}


def register(fmt: Format) -> Format:
    FORMATS[fmt.name] = fmt
    return fmt


def format_for(path: str | None, format: str | None = None, *, role: str = "input") -> Format:
    """The :class:`Format` for ``path`` (by extension) or the named ``format``."""
    if format:
        key = format.lower().lstrip(".")
        for fmt in FORMATS.values():
            if key == fmt.name or "." + key in fmt.extensions:
                return fmt
        raise KeybakeError(f"unknown {role} format {format!r}; expected one of {sorted(FORMATS)}")
    if path in (None, "-"):
        return FORMATS["json"]
    ext = os.path.splitext(str(path))[1].lower()
    for fmt in FORMATS.values():
        if ext in fmt.extensions:
            return fmt
    known = sorted(e for f in FORMATS.values() for e in f.extensions)
    raise KeybakeError(
        f"unsupported extension {ext or '(none)'!r}; expected one of {', '.join(known)} (or --{role}-format)",
        file=str(path),
    )


def _label(path_or_file) -> str:
    if isinstance(path_or_file, (str, os.PathLike)):
        return str(path_or_file)
    return getattr(path_or_file, "name", "-") if not isinstance(getattr(path_or_file, "name", None), int) else "-"


def _stdio(name: str):
    """The binary stream of stdin/stdout, or a KeybakeError when it is closed (``<&-``, ``>&-``)."""
    stream = getattr(sys, name)
    if stream is None:
        raise KeybakeError(f"standard {name[3:]}put is closed; expected an open stream for '-'", file="-")
    return getattr(stream, "buffer", stream)


def load(path_or_file, format: str | None = None, **options) -> Animation:
    """Read an animation.

    Parameters
    ----------
    path_or_file : str, os.PathLike or binary file object
        ``"-"`` reads standard input.
    format : str, optional
        ``"json"`` or ``"usd"``; default: by extension (stdin: JSON).
    **options
        ``select``: a list of fnmatch globs on track names (prim paths);
        only matching tracks are kept, whatever the format.
    """
    animation = _read(path_or_file, format, **options)
    select = options.get("select")
    if select:
        keep = tuple(t for t in animation.tracks if any(fnmatch.fnmatchcase(t.name, g) for g in select))
        if not keep and animation.tracks:
            warn(f"--select {' '.join(select)} matched none of the {len(animation.tracks)} tracks", file=_label(path_or_file))
        animation = animation.replace(tracks=keep)
    return animation


def _read(path_or_file, format, **options) -> Animation:
    label = _label(path_or_file)
    if isinstance(path_or_file, (str, os.PathLike)) and str(path_or_file) != "-":
        path = str(path_or_file)
        fmt = format_for(path, format)
        if not os.path.exists(path):
            raise KeybakeError("no such file", file=path)
        if os.path.isdir(path):
            raise KeybakeError("is a directory, expected a file", file=path)
        if not os.access(path, os.R_OK):
            raise KeybakeError("permission denied: the file is not readable", file=path)
        return fmt.read(path, **options)
    stream = _stdio("stdin") if str(path_or_file) == "-" else path_or_file
    data = stream.read()
    if isinstance(data, str):
        data = data.encode()
    fmt = format_for(None if label == "-" else label, format)
    if fmt.loads is not None:
        return fmt.loads(data, label, **options)
    with tempfile.TemporaryDirectory(prefix="keybake-") as tmp:
        path = os.path.join(tmp, "stdin" + fmt.stdio_extension)
        with open(path, "wb") as f:
            f.write(data)
        return fmt.read(path, label=label, **options)


def save(animation: Animation, path_or_file, format: str | None = None, **options) -> None:
    """Write an animation atomically.

    Parameters
    ----------
    animation : Animation
    path_or_file : str, os.PathLike or binary file object
        ``"-"`` writes standard output.
    format : str, optional
        ``"json"`` or ``"usd"``; default: by extension (stdout: JSON).
    **options
        Writer options (USD: ``usd_layout``, ``usd_ops``, ``precision``).
    """
    if isinstance(path_or_file, (str, os.PathLike)) and str(path_or_file) != "-":
        final = str(path_or_file)
        fmt = format_for(final, format, role="output")
        with atomic_output(final) as tmp:
            fmt.write(animation, tmp, final_path=final, **options)
        return
    fmt = format_for(None, format, role="output")
    stream = _stdio("stdout") if str(path_or_file) == "-" else path_or_file
    if fmt.dumps is not None:
        data = fmt.dumps(animation, **options)
    else:
        with tempfile.TemporaryDirectory(prefix="keybake-") as tmp:
            path = os.path.join(tmp, "stdout" + fmt.stdio_extension)
            fmt.write(animation, path, final_path=path, **options)
            with open(path, "rb") as f:
                data = f.read()
    try:
        _write_all(stream, data)
        stream.flush()
    except BrokenPipeError:
        raise  # the reader went away (``| head``): the CLI exits quietly
    except OSError as e:
        raise _oserror(e, _label(path_or_file)) from None


def _oserror(e: OSError, path: str, doing: str = "cannot write") -> KeybakeError:
    reason = e.strerror or str(e)
    if e.errno == errno.ENOSPC:
        reason += " (disk full)"
    return KeybakeError(f"{doing}: {reason}", file=path)


def _write_all(stream, data: bytes) -> None:
    """Write all of ``data``: a pipe may take a large write only in part."""
    view = memoryview(data)
    while view:
        n = stream.write(view)
        if n is None:  # an unbuffered/text-like stream that does not report
            return
        if n <= 0:
            raise BrokenPipeError(errno.EPIPE, "the reader took no more data")
        view = view[n:]


def check_destination(path: str) -> None:
    """Refuse early an output path that cannot be written (missing or read-only folder, a directory).

    ``"-"`` and non-regular files (FIFOs, ``/dev/stdout``) pass: they are
    written in place.
    """
    if str(path) == "-":
        return
    final = os.path.realpath(path)
    if os.path.exists(final) and not os.path.isdir(final) and not os.path.isfile(final):
        return
    folder = os.path.dirname(final)
    if not os.path.isdir(folder):
        raise KeybakeError("output folder does not exist", file=str(path))
    if not os.access(folder, os.W_OK):
        raise KeybakeError("permission denied: the output folder is not writable", file=str(path))
    if os.path.isdir(final):
        raise KeybakeError("is a directory, expected a file path", file=str(path))


@contextlib.contextmanager
def atomic_output(final_path: str):
    """Yield a temporary path beside ``final_path``; rename it over on success.

    The temporary name keeps the extension (USD picks its file format by
    extension).  On any exception, KeyboardInterrupt and SystemExit (SIGTERM)
    included, the temporary file is removed and ``final_path`` is left as it
    was.  An OSError (disk full, permission denied) becomes a
    :class:`KeybakeError` naming ``final_path``.

    A symlink destination is followed (the link is kept, its target
    replaced).  A destination that exists but is not a regular file (a FIFO,
    ``/dev/stdout``, a character device) cannot be replaced atomically: the
    complete output is first written to a temporary file elsewhere, then
    copied into it.
    """
    label = final_path
    try:
        mode = os.stat(final_path).st_mode  # follows symlinks (/dev/stdout -> /proc/self/fd/1)
    except OSError:
        mode = None
    if mode is not None and not stat.S_ISDIR(mode) and not stat.S_ISREG(mode):
        ext = os.path.splitext(final_path)[1]
        with tempfile.TemporaryDirectory(prefix="keybake-") as tmpdir:
            tmp = os.path.join(tmpdir, "output" + ext)
            try:
                yield tmp
                with open(tmp, "rb") as src, open(final_path, "wb") as dst:
                    shutil.copyfileobj(src, dst)
            except BrokenPipeError:
                raise
            except OSError as e:
                raise _oserror(e, label) from None
        return
    check_destination(label)
    final_path = os.path.realpath(final_path)
    folder = os.path.dirname(final_path)
    base, ext = os.path.splitext(os.path.basename(final_path))
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{base}.", suffix=f".keybake-tmp{ext}", dir=folder)
        os.close(fd)
    except OSError as e:
        raise _oserror(e, label, "cannot create a file in the output folder") from None
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        if os.path.exists(final_path):
            with contextlib.suppress(OSError):
                os.chmod(tmp, os.stat(final_path).st_mode & 0o7777)
        else:
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, final_path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.remove(tmp)
        if isinstance(exc, OSError) and not isinstance(exc, BrokenPipeError):
            raise _oserror(exc, label) from None
        raise


# Built-in formats, one line each (json_format registers itself on import).
from . import json_format, usd  # noqa: E402,F401
register(usd.FORMAT)
