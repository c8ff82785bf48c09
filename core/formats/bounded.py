"""Bounded input: no read without a limit, no device read as a file.

Every format reads its bytes through :func:`read_path` or :func:`read_stream`.
A regular file larger than :data:`MAX_READ_BYTES`, or a pipe (stdin, a FIFO)
that has not ended by then, is refused with the limit named; character and
block devices (``/dev/zero`` named ``shot.json``) are refused before any byte
is read.  Reading goes in chunks, so a SIGTERM handler runs between them (the
command line exits promptly with one line).
"""
from __future__ import annotations

import os
import stat

from ..errors import KeybakeError

__all__ = ["MAX_READ_BYTES", "CHUNK", "check_readable", "read_path", "read_buffer", "read_stream", "size_text"]

#: The most bytes keybake reads from one input (2 GiB): a keybake JSON
#: document of about 12 M samples (loading it peaks near 1.6x that); a stream
#: longer than this is refused once that much has arrived.
MAX_READ_BYTES = 2 * 1024 ** 3
#: Bytes per read call (a signal handler runs between calls).
CHUNK = 16 * 1024 ** 2

_KIND = {stat.S_IFCHR: "a character device", stat.S_IFBLK: "a block device", stat.S_IFSOCK: "a socket"}


def size_text(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if n < 1024 or unit == "TiB":
            return f"{n:.3g} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024
    return f"{n:.3g} TiB"  # pragma: no cover


def check_readable(path: str, limit: int | None = None) -> os.stat_result:
    """Refuse a path that is missing, a folder, unreadable, a device, or larger than ``limit``.

    A FIFO passes (it is read with :func:`read_stream`'s cap).  Returns its stat.
    """
    limit = MAX_READ_BYTES if limit is None else limit  # looked up now: tests and callers may lower it
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise KeybakeError("no such file", file=path) from None
    except OSError as e:
        raise KeybakeError(f"cannot read: {e.strerror}", file=path) from None
    if stat.S_ISDIR(st.st_mode):
        raise KeybakeError("is a directory, expected a file", file=path)
    kind = _KIND.get(stat.S_IFMT(st.st_mode))
    if kind:
        raise KeybakeError(f"expected a regular file or a pipe, got {kind}", file=path)
    if not os.access(path, os.R_OK):
        raise KeybakeError("permission denied: the file is not readable", file=path)
    if stat.S_ISREG(st.st_mode) and st.st_size > limit:
        raise KeybakeError(f"expected at most {size_text(limit)} (keybake's read limit), got {size_text(st.st_size)}",
                           file=path)
    return st


def read_stream(stream, label: str, limit: int | None = None) -> bytes:
    """All bytes of ``stream``, refusing once more than ``limit`` (default :data:`MAX_READ_BYTES`) arrive."""
    limit = MAX_READ_BYTES if limit is None else limit
    parts, total = [], 0
    while True:
        chunk = stream.read(min(CHUNK, limit + 1 - total))
        if isinstance(chunk, str):
            chunk = chunk.encode()
        if not chunk:
            return b"".join(parts)
        parts.append(chunk)
        total += len(chunk)
        if total > limit:
            raise KeybakeError(f"expected at most {size_text(limit)} (keybake's read limit), got more", file=label)


def read_path(path: str, label: str | None = None, limit: int | None = None) -> bytes:
    """The bytes of the file at ``path`` (checked by :func:`check_readable`), at most ``limit``."""
    label = label or path
    check_readable(path, limit)
    try:
        with open(path, "rb") as f:
            return read_stream(f, label, limit)
    except OSError as e:
        raise KeybakeError(f"cannot read: {e.strerror}", file=label) from None


def read_buffer(path: str, label: str | None = None, limit: int | None = None):
    """Like :func:`read_path`, without a second copy of the bytes: a bytearray for a regular file.

    The chunks are read straight into one buffer of the file's size, so the
    peak is the file once (:func:`read_stream` joins its chunks, which holds
    them twice for a moment).  Pipes and FIFOs go through :func:`read_stream`.
    """
    label = label or path
    st = check_readable(path, limit)
    if not stat.S_ISREG(st.st_mode):
        return read_path(path, label, limit)
    limit = MAX_READ_BYTES if limit is None else limit
    buffer = bytearray(min(st.st_size, limit) + 1)  # one spare byte: a file that grew is seen
    view, total = memoryview(buffer), 0
    try:
        with open(path, "rb", buffering=0) as f:
            while True:
                got = f.readinto(view[total:total + CHUNK])
                if not got:
                    break
                total += got
                if total == len(buffer):  # grew since the stat: the ordinary capped read says what to
                    view.release()
                    return read_path(path, label, limit)
    except OSError as e:
        raise KeybakeError(f"cannot read: {e.strerror}", file=label) from None
    view.release()
    del buffer[total:]
    return buffer
