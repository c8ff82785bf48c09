"""Batches: bake many files, in parallel on any executor, all or nothing.

:func:`batch` takes jobs ``(input, output, options)`` and an optional
:class:`concurrent.futures.Executor` (a ``ProcessPoolExecutor``, a Dask
``Client.get_executor()``, anything with ``submit``): each job reads its
input, resamples it and writes the result to a *staged* temporary file
beside its destination (so the final rename stays on one file system, and
a worker on another machine writes where the outputs go).  Only when every
job succeeded are the staged files renamed over their destinations; if any
failed, every staged file is removed and no destination is touched
(issue 10: a batch is all-or-nothing).

Job options (all optional): the keywords of :func:`keybake.resample`
(``fps``, ``method`` …), ``input_format``, ``output_format``, ``select``,
``reader_options`` and ``writer_options`` (dicts of format options),
``resample=False`` to copy keys unchanged (``convert``), and
``reduce=D`` to keep the fewest keys within D of the bake
(:func:`keybake.reduce.reduce_with_report`), ``space="world"`` to bake world-space tracks (:func:`keybake.world`), and
``playback=True`` to measure how far each bake, played back between its
samples, strays from its source (:func:`keybake.report.playback_deviation`, in
:attr:`JobResult.playback`).  How far the method strays from the source's own
interpolation (:mod:`keybake.fidelity`, measured by every resample) is in
:attr:`JobResult.source_fidelity`.
"""
from __future__ import annotations

import contextlib
import glob
import os
import stat
import tempfile
import time
import warnings
from dataclasses import dataclass, field

from .errors import KeybakeError, KeybakeWarning, expect_choice
from .formats import FORMATS, bytes_per_sample, check_output, format_for, load, resolve_options, save
from .formats.atomic import check_destination, oserror, temp_prefix
from .fidelity import FIDELITY_KEY
from .report import playback_deviation
from .model import SPACES
from .resample import RESAMPLE_DEFAULTS, resample

__all__ = ["batch", "expand_inputs", "JobResult", "BatchResult", "BatchError", "JOB_OPTIONS"]

#: The option names a job takes besides the resample keywords.
JOB_OPTIONS = frozenset({"input_format", "output_format", "select", "reader_options", "writer_options", "resample",
                         "playback", "space", "reduce"})

_GLOB_CHARS = set("*?[")


def _readable(path: str) -> bool:
    ext = os.path.splitext(path)[1].lower()
    return any(ext in f.extensions for f in FORMATS.values())


def expand_inputs(inputs) -> list:
    """Input paths with folders and globs expanded, in the given order, each once.

    A folder stands for the files directly in it that a registered format
    reads (by extension), sorted by name; a pattern with ``*``, ``?`` or
    ``[`` that is not an existing file is a glob (``**`` recurses), its
    matches sorted; anything else (``-``, a file) is kept as given.

    Raises
    ------
    KeybakeError
        For a folder holding no readable file or a glob matching none.
    """
    out: list = []
    for item in inputs:
        item = str(item)
        if item != "-" and os.path.isdir(item):
            found = sorted(os.path.join(item, n) for n in os.listdir(item)
                           if _readable(n) and os.path.isfile(os.path.join(item, n)))
            if not found:
                known = ", ".join(sorted({e for f in FORMATS.values() for e in f.extensions}))
                raise KeybakeError(f"is a directory, expected a file or a folder holding animation files "
                                   f"({known}), got none in it", file=item)
        elif item != "-" and not os.path.exists(item) and _GLOB_CHARS & set(item):
            found = sorted(p for p in glob.glob(item, recursive=True) if os.path.isfile(p))
            if not found:
                raise KeybakeError("expected a glob matching at least one file, got none", file=item)
        else:
            found = [item]
        out.extend(p for p in found if p not in out)
    return out


@dataclass
class JobResult:
    """What one job did.  ``staged`` is the temporary file awaiting the commit (None once renamed or removed)."""

    input: str
    output: str
    ok: bool = False
    error: Exception | None = None  # a KeybakeError, or a KeybakeWarning under strict
    warnings: list = field(default_factory=list)
    tracks: int = 0
    keys_in: int = 0
    keys_out: int = 0
    samples: int = 0
    playback: dict | None = None
    source_fidelity: dict | None = None
    seconds: float = 0.0
    staged: str | None = None
    written: bool = False
    animation: object = None  # a job written in place (stdout, a device): the bake, written at commit time

    def as_dict(self, flag_for=None) -> dict:
        """JSON-ready entry of a report (camelCase keys, as ``inspect --json``)."""
        return {"input": self.input, "output": self.output, "ok": self.ok, "written": self.written,
                "error": self.error.render(flag_for) if self.error is not None else None,
                "warnings": [w.render(flag_for) if isinstance(w, KeybakeWarning) else str(w) for w in self.warnings],
                "tracks": self.tracks, "keysIn": self.keys_in, "keysOut": self.keys_out,
                "samples": self.samples, "playback": self.playback, "sourceFidelity": self.source_fidelity,
                "seconds": round(self.seconds, 6)}


@dataclass
class BatchResult:
    """All jobs' results, in job order; ``committed``: the outputs were written (all or none)."""

    results: list
    committed: bool
    dry_run: bool = False
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        return all(r.ok for r in self.results)

    @property
    def failed(self) -> list:
        return [r for r in self.results if not r.ok]


class BatchError(KeybakeError):
    """Some jobs failed, so no output was written; ``result`` is the :class:`BatchResult`."""

    def __init__(self, result: BatchResult):
        first = result.failed[0].error
        super().__init__(f"{len(result.failed)} of {len(result.results)} file(s) failed, nothing written; "
                         f"first: {first}")
        self.result = result


def _split_options(options: dict) -> tuple[dict, dict]:
    unknown = set(options) - JOB_OPTIONS - set(RESAMPLE_DEFAULTS)
    if unknown:
        name = sorted(unknown)[0]
        raise KeybakeError(f"expected one of {', '.join(sorted(JOB_OPTIONS | set(RESAMPLE_DEFAULTS)))}, "
                           f"got {name!r}", param=name)
    sampling = {k: v for k, v in options.items() if k in RESAMPLE_DEFAULTS}
    return sampling, {k: v for k, v in options.items() if k in JOB_OPTIONS}


def _stage(animation, output: str, output_format, writer_options: dict) -> str:
    """Write ``animation`` to a new temporary file beside ``output``; return its path."""
    fmt = format_for(output, output_format, role="output")
    options = resolve_options(fmt, writer_options, "output", output)
    check_destination(output)
    final = os.path.realpath(output)
    base, ext = os.path.splitext(os.path.basename(final))
    try:
        fd, tmp = tempfile.mkstemp(prefix=temp_prefix(base, ext), suffix=f".keybake-tmp{ext}", dir=os.path.dirname(final))
        os.close(fd)
    except OSError as e:
        raise oserror(e, output, "cannot create a file in the output folder") from None
    try:
        fmt.write(animation, tmp, final_path=output, **options)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.remove(tmp)
        if isinstance(exc, OSError) and not isinstance(exc, BrokenPipeError):
            raise oserror(exc, output) from None
        raise
    return tmp


def _bake(opts: dict):
    """:func:`keybake.resample`, or :func:`keybake.world` for ``space="world"``."""
    space = opts.get("space") or "local"
    if space == "world":
        from .world import world  # world imports the USD machinery it composes with

        return world
    expect_choice(space, SPACES, "space")
    return resample


def _reduced(baked, opts: dict, sampling: dict, writer_options: dict, dst: str):
    """``reduce=D``: the fewest keys within D of the bake (:func:`keybake.reduce.reduce_with_report`), written sparse
    when the output format has a ``sparse`` option (constant channels once)."""
    from .reduce import reduce_with_report

    reduced = reduce_with_report(baked, tolerance=opts["reduce"],
                                 method=sampling.get("method", RESAMPLE_DEFAULTS["method"])).animation
    fmt = format_for(None if dst == "-" else dst, opts.get("output_format"), role="output")
    if any(o.name == "sparse" for o in fmt.options("output")):
        writer_options.setdefault("sparse", True)
    return reduced, writer_options


def _in_place(path: str) -> bool:
    """Stdout, or a destination that is not a regular file (``/dev/full``, a FIFO): written at commit, not staged."""
    if path == "-":
        return True
    with contextlib.suppress(OSError):
        mode = os.stat(path).st_mode
        return not (stat.S_ISREG(mode) or stat.S_ISDIR(mode))
    return False


def run_job(job, *, strict: bool = False, dry_run: bool = False) -> JobResult:
    """Do one job up to (not including) the final rename; a :class:`KeybakeError` goes into the result.

    This is what an executor runs (a module-level function, so it pickles).
    With ``dry_run`` nothing is staged: the bake is done and measured only.
    """
    src, dst, options = job if len(job) == 3 else (*job, {})
    result = JobResult(str(src), str(dst))
    started = time.perf_counter()
    opts = {}
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("error" if strict else "always", KeybakeWarning)
            sampling, opts = _split_options(dict(options or {}))
            anim = load(src, opts.get("input_format"), select=opts.get("select") or None,
                        **(opts.get("reader_options") or {}))
            # the memory guard at the measured cost of this output's format (reliability, issue 10)
            cost = bytes_per_sample(str(dst), opts.get("output_format"))
            baked = _bake(opts)(anim, **sampling, bytes_per_sample=cost) if opts.get("resample", True) else anim
            writer_options = dict(opts.get("writer_options") or {})
            if opts.get("reduce") is not None:
                baked, writer_options = _reduced(baked, opts, sampling, writer_options, str(dst))
            result.tracks = len(anim.tracks)
            result.keys_in = sum(t.key_count for t in anim.tracks)
            result.keys_out = sum(t.key_count for t in baked.tracks)
            result.samples = max((t.key_count for t in baked.tracks), default=0)
            # the method against the source's own interpolation (keybake.fidelity, measured by every resample)
            result.source_fidelity = baked.metadata.get(FIDELITY_KEY)
            if opts.get("playback") and opts.get("resample", True):
                result.playback = playback_deviation(anim, baked, sampling.get("method", RESAMPLE_DEFAULTS["method"]))
            if _in_place(str(dst)):
                check_output(str(dst), opts.get("output_format"), **writer_options)
                result.animation = baked
            elif not dry_run:
                result.staged = _stage(baked, str(dst), opts.get("output_format"), writer_options)
            else:  # what the write would check, except the folder (a dry run creates no --out-dir)
                fmt = format_for(str(dst), opts.get("output_format"), role="output")
                resolve_options(fmt, writer_options, "output", str(dst))
        result.warnings = [w.message for w in caught if isinstance(w.message, KeybakeWarning)]
        result.ok = True
    except (KeybakeError, KeybakeWarning) as e:
        if e.param == "allow_empty":  # an empty bake: say which file (as typed, not the absolute source_path)
            e.file = str(src)
            if opts.get("select"):
                e.append(f"; selection: {', '.join(opts['select'])}")
        result.error = e  # a KeybakeWarning under strict: the caller words it
    except OSError as e:
        result.error = KeybakeError(e.strerror or str(e), file=e.filename or str(src))
    except MemoryError:
        result.error = KeybakeError("out of memory; expected a smaller job", file=str(src))
    result.seconds = time.perf_counter() - started
    return result


def _discard(results) -> None:
    for r in results:
        if r.staged:
            with contextlib.suppress(OSError):
                os.remove(r.staged)
            r.staged = None
        r.animation = None


def _commit(results, options) -> None:
    """Rename every staged file over its destination (stdout jobs are written now)."""
    umask = os.umask(0)
    os.umask(umask)
    for r, opts in zip(results, options):
        if r.animation is not None:
            save(r.animation, r.output, opts.get("output_format"), **(opts.get("writer_options") or {}))
            r.animation, r.written = None, True
            continue
        final = os.path.realpath(r.output)
        try:
            mode = os.stat(final).st_mode & 0o7777 if os.path.exists(final) else 0o666 & ~umask
            os.chmod(r.staged, mode)
            os.replace(r.staged, final)
        except OSError as e:
            _discard(results)
            raise KeybakeError(f"cannot write: {e.strerror or e}", file=r.output) from None
        r.staged, r.written = None, True


def batch(jobs, executor=None, *, strict: bool = False, fail_fast: bool = False, dry_run: bool = False,
          check: bool = True, progress=None) -> BatchResult:
    """Bake every job; write all outputs, or none if any job failed.

    Parameters
    ----------
    jobs : sequence of (input, output, options)
        ``options`` a dict (see the module docstring); ``(input, output)``
        alone uses the defaults of :func:`keybake.resample`.
    executor : concurrent.futures.Executor, optional
        Where the jobs run (``ProcessPoolExecutor``, Dask's
        ``Client.get_executor()`` …); default: one after the other here.
    strict : bool
        A warning fails its job.
    fail_fast : bool
        Stop at the first failure (jobs not yet started are cancelled).
    dry_run : bool
        Bake and measure, write nothing.
    check : bool
        Raise :class:`BatchError` when a job failed (after cleaning up);
        False returns the :class:`BatchResult` instead.
    progress : callable, optional
        Called with each :class:`JobResult` as it completes.
    """
    jobs = [tuple(j) if len(j) == 3 else (j[0], j[1], {}) for j in jobs]
    started = time.perf_counter()
    results: list = [None] * len(jobs)
    try:
        if executor is None:
            for i, job in enumerate(jobs):
                results[i] = run_job(job, strict=strict, dry_run=dry_run)
                if progress:
                    progress(results[i])
                if fail_fast and not results[i].ok:
                    break
        else:
            _run_on(executor, jobs, results, strict, dry_run, fail_fast, progress)
    except BaseException:
        _discard([r for r in results if r is not None])
        raise
    for i, job in enumerate(jobs):  # jobs skipped by --fail-fast
        if results[i] is None:
            results[i] = JobResult(str(job[0]), str(job[1]),
                                   error=KeybakeError("not run: an earlier file failed (fail_fast)", file=str(job[0])))
    out = BatchResult(results, committed=False, dry_run=dry_run)
    if out.ok and not dry_run:
        _commit(results, [dict(j[2] or {}) for j in jobs])
        out.committed = True
    else:
        _discard(results)
    out.seconds = time.perf_counter() - started
    if check and not out.ok:
        raise BatchError(out)
    return out


def _run_on(executor, jobs, results, strict, dry_run, fail_fast, progress) -> None:
    futures = {executor.submit(run_job, job, strict=strict, dry_run=dry_run): i for i, job in enumerate(jobs)}
    pending = set(futures)
    try:
        _collect(futures, pending, results, fail_fast, progress)
    except BaseException:  # Ctrl-C, SIGTERM: jobs still running would leave staged files behind
        for f in futures:
            f.cancel()
        for f in futures:
            with contextlib.suppress(BaseException):
                results[futures[f]] = f.result()
        raise


def _collect(futures, pending, results, fail_fast, progress) -> None:
    from concurrent.futures import FIRST_COMPLETED, wait

    while pending:
        done, pending = wait(pending, return_when=FIRST_COMPLETED)
        for f in done:
            results[futures[f]] = f.result()
            if progress:
                progress(results[futures[f]])
        if fail_fast and any(not results[futures[f]].ok for f in done):
            for f in pending:
                f.cancel()
            for f in pending:  # those already running finish; their staged files are discarded
                with contextlib.suppress(Exception):
                    results[futures[f]] = f.result()
            return
