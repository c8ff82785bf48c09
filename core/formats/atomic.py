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

__all__ = ["atomic_outputs", "atomic_output", "check_destination", "oserror", "write_all", "temp_prefix", "NAME_MAX"]

#: Longest file name (bytes) the temporary name may take: the usual NAME_MAX.
NAME_MAX = 255
#: What the temporary name adds to the base name: ``.`` + ``.`` + 8 random
#: characters (mkstemp) + ``.keybake-tmp`` + the extension.
_TEMP_OVERHEAD = 2 + 8 + len(".keybake-tmp")


def temp_prefix(base: str, ext: str) -> str:
    """``.BASE.`` for the temporary name, BASE cut (at a character) so the whole name fits NAME_MAX.

    A legal 250-byte output name must not fail because its temporary
    sibling is longer than the file system allows.
    """
    room = NAME_MAX - _TEMP_OVERHEAD - len(os.fsencode(ext))
    while base and len(os.fsencode(base)) > room:
        base = base[:-1]  # by character: never half a UTF-8 sequence
    return f".{base}."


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
    with atomic_outputs([final_path]) as (tmp,):
        yield tmp


def _staged(label: str) -> tuple[str, str]:
    """(temporary file beside the real destination, real destination) of output ``label``."""
    check_destination(label)
    final_path = os.path.realpath(label)
    base, ext = os.path.splitext(os.path.basename(final_path))
    try:
        fd, tmp = tempfile.mkstemp(prefix=temp_prefix(base, ext), suffix=f".keybake-tmp{ext}",
                                   dir=os.path.dirname(final_path))
        os.close(fd)
    except OSError as e:
        raise oserror(e, label, "cannot create a file in the output folder") from None
    return tmp, final_path


def _settle(tmp: str, final_path: str) -> None:
    """Flush ``tmp`` to disk and give it the destination's permissions (a new file: 0666 minus the umask)."""
    with open(tmp, "rb+") as f:
        os.fsync(f.fileno())
    if os.path.exists(final_path):
        with contextlib.suppress(OSError):
            os.chmod(tmp, os.stat(final_path).st_mode & 0o7777)
    else:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)


@contextlib.contextmanager
def atomic_outputs(final_paths):
    """Yield one temporary path per regular-file destination; rename them all over only when all were written.

    All or nothing (a mesh sequence, one file per sample): on any
    exception every temporary file is removed and no destination is
    touched.  The renames come last, one ``os.replace`` each.
    """
    staged: list = []
    label = None
    try:
        for label in final_paths:
            staged.append(_staged(label))
        yield [tmp for tmp, _ in staged]
        for (tmp, final_path), label in zip(staged, final_paths):
            _settle(tmp, final_path)
        for (tmp, final_path), label in zip(staged, final_paths):
            os.replace(tmp, final_path)
    except BaseException as exc:
        for tmp, _ in staged:
            with contextlib.suppress(OSError):
                os.remove(tmp)
        if isinstance(exc, OSError) and not isinstance(exc, BrokenPipeError):
            raise oserror(exc, label) from None
        raise
