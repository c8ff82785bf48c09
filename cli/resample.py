"""``keybake resample``: read -> :func:`keybake.resample` -> write, one input or a batch (:func:`keybake.batch`)."""
from __future__ import annotations

import os

import click

import keybake
from keybake.formats import FORMATS, batch_target
from keybake.report import RunReport
from keybake.world import SPACES, check_world_output

from .options import (FLATTEN, FormatCommand, batch_options, common_options, dry_run_option, input_options, output_options,
                      report_option, sampling_options)
from .reporting import check_report, make_parents, run_batch
from .session import session

SAMPLING = tuple(keybake.RESAMPLE_DEFAULTS)


def targets(inputs, output, out_dir, input_format=None, output_format=None):
    """(input, output) pairs: one with ``-o``, one per input with ``--out-dir`` (:func:`batch_target`)."""
    if out_dir:
        if output:
            raise click.UsageError("-o and --out-dir are exclusive")
        if os.path.exists(out_dir) and not os.path.isdir(out_dir):
            raise click.UsageError(f"--out-dir {out_dir!r}: expected a folder, got a file")
        pairs = [(i, _named(batch_target(i, out_dir, input_format=input_format, output_format=output_format),
                            output_format)) for i in inputs]
        seen = {}
        for src, dst in pairs:
            if dst in seen:
                raise click.UsageError(f"{seen[dst]} and {src} would both be written to {dst}; expected distinct names")
            seen[dst] = src
        return pairs
    if len(inputs) != 1:
        raise click.UsageError(f"expected one INPUT with -o, got {len(inputs)} (use --out-dir for a batch)")
    if not output:
        raise click.UsageError("missing -o/--output (use '-' for stdout)")
    return [(inputs[0], output)]


def _named(path: str, output_format: str | None) -> str:
    """``--output-format usdc`` (an extension, not a format name) names every batch output ``.usdc``."""
    if output_format and output_format.lower() not in FORMATS:
        return os.path.splitext(path)[0] + "." + output_format.lower().lstrip(".")
    return path


def prepare_outputs(s, pairs, *, out_dir, parents, dry_run, output_format, force=False) -> None:
    """Create --out-dir (and with --parents the folders of -o), then refuse early what the write would refuse."""
    if not dry_run:
        if out_dir:
            make_parents(os.path.join(out_dir, "x"))
        elif parents and pairs[0][1] != "-":
            make_parents(pairs[0][1])
    for _, dst in pairs:
        if not (dry_run and dst != "-" and not os.path.isdir(os.path.dirname(os.path.abspath(dst)))):
            # fail before a long bake, not after it; no output may be any input unless --force (issue 10)
            s.check_output(dst, output_format=output_format, inputs=[src for src, _ in pairs], force=force)


def job_options(s, input_format, output_format, select, flatten=False, **extra) -> dict:
    """The options of every job: formats, selection, the format options given on the command line."""
    writer = s.given("output")
    if flatten:
        name, value = FLATTEN
        if writer.get(name, value) != value:
            raise click.UsageError(f"--flatten and {s.flag_for(name)} {writer[name]} contradict; expected one")
        writer[name] = value
    return dict(extra, input_format=input_format, output_format=output_format, select=list(select) or None,
                reader_options=s.given("input"), writer_options=writer)


@click.command("resample", cls=FormatCommand, roles=("input", "output"))
@click.argument("inputs", nargs=-1, required=True, metavar="INPUT...")
@output_options
@batch_options
@sampling_options
@click.option("--space", type=click.Choice(SPACES), default="local", show_default=True,
              help="local: each track's own transform; world: composed through every ancestor (JSON output).")
@click.option("--reduce", "tolerance", type=float, default=None, metavar="D",
              help="Then keep the fewest keys within D of the bake (keybake reduce, world space, default shell; "
                   "constant channels written once).")
@input_options
@report_option
@dry_run_option
@common_options
def command(inputs, output, flatten, out_dir, parents, jobs, fail_fast, input_format, output_format, select, space,
            tolerance, report, dry_run, force, **kw):
    """Bake INPUT at new sample times with rotation-correct interpolation.

    INPUT may be files, folders (their animation files) and quoted globs
    ('shots/**/*.usda'). Several inputs need --out-dir; a batch writes
    all its outputs or, if any file fails, none (exit 2).

    \b
    Examples:
      keybake resample shot.json -o baked.json --fps 60 --method screw
      keybake resample shot.usda -o baked.usda --fps 60
      keybake resample shots/ --out-dir baked --output-format usdc --jobs 0 --report -
      cat shot.json | keybake resample - -o - --step 0.5 | jq '.tracks[0].times'
    """
    with session(**kw) as s:
        sampling = {k: kw[k] for k in SAMPLING}
        pairs = targets(keybake.expand_inputs(inputs), output, out_dir, input_format, output_format)
        check_report(report, [dst for _, dst in pairs])
        if space == "world":
            for _, dst in pairs:
                check_world_output(dst, output_format)
        created = bool(out_dir) and not os.path.isdir(out_dir)
        prepare_outputs(s, pairs, out_dir=out_dir, parents=parents, dry_run=dry_run, output_format=output_format,
                        force=force)
        options = job_options(s, input_format, output_format, select, flatten, playback=bool(report) and space == "local",
                              space=space, reduce=tolerance, **sampling)
        try:
            run_batch(s, [(src, dst, options) for src, dst in pairs], n_jobs=jobs, fail_fast=fail_fast,
                      dry_run=dry_run, report=RunReport("resample", dry_run=dry_run) if report else None,
                      report_dest=report)
        finally:  # a failed batch leaves no trace, not even the --out-dir it made
            if created and os.path.isdir(out_dir) and not os.listdir(out_dir):
                os.rmdir(out_dir)
