"""``keybake resample``: read -> :func:`keybake.resample` -> write, one input or a batch."""
from __future__ import annotations

import json
import os

import click

import keybake
from keybake.errors import KeybakeError
from keybake.fidelity import FIDELITY_KEY
from keybake.formats import batch_target
from keybake.reduce import reduce_with_report
from keybake.world import SPACES, check_world_output

from .options import FormatCommand, common_options, input_options, output_options, sampling_options
from .reduce import save_sparse
from .session import session

SAMPLING = tuple(keybake.RESAMPLE_DEFAULTS)


def targets(inputs, output, out_dir, input_format=None, output_format=None):
    """(input, output) pairs: one with ``-o``, one per input with ``--out-dir`` (:func:`batch_target`)."""
    if out_dir:
        if output:
            raise click.UsageError("-o and --out-dir are exclusive")
        if not os.path.isdir(out_dir):
            raise click.UsageError(f"--out-dir {out_dir!r}: expected an existing folder")
        pairs = [(i, batch_target(i, out_dir, input_format=input_format, output_format=output_format)) for i in inputs]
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


@click.command("resample", cls=FormatCommand, roles=("input", "output"))
@click.argument("inputs", nargs=-1, required=True, metavar="INPUT...")
@output_options
@click.option("--out-dir", type=click.Path(file_okay=False), help="Bake several inputs into this folder.")
@click.option("--report", "report_path", metavar="FILE",
              help="Also write a JSON report of the bake: per input its output, tracks, samples and fidelity figures.")
@sampling_options
@click.option("--space", type=click.Choice(SPACES), default="local", show_default=True,
              help="local: each track's own transform; world: composed through every ancestor (JSON output).")
@click.option("--reduce", "tolerance", type=float, default=None, metavar="D",
              help="Then keep the fewest keys within D of the bake (keybake reduce, world space, default shell; "
                   "constant channels written once).")
@input_options
@common_options
def command(inputs, output, out_dir, input_format, output_format, select, space, tolerance, report_path, **kw):
    """Bake INPUT at new sample times with rotation-correct interpolation.

    \b
    Examples:
      keybake resample shot.json -o baked.json --fps 60 --method screw
      keybake resample shot.usda -o baked.usda --fps 60
      cat shot.json | keybake resample - -o - --step 0.5 | jq '.tracks[0].times'
    """
    with session(**kw) as s:
        sampling = {k: kw[k] for k in SAMPLING}
        pairs = targets(inputs, output, out_dir, input_format, output_format)
        for _, dst in pairs:
            s.check_output(dst, output_format=output_format)  # fail before a long bake, not after it
            if space == "world":
                check_world_output(dst, output_format)
        bake = keybake.world if space == "world" else keybake.resample
        bakes = []
        for src, dst in pairs:
            anim = s.load(src, input_format=input_format, select=select)
            baked = _bake(bake, anim, src, select, sampling)
            if tolerance is None:
                s.save(baked, dst, output_format=output_format)
            else:
                reduced = reduce_with_report(baked, tolerance=tolerance, method=sampling["method"]).animation
                save_sparse(s, reduced, dst, output_format)
            s.progress(f"keybake: baked {src} -> {dst}")
            bakes.append(_bake_entry(src, dst, baked))
        if report_path:
            _write_report(report_path, bakes)


def _bake(bake, anim, src, select, sampling):
    """``bake(anim, **sampling)``, an empty bake's error naming the file as typed and the selection."""
    try:
        return bake(anim, **sampling)
    except KeybakeError as e:
        if e.param == "allow_empty":
            e.file = src
            if select:
                e.what += f"; selection: {', '.join(select)}"
        raise


def _bake_entry(src, dst, baked) -> dict:
    samples = baked.tracks[0].key_count if baked.tracks else 0
    return {"input": src, "output": dst, "tracks": len(baked.tracks), "samples": samples,
            "framesPerSecond": baked.frames_per_second, "fidelity": baked.metadata.get(FIDELITY_KEY)}


def _write_report(path: str, bakes: list) -> None:
    text = json.dumps({"bakes": bakes}, indent=2, allow_nan=False) + "\n"
    if path == "-":
        click.echo(text, nl=False, err=True)
        return
    with open(path, "w", encoding="utf-8") as f:
        f.write(text)
