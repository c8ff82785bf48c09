"""The one error type of keybake, and its warnings.

Every refusal the library makes is a :class:`KeybakeError` carrying FILE,
WHERE and WHAT, which the command line prints as
``keybake: error: FILE: WHERE: WHAT``.  WHERE is not a string that code
parses: it is rendered from structured fields that the layer knowing them
fills in (:meth:`_Located.with_context`):

* ``track`` -- the track label (``/World/Arm`` or ``/Anim[hip/knee]``);
* ``time`` -- a time code;
* ``channel`` and ``key`` -- e.g. ``rotation`` and key index 3;
* ``pointer`` -- a JSON pointer (``/tracks/0/rotation/3``), set by a reader
  that knows where the track came from in its document;
* ``param`` -- the name of a library parameter (``fps``, ``end``,
  ``usd_ops``); the command line prints its own flag for it (``--fps``), so
  core never knows flag names;
* ``where`` -- a free-form location when none of the above fits
  (``line 3 column 5``).

WHAT may name other parameters too, as ``{name}`` placeholders listed in
``mentions`` ("raise the limit with {max_samples}"), rendered the same way.

Recoverable oddities (a non-unit quaternion, dropped shear) are
:class:`KeybakeWarning` issued through the standard :mod:`warnings`
machinery, so a caller can record them, silence them, or turn them into
errors (``--strict``).
"""
from __future__ import annotations

import re
import warnings

__all__ = ["KeybakeError", "KeybakeWarning", "warn", "expect_choice", "LOCATION_FIELDS"]

#: The structured parts of a location, in the order they are rendered.
LOCATION_FIELDS = ("where", "pointer", "track", "channel", "key", "time", "param")
_PLACEHOLDER = re.compile(r"\{(\w+)\}")


def _num(x) -> str:
    text = repr(float(x))
    return text[:-2] if text.endswith(".0") else text


class _Located:
    """FILE, WHERE (structured) and WHAT of a message, printed as ``FILE: WHERE: WHAT``."""

    def __init__(self, what: str, *, file: str | None = None, where: str | None = None,
                 track: str | None = None, time: float | None = None, channel: str | None = None,
                 key: int | None = None, pointer: str | None = None, param: str | None = None,
                 mentions: tuple = ()):
        self.template = what
        self.mentions = tuple(mentions)
        what = self._what(None)
        super().__init__(what)
        self.what = what
        self.file = file
        self.where = where
        self.track = track
        self.time = time
        self.channel = channel
        self.key = key
        self.pointer = pointer
        self.param = param

    def _what(self, flag_for) -> str:
        """WHAT with each ``{param}`` of :attr:`mentions` spelled by ``flag_for`` (default: its name)."""
        if not self.mentions:
            return self.template
        # only the placeholders named in mentions: a file name with braces in WHAT stays as it is
        return _PLACEHOLDER.sub(lambda m: (flag_for(m[1]) if flag_for else m[1]) if m[1] in self.mentions else m[0],
                                self.template)

    def append(self, text: str):
        """Add ``text`` to WHAT (a detail the catching layer knows); return self."""
        self.template += text
        self.what += text
        self.args = (self.what,)
        return self

    def with_context(self, **fields):
        """Fill in any of ``file`` and the location fields not already known; return self."""
        for name, value in fields.items():
            if name != "file" and name not in LOCATION_FIELDS:
                raise TypeError(f"unknown location field {name!r}")
            if getattr(self, name) is None:
                setattr(self, name, value)
        return self

    def location(self, flag_for=None) -> str:
        """WHERE as printed.

        Parameters
        ----------
        flag_for : callable, optional
            Maps a parameter name (``fps``) to what the user typed for it
            (``--fps``); default: the parameter name itself.
        """
        if self.where is not None:
            return self.where
        if self.pointer is not None:
            head = self.pointer
        else:
            parts = []
            if self.track is not None:
                parts.append(self.track)
            if self.channel is not None:
                parts.append(self.channel + ("" if self.key is None else f"[{self.key}]"))
            head = ": ".join(parts)
        if self.time is not None:
            head = f"{head} t={_num(self.time)}" if head else f"t={_num(self.time)}"
        if self.param is not None:
            flag = flag_for(self.param) if flag_for else self.param
            head = f"{head}: {flag}" if head else flag
        return head

    def render(self, flag_for=None) -> str:
        """``FILE: WHERE: WHAT`` with the empty parts left out."""
        what = self._what(flag_for) if flag_for else self.what
        return ": ".join(p for p in (self.file, self.location(flag_for), what) if p)

    def __str__(self) -> str:
        return self.render()


class KeybakeError(_Located, Exception):
    """A job that cannot be done: bad input, bad options, unwritable output.

    Parameters
    ----------
    what : str
        What was found and what was expected ("expected 4 numbers, got 3").
    file : str, optional
        The file concerned ("-" for stdin), if any.
    where, track, time, channel, key, pointer, param : optional
        The location, as structured fields (see the module docstring).
    mentions : tuple of str, optional
        Parameter names that ``what`` refers to as ``{name}`` placeholders
        ("narrow {start}/{end}"): the library prints the names, the command
        line its flags (``--start``), so core never spells a flag.
    """


class KeybakeWarning(_Located, UserWarning):
    """Something was repaired or dropped; the job still ran (same parts as :class:`KeybakeError`)."""


def warn(what: str, **location) -> None:
    """Issue a :class:`KeybakeWarning` (an error under ``--strict``).

    ``location`` takes ``file`` and the fields of :data:`LOCATION_FIELDS`;
    a reader that catches the warning can fill in more of them (a JSON
    reader adds the ``pointer`` of the track the warning came from).
    """
    warnings.warn(KeybakeWarning(what, **location), stacklevel=2)


def expect_choice(value, choices, param: str, *, context: str = "") -> None:
    """Refuse ``value`` unless it is one of ``choices``: "expected one of a, b[ context], got 'x'" naming ``param``."""
    if value not in choices:
        raise KeybakeError(f"expected one of {', '.join(map(str, choices))}{context}, got {value!r}", param=param)

