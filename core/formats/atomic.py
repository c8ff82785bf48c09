"""Atomic output: a failed or interrupted write leaves an existing file as it was.

Every write goes through :func:`atomic_output`: a temporary file in the
destination folder, flushed and fsynced, then renamed over the destination.
"""
from __future__ import annotations

import contextlib
import errno
import os
import shutil
import stat
import tempfile

from ..errors import KeybakeError

__all__ = ["atomic_output", "check_destination", "oserror", "write_all"]


def oserror(e: OSError, path: str, doing: str = "cannot write") -> KeybakeError:
    reason = e.strerror or str(e)
    if e.errno == errno.ENOSPC:
        reason += " (disk full)"
    return KeybakeError(f"{doing}: {reason}", file=path)


def write_all(stream, data: bytes) -> None:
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
                raise oserror(e, label) from None
        return
    check_destination(label)
    final_path = os.path.realpath(final_path)
    folder = os.path.dirname(final_path)
    base, ext = os.path.splitext(os.path.basename(final_path))
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{base}.", suffix=f".keybake-tmp{ext}", dir=folder)
        os.close(fd)
    except OSError as e:
        raise oserror(e, label, "cannot create a file in the output folder") from None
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
            raise oserror(exc, label) from None
        raise
