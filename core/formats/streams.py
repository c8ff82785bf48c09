"""Where relative paths inside streamed data resolve.

Data read from standard input (or a file object) is copied to a temporary
file for readers that need a path (OpenUSD).  A relative asset path in it
(``@./base.usda@``, a sublayer or reference) must not resolve against that
temporary folder: keybake resolves it as if the data were a file in the
current working directory (a file object with a real file name: that
file's folder), which is where a shell user's relative paths point.
:func:`resolving_against` sets that folder while the reader runs;
:func:`stream_folder` is what the reader asks.
"""
from __future__ import annotations

import contextlib
import contextvars
import os

__all__ = ["resolving_against", "stream_folder", "folder_of"]

_FOLDER: contextvars.ContextVar = contextvars.ContextVar("keybake_stream_folder", default=None)


def folder_of(path_or_file) -> str:
    """The folder relative paths in streamed data resolve against.

    A path (a FIFO): its folder; a file object naming a real file: that
    file's folder; standard input (``"-"``) or any other stream: the current
    working directory.
    """
    if isinstance(path_or_file, (str, os.PathLike)) and str(path_or_file) != "-":
        return os.path.dirname(os.path.abspath(str(path_or_file)))
    name = getattr(path_or_file, "name", None)
    if isinstance(name, str) and os.path.isfile(name):
        return os.path.dirname(os.path.abspath(name))
    return os.getcwd()


@contextlib.contextmanager
def resolving_against(folder: str):
    """While active, :func:`stream_folder` is ``folder``."""
    token = _FOLDER.set(os.path.abspath(folder))
    try:
        yield
    finally:
        _FOLDER.reset(token)


def stream_folder() -> str | None:
    """The folder set by :func:`resolving_against`, or None when reading a real file."""
    return _FOLDER.get()
