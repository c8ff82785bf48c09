"""The one error type of keybake, and its warnings.

Every refusal the library makes is a :class:`KeybakeError` carrying three
parts, FILE, WHERE and WHAT, which the command line prints as
``keybake: error: FILE: WHERE: WHAT``.  Recoverable oddities (a non-unit
quaternion, dropped shear) are :class:`KeybakeWarning` issued through the
standard :mod:`warnings` machinery, so a caller can record them, silence them,
or turn them into errors (``--strict``).
"""
from __future__ import annotations

import warnings

__all__ = ["KeybakeError", "KeybakeWarning", "warn"]


class _Located:
    """FILE, WHERE and WHAT of a message, printed as ``FILE: WHERE: WHAT``."""

    def __init__(self, what: str, *, file: str | None = None, where: str | None = None):
        super().__init__(what)
        self.what = what
        self.file = file
        self.where = where

    def with_context(self, *, file: str | None = None, where: str | None = None):
        """Fill in FILE / WHERE if not already known, and return self."""
        if self.file is None:
            self.file = file
        if self.where is None:
            self.where = where
        return self

    def __str__(self) -> str:
        return ": ".join(p for p in (self.file, self.where, self.what) if p)


class KeybakeError(_Located, Exception):
    """A job that cannot be done: bad input, bad options, unwritable output.

    Parameters
    ----------
    what : str
        What was found and what was expected ("expected 4 numbers, got 3").
    file : str, optional
        The file concerned ("-" for stdin), if any.
    where : str, optional
        A JSON pointer, ``line:column``, prim path and time, or track name.
    """


class KeybakeWarning(_Located, UserWarning):
    """Something was repaired or dropped; the job still ran (same parts as :class:`KeybakeError`)."""


def warn(what: str, *, file: str | None = None, where: str | None = None, pointer: str | None = None) -> None:
    """Issue a :class:`KeybakeWarning` (an error under ``--strict``).

    ``pointer`` (e.g. ``"rotation/3"``) lets a reader with JSON pointers
    relocate the warning onto the value it came from.
    """
    w = KeybakeWarning(what, file=file, where=where)
    if pointer is not None:
        w.pointer = pointer
    warnings.warn(w, stacklevel=2)
