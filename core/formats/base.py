"""What a file format declares: :class:`Format` and its :class:`Option` s.

A format is an object in the registry (:data:`keybake.formats.FORMATS`): its
extensions, whether it reads stdin / writes stdout, and the options its reader
and writer take, as data.  The command line builds ``--input-format``,
``--output-format`` and every reader/writer flag from these declarations, so
it knows no format by name.  Declarations must be cheap to import: a format
whose library is heavy (OpenUSD) declares ``read``/``write`` as functions that
import it when first called.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Optional

__all__ = ["Format", "Option"]


@dataclass(frozen=True)
class Option:
    """One reader or writer option.

    Parameters
    ----------
    name : str
        The Python keyword (``usd_layout``); the command line spells it
        ``--usd-layout``.
    default : object
        The value used when the option is not given.
    choices : tuple of str, optional
        The allowed values, if they are a fixed set.
    type : type
        ``str``, ``float`` or ``int``.
    help : str
        One line for ``--help`` and docs.
    """

    name: str
    default: Any = None
    choices: Optional[tuple] = None
    type: type = str
    help: str = ""


@dataclass(frozen=True)
class Format:
    """One file format.

    Parameters
    ----------
    name : str
        Registry key and ``--input-format`` / ``--output-format`` value.
    extensions : tuple of str
        Extensions it reads (lower case, with the dot).
    read : callable
        ``read(path, *, label=None, **reader_options) -> Animation``.
    write : callable
        ``write(animation, tmp_path, *, final_path, **writer_options)``;
        ``tmp_path`` has the same extension as ``final_path``.
    loads, dumps : callable, optional
        ``loads(data: bytes, label, **reader_options) -> Animation`` and
        ``dumps(animation, **writer_options) -> bytes`` for stdin/stdout
        without a temporary file.
    stdio_extension : str
        Extension given to stdin/stdout data when ``loads``/``dumps`` are absent.
    title : str
        Name in messages ("USD"); default ``name`` upper-cased.
    write_extensions : tuple of str, optional
        Extensions it writes; default ``extensions``.
    reader_options, writer_options : tuple of Option
        What its reader / writer accept besides the path.
    reads_selection : bool
        The reader takes ``select`` (a list of globs on track names) and may
        skip unselected tracks while reading, as an optimisation only:
        :func:`keybake.formats.load` still filters and reports an empty
        selection itself, the same way for every format.
    """

    name: str
    extensions: tuple
    read: Callable
    write: Callable
    loads: Optional[Callable] = None
    dumps: Optional[Callable] = None
    stdio_extension: str = ""
    title: str = ""
    write_extensions: Optional[tuple] = None
    reader_options: tuple = ()
    writer_options: tuple = ()
    reads_selection: bool = False

    def options(self, role: str) -> tuple:
        """The reader (``role="input"``) or writer (``role="output"``) options."""
        return self.reader_options if role == "input" else self.writer_options

    def writes(self, extension: str) -> bool:
        """True if ``extension`` (``".usdc"``, any case) is one this format writes."""
        return extension.lower() in self.write_extensions

    def __post_init__(self):
        if not self.title:
            object.__setattr__(self, "title", self.name.upper())
        if self.write_extensions is None:
            object.__setattr__(self, "write_extensions", tuple(self.extensions))
