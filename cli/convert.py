"""``keybake convert``: read -> write in another format, keys unchanged."""
from __future__ import annotations

import click

from .options import FormatCommand, common_options, input_options, output_options
from .session import session


@click.command("convert", cls=FormatCommand, roles=("input", "output"))
@click.argument("input_path", metavar="INPUT")
@output_options
@input_options
@common_options
def command(input_path, output, input_format, output_format, select, **kw):
    """Change format (JSON <-> USD), keeping the keys as they are."""
    with session(**kw) as s:
        if not output:
            raise click.UsageError("missing -o/--output (use '-' for stdout)")
        s.check_output(output, output_format=output_format)
        anim = s.load(input_path, input_format=input_format, select=select)
        s.save(anim, output, output_format=output_format)
