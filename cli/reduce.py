"""``keybake reduce``: read -> :func:`keybake.reduce.reduce_with_report` -> write (sparse) and report."""
from __future__ import annotations

import time

import click

import keybake
from keybake.formats import format_for
from keybake.methods import METHODS
from keybake.reduce import REDUCE_DEFAULTS, SPACES, reduce_with_report
from keybake.report import RunReport

from .options import FormatCommand, common_options, dry_run_option, input_options, method_option, output_options
from .reporting import check_report, emit_report
from .session import session

#: The method that plays a source file as the file itself does (registered by the fidelity work).
SOURCE_METHOD = "source"

report_option = click.option("--report", metavar="FILE|-", help="Write the JSON run report (inputs, outputs, keys "
                             "in/out, warnings, timings) with per-track figures (keys in/out, measured max error) "
                             "to FILE, or '-' for stdout.")


def reduce_options(f):
    for decorator in reversed((
        click.option("--tolerance", type=float, default=None, metavar="D",
                     help="Largest displacement of any virtual vertex, scene units "
                          "(default 0.1 mm: 1e-4 / metersPerUnit)."),
        click.option("--shell", type=float, default=None, metavar="R",
                     help="Virtual vertices at ±R on each local axis (default 3 cm: 0.03 / metersPerUnit)."),
        method_option("How the result is played between its keys", REDUCE_DEFAULTS["method"]),
        click.option("--space", type=click.Choice(SPACES), default=REDUCE_DEFAULTS["space"], show_default=True,
                     help="Measure through the parents (world) or in each parent's frame (local)."),
        report_option,
        dense_option,
        reference_option,
        dry_run_option,
    )):
        f = decorator(f)
    return f


reference_option = click.option(
    "--reference", type=click.Choice(["keys", "source"]), default="keys", show_default=True,
    help="What the error is measured against: the input's keys played by --method, or the input as its own "
         "format plays it (--method source; USD and glTF). OpenUSD plays dense quaternion samples slightly "
         "differently from slerp, so 'source' can make a small --tolerance unreachable.")


def reference_for(animation, reference: str = "keys") -> str | None:
    """``source`` when asked for and the input's reader gave its own evaluation (USD, glTF), else None (--method)."""
    if reference == "source" and SOURCE_METHOD in METHODS and any(t.origin is not None for t in animation.tracks):
        return SOURCE_METHOD
    return None


dense_option = click.option("--dense", is_flag=True,
                            help="Write every channel at every kept key (default: constant channels once, --sparse).")


def save_sparse(s, animation, path, output_format, dense=False, force=False) -> None:
    """Save with the output format's ``sparse`` writer option on (off with ``dense``) when it has one."""
    options = s.given("output")
    fmt = format_for(None if path == "-" else path, output_format, role="output")
    if any(o.name == "sparse" for o in fmt.options("output")):
        options["sparse"] = not dense
    keybake.save(animation, path, format=output_format, force=force, **options)


def reduce_report(reduction, *, source: str, output: str, dry_run: bool, warnings=(), seconds=None) -> RunReport:
    """The shared run report (:class:`keybake.report.RunReport`) with reduce's own figures added:
    ``tolerance``, ``shell``, ``method``, ``space``, ``reference``, ``checkedTimes``, ``maxError`` and
    ``reducedTracks`` (per track: label, keys in/out, budget, measured max error and its time)."""
    figures = reduction.as_dict()
    per_track = figures.pop("tracks")
    report = RunReport("reduce", dry_run=dry_run).set(
        inputs=[source], outputs=[output], tracks=len(per_track), warnings=list(warnings), **figures,
        reducedTracks=per_track)
    if seconds is not None:
        report.data["timings"]["reduceSeconds"] = round(seconds, 6)
    return report


@click.command("reduce", cls=FormatCommand, roles=("input", "output"))
@click.argument("input_path", metavar="INPUT")
@output_options
@reduce_options
@input_options
@common_options
def command(input_path, output, input_format, output_format, select, tolerance, shell, method, space, report, dense,
            reference, dry_run, **kw):
    """Keep the fewest keys that stay within --tolerance of INPUT, measured in world space.

    The error is the displacement of virtual vertices (±R on each local axis
    of every track) through the hierarchy, at every key time and the
    midpoints between them; it is re-measured after reducing, and the report
    gives the figures. Constant channels are written once (--sparse).

    \b
    Examples:
      keybake reduce walk.usda -o walk_reduced.usda --tolerance 0.01 --report -
      keybake reduce baked.json -o small.json --tolerance 0.05 --method screw
    """
    force = kw.pop("force", False)
    with session(**kw) as s:
        if not output:
            raise click.UsageError("missing -o/--output (use '-' for stdout)")
        check_report(report, [output])
        s.check_output(output, output_format=output_format, inputs=[input_path], force=force)  # before reading
        anim = s.load(input_path, input_format=input_format, select=select)
        started = time.process_time()
        rep = reduce_with_report(anim, tolerance=tolerance, shell=shell, method=method, space=space,
                                 reference=reference_for(anim, reference))
        seconds = time.process_time() - started
        if not dry_run:  # the report still says what would be written
            save_sparse(s, rep.animation, output, output_format, dense, force=force)
        emit_report(reduce_report(rep, source=input_path, output=output, dry_run=dry_run, warnings=s.warnings,
                                  seconds=seconds) if report else None, report)
        s.progress(f"keybake: reduced {input_path} -> {output}: {rep.keys_in} -> {rep.keys_out} keys, "
                   f"max error {rep.max_error:.6g}")
