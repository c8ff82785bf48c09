"""``keybake convert``: read -> write in another format, keys unchanged."""
from __future__ import annotations

import click

from keybake.report import RunReport

from .options import FormatCommand, common_options, dry_run_option, input_options, output_options, report_option
from .reporting import check_report, make_parents, run_batch
from .resample import job_options
from .session import session


@click.command("convert", cls=FormatCommand, roles=("input", "output"))
@click.argument("input_path", metavar="INPUT")
@output_options
@click.option("--parents", is_flag=True, help="Create missing parent folders of -o FILE.")
@input_options
@report_option
@dry_run_option
@common_options
def command(input_path, output, flatten, parents, input_format, output_format, select, report, dry_run, force, **kw):
    """Change format (JSON <-> USD), keeping the keys as they are.

    \b
    Examples:
      keybake convert shot.usda -o shot.json
      keybake convert shot.json -o shot.usdc --report convert.json
    """
    with session(**kw) as s:
        if not output:
            raise click.UsageError("missing -o/--output (use '-' for stdout)")
        check_report(report, [output], [input_path])
        if parents and not dry_run and output != "-":
            make_parents(output)
        if not dry_run:
            s.check_output(output, output_format=output_format, inputs=[input_path], force=force)  # before reading
        options = job_options(s, input_format, output_format, select, flatten, resample=False)
        run_batch(s, [(input_path, output, options)], dry_run=dry_run,
                  report=RunReport("convert", dry_run=dry_run) if report else None, report_dest=report)
