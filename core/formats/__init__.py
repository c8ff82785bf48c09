"""The format registry, and :func:`load` / :func:`save` for every format in it.

A :class:`Format` reads a path (or bytes, for stdin) into an
:class:`~keybake.model.Animation` and writes one to a path; it declares its
extensions and its reader/writer options as data (:mod:`keybake.formats.base`).
This module holds what is the same for every format: choosing one by
extension or name, checking options against the declaration
(:func:`resolve_options`), applying ``select`` (:func:`select_tracks`), where a
batch writes (:func:`batch_target`), and writing atomically
(:func:`~keybake.formats.atomic.atomic_output`: a failed run leaves an
existing output untouched and no partial file).

Adding a format is one module declaring a :class:`Format` plus one
:func:`register` line at the end of this file.
"""
from __future__ import annotations

import os
import stat
import sys
import tempfile

from ..errors import KeybakeError, warn
from ..model import Animation
from ..selection import prim_globs, track_matches
from .atomic import atomic_output, check_destination, oserror, write_all
from .base import Format, Option
from .bounded import MAX_READ_BYTES, check_readable, read_stream
from .inputs import check_not_input, check_side_file
from .streams import folder_of, resolving_against

__all__ = ["Format", "Option", "register", "format_for", "load", "save", "atomic_output", "check_destination",
           "FORMATS", "batch_target", "select_tracks", "resolve_options", "check_output", "check_not_input",
           "extension", "check_side_file", "MAX_READ_BYTES", "USDC_MAGIC", "BYTES_PER_SAMPLE", "bytes_per_sample"]


#: The registry: format name -> :class:`Format`, in registration order (live:
#: the command line reads it at parse time).
FORMATS: dict[str, Format] = {}

#: The format of ``-`` (stdin/stdout) when none is named.
STDIO_FORMAT = "json"


#: Keywords of :func:`load` / :func:`save` themselves, which no format option may take.
RESERVED_OPTIONS = frozenset({"select", "format", "label", "final_path", "force", "inputs"})

#: Peak bytes per sample (one track, one time) of a bake written to each
#: extension: resample plus write, measured with bench/memory_per_sample.py
#: (slope of peak RSS over 0.2-1.6 M samples: JSON 101, .usda 417, .usdc 808;
#: a .usdc bake of 4 M samples peaked at 1.1 KB per sample), rounded up.
#: The sample guard (``max_memory``) multiplies by these.
BYTES_PER_SAMPLE = {".json": 128, ".usda": 512, ".usdc": 1100, ".usd": 1100}

#: The first bytes of a binary USD (crate) file.
USDC_MAGIC = b"PXR-USDC"


def register(fmt: Format) -> Format:
    """Add ``fmt`` to :data:`FORMATS` (replacing one of the same name); return it.

    Raises
    ------
    ValueError
        If one of its option names is reserved, or is a reader option of one
        format and a writer option of another (the command line has one flag
        per name, so a name means one thing).
    """
    others = [f for f in FORMATS.values() if f.name != fmt.name]
    for role, other_role in (("input", "output"), ("output", "input")):
        for option in fmt.options(role):
            if option.name in RESERVED_OPTIONS:
                raise ValueError(f"format {fmt.name!r}: option name {option.name!r} is reserved")
            clash = [f.name for f in others + [fmt] if any(o.name == option.name for o in f.options(other_role))]
            if clash:
                raise ValueError(f"format {fmt.name!r}: {role} option {option.name!r} is an {other_role} option "
                                 f"of {', '.join(clash)}; expected distinct names")
    FORMATS[fmt.name] = fmt
    return fmt


def format_for(path: str | None, format: str | None = None, *, role: str = "input") -> Format:
    """The :class:`Format` for ``path`` (by extension) or the named ``format``.

    ``path`` None or ``"-"`` means stdin/stdout: :data:`STDIO_FORMAT` unless
    ``format`` names another.
    """
    if format:
        key = format.lower().lstrip(".")
        for fmt in FORMATS.values():
            if key == fmt.name or "." + key in fmt.extensions:
                return fmt
        raise KeybakeError(f"expected one of {', '.join(FORMATS)}, got {format!r}", param=f"{role}_format")
    if path in (None, "-"):
        return FORMATS[STDIO_FORMAT]
    ext = extension(path)
    for fmt in FORMATS.values():
        if ext in fmt.extensions:
            return fmt
    known = sorted(e for f in FORMATS.values() for e in f.extensions)
    raise KeybakeError(
        f"unsupported extension {ext or '(none)'!r}; expected one of {', '.join(known)} (or {{{role}_format}})",
        file=str(path), mentions=(f"{role}_format",),
    )


def extension(path) -> str:
    """The extension of ``path``, lower case; a name that is only an extension (``.json``) has that one."""
    name = os.path.basename(str(path))
    ext = os.path.splitext(name)[1]
    if not ext and name.startswith(".") and len(name) > 1 and "." not in name[1:]:
        ext = name  # os.path.splitext(".json") sees a hidden file without extension
    return ext.lower()


def bytes_per_sample(path, format: str | None = None) -> float:
    """Measured peak bytes per sample of a bake written to ``path`` (``-``: the format's stdout form)."""
    fmt = format_for(None if str(path) == "-" else path, format, role="output")
    ext = fmt.stdio_extension if str(path) == "-" or format else extension(path)
    if ext not in BYTES_PER_SAMPLE:
        ext = next((e for e in fmt.write_extensions if e in BYTES_PER_SAMPLE), None)
    return float(BYTES_PER_SAMPLE.get(ext, max(BYTES_PER_SAMPLE.values())))


def batch_target(path: str, out_dir: str, *, input_format: str | None = None,
                 output_format: str | None = None) -> str:
    """Where a batch writes the bake of ``path`` inside ``out_dir``.

    The rule: the output has the input's base name.  Its format is
    ``output_format`` if given, else the input's own format.  Its extension
    is the input's extension if that format writes it (``shot.usdc`` stays
    ``.usdc``), else the format's first ``write_extensions`` entry (a
    ``.json`` input baked to USD becomes ``.usda``; a read-only ``.usdz``
    becomes what USD writes first).  Standard input (``-``) is named
    ``stdin`` with the extension of its format.
    """
    if str(path) == "-":
        base, ext = "stdin", format_for(None, input_format).stdio_extension
    else:
        name = os.path.basename(str(path))
        ext = extension(name)
        base = name[:len(name) - len(ext)] if ext else name
    source = format_for(None if str(path) == "-" else path, input_format)
    target = format_for(None, output_format, role="output") if output_format else source
    if not target.writes(ext):
        ext = target.write_extensions[0]
    return os.path.join(out_dir, base + ext)


def resolve_options(fmt: Format, options: dict, role: str, label: str) -> dict:
    """``options`` checked against what ``fmt`` declares, with its defaults filled in.

    Parameters
    ----------
    fmt : Format
    options : dict
        Reader (``role="input"``) or writer (``role="output"``) options as given.
    label : str
        The file, for the message ("baked.json", "-").

    Raises
    ------
    KeybakeError
        With ``param`` set to the option: one ``fmt`` does not declare
        (``only for USD output, got JSON output baked.json``), or a value
        outside the option's ``choices``.
    """
    declared = {o.name: o for o in fmt.options(role)}
    for name, value in options.items():
        option = declared.get(name)
        if option is None:
            owners = [f.title for f in FORMATS.values() if any(o.name == name for o in f.options(role))]
            if owners:
                raise KeybakeError(f"only for {' or '.join(owners)} {role}, got {fmt.title} {role} {label}", param=name)
            raise KeybakeError(f"expected one of {', '.join(declared) or 'no options'} for {fmt.title} {role}, "
                               f"got {name!r}", param=name)
        if option.choices is not None and value not in option.choices:
            raise KeybakeError(f"expected one of {', '.join(map(str, option.choices))}, got {value!r}", param=name)
    defaults = {o.name: o.default for o in declared.values() if o.default is not None}
    return {**defaults, **options}


def check_output(path: str, format: str | None = None, *, inputs=(), force: bool = False, **options) -> None:
    """Refuse early what :func:`save` would refuse after a long bake.

    An output that is one of ``inputs`` (:func:`check_not_input`, unless
    ``force``), an output folder that cannot be written
    (:func:`check_destination`), an extension no format writes, an option
    the output format does not take or a value outside its choices: the same
    :class:`KeybakeError` as :func:`save` raises, before any work is done.
    """
    check_destination(path)
    fmt = format_for(None if str(path) == "-" else path, format, role="output")
    resolve_options(fmt, options, "output", str(path))
    check_not_input(path, inputs, force=force, usd_layout=_layout(path, format, options))


def _layout(path, format, options) -> str | None:
    """The USD layout an output will be written with (the writer's declared default if not given)."""
    if "usd_layout" in options:
        return options["usd_layout"]
    try:
        fmt = format_for(None if str(path) == "-" else path, format, role="output")
    except KeybakeError:
        return None
    return next((o.default for o in fmt.options("output") if o.name == "usd_layout"), None)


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


def select_tracks(animation: Animation, select, *, file: str | None = None) -> Animation:
    """Keep the tracks matching any pattern of ``select`` (globs, ``PATH[JOINT]``, ``PATH/**``: :mod:`keybake.selection`).

    The one place a selection is applied and judged, for every format.  A
    selection that matches nothing is a warning naming the globs and the file.
    """
    if not select:
        return animation
    keep = tuple(t for t in animation.tracks if any(track_matches(t.name, t.joint, g) for g in select))
    if not keep:
        # issue 9 makes this an error unless allow_empty: replace this line with a raise
        warn(f"{' '.join(select)} matched no track", file=file, param="select")
    return animation.replace(tracks=keep)


def load(path_or_file, format: str | None = None, *, select=None, **options) -> Animation:
    """Read an animation.

    Parameters
    ----------
    path_or_file : str, os.PathLike or binary file object
        ``"-"`` reads standard input.
    format : str, optional
        A registered format's name (``"json"``, ``"usd"``); default: by
        extension (stdin: :data:`STDIO_FORMAT`).
    select : list of str, optional
        fnmatch globs on track names (prim paths); only matching tracks are
        kept, whatever the format (:func:`select_tracks`).
    **options
        Reader options the format declares (``Format.reader_options``); one
        it does not declare is a :class:`KeybakeError` naming it.
    """
    label = _label(path_or_file)
    fmt = format_for(None if label == "-" else label, format)  # a file object: by its name, if any
    options = resolve_options(fmt, options, "input", label)
    if select and fmt.reads_selection:
        options["select"] = prim_globs(select)  # PATH[JOINT] and PATH/** as plain prim globs
    try:
        animation = _read(path_or_file, fmt, **options)
    except KeybakeError as e:  # every refusal of a reader names the file it read
        raise e.with_context(file=label)
    except UnicodeDecodeError:  # e.g. OpenUSD's own error text quoting the undecodable bytes
        raise KeybakeError(f"expected a valid {fmt.title} file, got bytes that are not UTF-8 text",
                           file=label) from None
    return select_tracks(animation, select, file=label)


def _read(path_or_file, fmt: Format, **options) -> Animation:
    label = _label(path_or_file)
    if isinstance(path_or_file, (str, os.PathLike)) and str(path_or_file) != "-":
        path = str(path_or_file)
        # no devices; a format that parses bytes (JSON) reads at most MAX_READ_BYTES, one whose library
        # maps or seeks the file (USD) is not capped: a production stage may be larger
        st = check_readable(path, None if fmt.loads is not None else float("inf"))
        if stat.S_ISREG(st.st_mode):
            return fmt.read(path, **options)
        try:
            with open(path, "rb") as f:  # a FIFO: read it once, with the cap, like stdin
                data = read_stream(f, label)
        except OSError as e:
            raise KeybakeError(f"cannot read: {e.strerror}", file=label) from None
    else:
        stream = _stdio("stdin") if str(path_or_file) == "-" else path_or_file
        data = read_stream(stream, label)
    if fmt.loads is not None:
        return fmt.loads(data, label, **options)
    # a reader of paths: the stream goes to a temporary file whose extension
    # says what the bytes are (USD picks text or crate by extension); relative
    # paths in it resolve as if it were a file in the current folder (streams.py)
    ext = ".usdc" if data.startswith(USDC_MAGIC) and ".usdc" in fmt.extensions else fmt.stdio_extension
    with tempfile.TemporaryDirectory(prefix="keybake-") as tmp, resolving_against(folder_of(path_or_file)):
        path = os.path.join(tmp, "stdin" + ext)
        with open(path, "wb") as f:
            f.write(data)
        return fmt.read(path, label=label, **options)


def save(animation: Animation, path_or_file, format: str | None = None, *, force: bool = False, **options) -> None:
    """Write an animation atomically.

    Parameters
    ----------
    animation : Animation
    path_or_file : str, os.PathLike or binary file object
        ``"-"`` writes standard output.
    format : str, optional
        A registered format's name; default: by extension (stdout:
        :data:`STDIO_FORMAT`).
    force : bool
        Allow writing over the file the animation was read from
        (``animation.source_path``); refused by default
        (:func:`check_not_input`).
    **options
        Writer options the format declares (``Format.writer_options``, e.g.
        USD's ``usd_layout``, ``usd_ops``, ``precision``); one it does not
        declare is a :class:`KeybakeError` naming it and the format.
    """
    label = _label(path_or_file)
    if isinstance(path_or_file, (str, os.PathLike)) and str(path_or_file) != "-":
        final = str(path_or_file)
        fmt = format_for(final, format, role="output")
        options = resolve_options(fmt, options, "output", label)
        check_not_input(final, [animation.source_path], force=force, usd_layout=options.get("usd_layout"))
        with atomic_output(final) as tmp:
            fmt.write(animation, tmp, final_path=final, **options)
        return
    fmt = format_for(None, format, role="output")
    options = resolve_options(fmt, options, "output", label)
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
        write_all(stream, data)
        stream.flush()
    except BrokenPipeError:
        raise  # the reader went away (``| head``): the CLI exits quietly
    except OSError as e:
        raise oserror(e, label) from None


# -- the built-in formats: one registration line each ------------------------------

from . import gltf, json_format, usd  # noqa: E402

register(json_format.FORMAT)
register(usd.FORMAT)
register(gltf.FORMAT)
