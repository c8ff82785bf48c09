"""The four commands. Each is read → one core call → write, via a Session."""
from __future__ import annotations

import json
import os

import click

import keybake
from keybake.formats import check_destination
from keybake.compare import diff_animations, mesh_hull_points
from keybake.report import inspect_animation

from .options import common_options, input_options, method_option, output_options, sampling_options
from .session import EXIT_DIFFERENT, session

USD_KEYS = ("usd_ops", "usd_layout", "precision")


def _usd_options(kw):
    return {k: kw[k] for k in USD_KEYS}


def _batch_target(path: str, out_dir: str, output_format: str | None) -> str:
    base, ext = os.path.splitext(os.path.basename(path if path != "-" else "stdin.json"))
    if output_format:
        ext = ".json" if output_format == "json" else (ext if ext in (".usda", ".usdc", ".usd") else ".usda")
    elif ext == ".usdz":
        ext = ".usdc"  # .usdz is read-only here
    return os.path.join(out_dir, base + ext)


def _targets(inputs, output, out_dir, output_format):
    if out_dir:
        if output:
            raise click.UsageError("-o and --out-dir are exclusive")
        if not os.path.isdir(out_dir):
            raise click.UsageError(f"--out-dir {out_dir!r}: expected an existing folder")
        pairs = [(i, _batch_target(i, out_dir, output_format)) for i in inputs]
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


@click.command()
@click.argument("inputs", nargs=-1, required=True, metavar="INPUT...")
@output_options
@click.option("--out-dir", type=click.Path(file_okay=False), help="Bake several inputs into this folder.")
@sampling_options
@input_options
@common_options
def resample(inputs, output, out_dir, input_format, output_format, select, **kw):
    """Bake INPUT at new sample times with rotation-correct interpolation.

    \b
    Examples:
      keybake resample shot.json -o baked.json --fps 60 --method screw
      keybake resample shot.usda -o baked.usda --fps 60
      cat shot.json | keybake resample - -o - --step 0.5 | jq '.tracks[0].times'
    """
    with session(**kw) as s:
        sampling = {k: kw[k] for k in ("fps", "step", "times", "start", "end", "method", "keep_keys",
                                       "extrapolate", "max_samples")}
        targets = _targets(inputs, output, out_dir, output_format)
        for _, dst in targets:
            check_destination(dst)  # fail before a long bake, not after it
        for src, dst in targets:
            anim = s.load(src, input_format=input_format, select=select)
            s.save(keybake.resample(anim, **sampling), dst, output_format=output_format, **_usd_options(kw))
            s.progress(f"keybake: baked {src} -> {dst}")


@click.command()
@click.argument("input_path", metavar="INPUT")
@output_options
@input_options
@common_options
def convert(input_path, output, input_format, output_format, select, **kw):
    """Change format (JSON <-> USD), keeping the keys as they are."""
    with session(**kw) as s:
        if not output:
            raise click.UsageError("missing -o/--output (use '-' for stdout)")
        check_destination(output)
        anim = s.load(input_path, input_format=input_format, select=select)
        s.save(anim, output, output_format=output_format, **_usd_options(kw))


def _print_report(report: dict) -> None:
    click.echo(f"timeCodesPerSecond {report['timeCodesPerSecond']:g}  framesPerSecond {report['framesPerSecond']:g}  "
               f"keys {report['keyRange'][0]:g}..{report['keyRange'][1]:g}  tracks {report['trackCount']}")
    for t in report["tracks"]:
        name = t["name"] + (f"[{t['joint']}]" if t["joint"] else "")
        click.echo(f"{name}: {t['keys']} keys {t['start']:g}..{t['end']:g}  {t['source']}  "
                   f"max step {t['maxAngularStepDeg']:.3f} deg")
        for w in t["warnings"]:
            click.echo(f"  warning: {w}")
    for w in report["warnings"]:
        click.echo(f"warning: {w}")


@click.command("inspect")
@click.argument("input_path", metavar="INPUT")
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON.")
@input_options
@common_options
def inspect_cmd(input_path, as_json, input_format, select, **kw):
    """List tracks, key counts, time ranges, sources and warnings."""
    with session(**kw) as s:
        anim = s.load(input_path, input_format=input_format, select=select)
        report = inspect_animation(anim, load_warnings=s.warnings)
        if as_json:
            click.echo(json.dumps(report, indent=2))
        else:
            _print_report(report)


def _format_diff(d) -> str:
    if d.missing:
        return f"{d.label}: {d.missing}"
    parts = [f"rot {d.rot_deg:.6g} deg", f"pos {d.pos:.6g}", f"scale {d.scale:.6g}"]
    parts += [f"{k} {v:.6g}" for k, v in (("shell", d.shell), ("mesh", d.mesh)) if v is not None]
    return f"{d.label}: " + "  ".join(parts)


@click.command()
@click.argument("a", metavar="A")
@click.argument("b", metavar="B")
@method_option("How A and B are evaluated between their keys")
@click.option("--rot-tol", type=float, default=1e-3, show_default=True, help="Degrees.")
@click.option("--pos-tol", type=float, default=1e-5, show_default=True, help="Scene units.")
@click.option("--scale-tol", type=float, default=1e-5, show_default=True, help="Absolute.")
@click.option("--shell", type=float, metavar="R", help="Also measure displacement of virtual vertices at distance R.")
@click.option("--mesh", "mesh", type=str, metavar="FILE", help="Also measure displacement of this mesh's vertices.")
@click.option("--dist-tol", type=float, default=1e-5, show_default=True, help="Tolerance for --shell/--mesh.")
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON.")
@input_options
@common_options
def diff(a, b, method, rot_tol, pos_tol, scale_tol, shell, mesh, dist_tol, as_json, input_format, select, **kw):
    """Compare B with A at both files' key times and midpoints; exit 1 beyond tolerance."""
    with session(**kw) as s:
        anim_a = s.load(a, input_format=input_format, select=select)
        anim_b = s.load(b, input_format=input_format, select=select)
        points = mesh_hull_points(mesh) if mesh else None
        diffs = diff_animations(anim_a, anim_b, method=method, rot_tol=rot_tol, pos_tol=pos_tol,
                                scale_tol=scale_tol, dist_tol=dist_tol, shell=shell, mesh_points=points)
        different = any(d.different for d in diffs)
        if as_json:
            click.echo(json.dumps({"different": different, "tracks": [d.as_dict() for d in diffs]}, indent=2))
        else:
            for d in diffs:
                click.echo(_format_diff(d))
            click.echo("different" if different else "same within tolerance")
    if different:
        raise click.exceptions.Exit(EXIT_DIFFERENT)
