"""The ``keybake`` command group and its entry point."""
from __future__ import annotations

import sys

import click

import keybake

from .commands import convert, diff, inspect_cmd, resample
from .session import EXIT_ERROR


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(keybake.__version__, prog_name="keybake")
def cli():
    """Resample keyframed 3D transforms with rotation-correct interpolation.

    Reads and writes keybake JSON and OpenUSD (.usda/.usdc/.usd; .usdz read
    only). '-' is stdin/stdout (JSON unless --input-format/--output-format).
    """


for command in (resample, convert, inspect_cmd, diff):
    cli.add_command(command)


def main(argv=None):
    """Console entry point: usage errors become one ``keybake: error:`` line, exit 2."""
    try:
        rv = cli.main(args=argv, prog_name="keybake", standalone_mode=False)
    except click.exceptions.Exit as e:
        sys.exit(e.exit_code)
    except click.Abort:
        click.echo("keybake: error: aborted", err=True)
        sys.exit(EXIT_ERROR)
    except click.UsageError as e:
        where = e.ctx.command_path if e.ctx else "keybake"
        click.echo(f"keybake: error: {where}: {' '.join(e.format_message().split())} (see --help)", err=True)
        sys.exit(EXIT_ERROR)
    except click.ClickException as e:
        click.echo(f"keybake: error: {' '.join(e.format_message().split())}", err=True)
        sys.exit(EXIT_ERROR)
    sys.exit(rv or 0)


if __name__ == "__main__":  # pragma: no cover
    main()
