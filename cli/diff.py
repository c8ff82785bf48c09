"""``keybake diff``: read A and B -> :func:`keybake.compare.diff_animations` -> print; exit 1 if different."""
from __future__ import annotations

import json

import click

from keybake.compare import diff_animations, mesh_hull_points

from .options import FormatCommand, common_options, diff_options, input_options, json_option
from .session import EXIT_DIFFERENT, session


def _format_diff(d) -> str:
    if d.missing:
        return f"{d.label}: {d.missing}"
    parts = [f"rot {d.rot_deg:.6g} deg", f"pos {d.pos:.6g}", f"scale {d.scale:.6g}"]
    parts += [f"{k} {v:.6g}" for k, v in (("shell", d.shell), ("mesh", d.mesh)) if v is not None]
    return f"{d.label}: " + "  ".join(parts)


@click.command("diff", cls=FormatCommand, roles=("input",))
@click.argument("a", metavar="A")
@click.argument("b", metavar="B")
@diff_options
@json_option
@input_options
@common_options
def command(a, b, method, rot_tol, pos_tol, scale_tol, shell, mesh, dist_tol, as_json, input_format, select, **kw):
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
