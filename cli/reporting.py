"""What every writing command shares: running a batch, the progress bar, the summary table, ``--report``.

``resample`` and ``convert`` (and ``reduce``/``skin`` when they land) build
their jobs and call :func:`run_batch`; any command builds a
:class:`keybake.report.RunReport` and hands it to :func:`emit_report`.
"""
from __future__ import annotations

import contextlib
import os
import sys
import threading
import time
import warnings

import click

import keybake
from keybake.formats import atomic_output, check_side_file
from keybake.report import RunReport

from .session import EXIT_ERROR, fail

__all__ = ["run_batch", "emit_report", "check_report", "progress_bar", "progress_enabled", "RunReport",
           "make_parents"]

#: A bake shorter than this (seconds) shows no bar at all.
PROGRESS_DELAY_S = 1.0


def progress_enabled(quiet: bool, stream=None) -> bool:
    """A bar only for a person watching: stderr is a terminal and -q was not given."""
    stream = sys.stderr if stream is None else stream
    return not quiet and stream is not None and hasattr(stream, "isatty") and stream.isatty()


class _Bar:
    """A one-line bar on stderr, redrawn by a thread so a long single bake shows it too (elapsed time moves)."""

    WIDTH = 28

    def __init__(self, total: int, unit: str, stream):
        self.total, self.unit, self.stream, self.done = total, unit, stream, 0
        self.started = time.monotonic()
        self.stop = threading.Event()
        self.shown = False
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        if self.stop.wait(PROGRESS_DELAY_S):
            return
        while True:
            self.draw()
            if self.stop.wait(0.25):
                return

    def draw(self) -> None:
        filled = self.WIDTH * self.done // max(self.total, 1)
        line = (f"\rkeybake [{'#' * filled}{'-' * (self.WIDTH - filled)}] {self.done}/{self.total} "
                f"{self.unit}(s)  {time.monotonic() - self.started:.1f} s")
        self.stream.write(line)
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        self.stop.set()
        self.thread.join()
        if self.shown:
            self.stream.write("\r\033[K")  # the summary and errors start on a clean line
            self.stream.flush()


@contextlib.contextmanager
def progress_bar(total: int, *, quiet: bool, unit: str = "file"):
    """Yield ``update(result)``: a bar on stderr that appears after :data:`PROGRESS_DELAY_S` (TTY only, never -q)."""
    if not progress_enabled(quiet):
        yield lambda _result=None: None
        return
    bar = _Bar(total, unit, sys.stderr)
    bar.thread.start()

    def update(_result=None):
        bar.done += 1

    try:
        yield update
    finally:
        bar.close()


def check_report(report: str | None, outputs, inputs=()) -> None:
    """``--report -`` and an output on stdout cannot share it; a report file is no input and no output."""
    if report == "-" and any(str(o) == "-" for o in outputs):
        raise click.UsageError("--report - and -o - both write to stdout; expected one of them to name a file")
    check_side_file(report, inputs=inputs, outputs=outputs)


def emit_report(report: RunReport, dest: str | None) -> None:
    """Write ``report`` as JSON to ``dest`` (``-``: stdout; a file: atomically); nothing when ``dest`` is None."""
    if not dest:
        return
    text = report.dumps()
    if dest == "-":
        click.echo(text, nl=False)
        return
    # every command that reports checks this before reading (check_report); diff and inspect, which write
    # nothing else, are checked here, against the files the report names
    check_side_file(dest, inputs=report.data.get("inputs", ()), outputs=report.data.get("outputs", ()))
    with atomic_output(dest) as tmp:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)


def make_parents(path: str) -> None:
    """``--parents``: create the missing folders above ``path`` (as ``mkdir -p``)."""
    folder = os.path.dirname(os.path.abspath(path))
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as e:
        raise keybake.KeybakeError(f"cannot create the output folder: {e.strerror or e}", file=path) from None


def _executor(jobs: int, count: int):
    workers = min(jobs or os.cpu_count() or 1, count)
    if workers <= 1:
        return None
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(max_workers=workers)


def _summary(result, s, jobs: int) -> None:
    """The table on stderr: one line per file, then the totals."""
    width = max(len(r.input) for r in result.results)
    for r in result.results:
        if r.ok:
            click.echo(f"  ok      {r.input:<{width}}  -> {r.output}  {r.tracks} track(s)  "
                       f"{r.keys_in} -> {r.keys_out} keys  {r.seconds:.2f} s", err=True)
        else:
            click.echo(f"  FAILED  {r.input:<{width}}  {_render(r.error, s)}", err=True)
    done = "nothing written (dry run)" if result.dry_run else (
        "all written" if result.committed else "nothing written (a batch is all or nothing)")
    click.echo(f"keybake: {len(result.results)} file(s), {len(result.results) - len(result.failed)} baked, "
               f"{len(result.failed)} failed, {result.seconds:.2f} s with --jobs {jobs}; {done}", err=True)


def _render(error, s) -> str:
    text = error.render(s.flag_for)
    return text + (" (a warning; --strict makes warnings errors)" if isinstance(error, Warning) else "")


def run_batch(s, jobs, *, n_jobs: int = 1, fail_fast: bool = False, dry_run: bool = False,
              report: RunReport | None = None, report_dest: str | None = None):
    """Run ``jobs`` with :func:`keybake.batch`; print warnings, the summary (several files); write the report.

    The report is written on failure too (a CI step reads what failed).
    One job that fails raises its own error (the session prints it as any
    command's error); several print the table and exit 2 naming how many failed.
    """
    with progress_bar(len(jobs), quiet=s.quiet) as update:
        # worker processes get no stdin: a batch reading '-' bakes here, one file at a time
        executor = None if any(str(j[0]) == "-" for j in jobs) else _executor(n_jobs, len(jobs))
        try:
            result = keybake.batch(jobs, executor, strict=s.strict, fail_fast=fail_fast, dry_run=dry_run,
                                   check=False, progress=update)
        finally:
            if executor is not None:
                executor.shutdown(cancel_futures=True)
    for r in result.results:
        for w in r.warnings:  # shown by the session, as the command's own warnings
            warnings.warn(w.with_context(file=r.input) if w.file is None else w)
    if report is not None:
        report.add_batch(result, s.flag_for)
        emit_report(report, report_dest)
    if len(jobs) > 1 and not s.quiet:
        _summary(result, s, n_jobs)
    if result.ok:
        return result
    if len(jobs) == 1:
        raise result.failed[0].error
    fail(f"{len(result.failed)} of {len(result.results)} file(s) failed; "
         f"{'nothing would be written' if result.dry_run else 'nothing written'}", EXIT_ERROR)
