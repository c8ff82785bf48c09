"""``keybake skin``: bake the skinned meshes of a USD stage or glTF file to point caches (:mod:`keybake.skin`)."""
from __future__ import annotations

import contextlib
import sys

import click

import keybake
from keybake.errors import KeybakeError
from keybake.formats.atomic import check_destination
from keybake.methods import METHODS
from keybake.skin import DEFAULT_BLOCK, SKINNING_CHOICES
from keybake.skin.sequence import is_sequence, sequence_paths

from keybake.report import RunReport

from .options import MethodType, common_options, dry_run_option, report_option, sampling_options
from .reporting import check_report, emit_report
from .session import session

SAMPLING = tuple(k for k in keybake.RESAMPLE_DEFAULTS if k != "method")
#: ``--method source``: the joints as UsdSkel itself plays the SkelAnimation.
SOURCE = "source"


class JointMethodType(MethodType):
    """A registered method, or ``source`` (UsdSkel's own evaluation of the joints)."""

    def convert(self, value, param, ctx):
        if value != SOURCE and value not in METHODS:
            self.fail(f"expected one of {', '.join(dict.fromkeys([*METHODS, SOURCE]))}, got {value!r}", param, ctx)
        return value

    def get_metavar(self, param, ctx=None):
        return "[" + "|".join(dict.fromkeys([*METHODS, SOURCE])) + "]"


@click.command("skin")
@click.argument("input_path", metavar="INPUT")
@click.option("-o", "--output", metavar="FILE", required=True,
              help="Output: a USD overlay (.usda, .usdc, .usd), or a mesh sequence NAME_####.ply|obj|glb|stl "
                   "(one file per sample, world space unless --space skel).")
@click.option("--skinning", type=click.Choice(SKINNING_CHOICES), default="source", show_default=True,
              help="Blend: dual-quaternion, linear, or the source's: each prim's own "
                   "primvars:skel:skinningMethod (USD), linear (glTF).")
@click.option("--block", type=int, default=DEFAULT_BLOCK, show_default=True,
              help="(sample, vertex) pairs skinned and written at once; bounds memory.")
@click.option("--space", type=click.Choice(("world", "skel")), default=None,
              help="Space of a mesh sequence's points (default world; skel: the skeleton's space, "
                   "docs/skinning.md). An overlay is always in each prim's own space.")
@sampling_options
@report_option
@dry_run_option
@common_options
def command(input_path, output, skinning, block, space, method, report, dry_run, **kw):
    """Deform every skinned mesh of a USD stage or glTF file at new sample times.

    The joints move between their keys by --method (or, with --method
    source, as UsdSkel or the glTF samplers play them); the points are
    written as time samples in a USD overlay that sublayers INPUT (USD
    input), or as a mesh sequence (USD or glTF input).

    \b
    Examples:
      keybake skin character.usda -o baked.usda --fps 60 --method screw
      keybake skin character.usda -o baked.usdc --skinning dqs --step 0.5
      keybake skin character.usda -o frames/body_####.ply --fps 30
      keybake skin character.glb -o frames/body_####.glb --fps 30 --skinning dqs --space skel
      keybake skin character.usda -o baked.usda --dry-run --report - | jq .samples
    """
    from keybake.skin import bake_any
    from keybake.skin.sequence import save_sequence
    from keybake.skin.write import check_skin_output, save_skin

    with session(**kw) as s:
        check_report(report, [output])
        sequence = is_sequence(output)
        if sequence:  # fail before a long bake, not after it
            check_destination(sequence_paths(output, 1)[0])
        else:
            check_skin_output(output)
            if space is not None:
                raise KeybakeError(f"expected a mesh-sequence output (NAME_####.ply) for {space} space, "
                                   "got a USD overlay (always in each prim's own space)", param="space")
        sampling = {k: kw[k] for k in SAMPLING}
        bake = bake_any(input_path, method=method, skinning=skinning, block=block,
                        space=(space or "world") if sequence else "prim", overlay=not sequence, **sampling)
        outputs = sequence_paths(output, len(bake.times)) if sequence else [output]
        with _bar(s) as progress:
            bake.progress = progress
            if dry_run:  # skin every block (the same failures), write nothing
                for path in bake.prims:
                    for _ in bake.blocks(path):
                        pass
            elif sequence:
                save_sequence(bake, output)
            else:
                save_skin(bake, output)
        emit_report(RunReport("skin", dry_run=dry_run).set(
            inputs=[input_path], outputs=outputs, prims=len(bake.prims), samples=len(bake.times),
            vertices=sum(p.vertices for p in bake.prims.values()), warnings=list(s.warnings)), report)
        s.progress(f"keybake: skinned {len(bake.prims)} prim(s) x {len(bake.times)} samples {input_path} -> {output}")


@contextlib.contextmanager
def _bar(s):
    """A progress bar on stderr when it is a terminal (and not --quiet), else nothing."""
    if s.quiet or not sys.stderr.isatty():
        yield None
        return
    with click.progressbar(length=1, label="skinning", file=sys.stderr) as bar:
        def update(done, total):
            bar.length = total
            bar.update(done - bar.pos)

        yield update


for _param in command.params:  # the shared --method, widened to "source" for the joints
    if _param.name == "method":
        _param.type = JointMethodType()
        _param.lead = "How the joints move between their keys (source: as UsdSkel or the glTF samplers play them)"
