"""``keybake schema``: print the JSON Schema of the keybake JSON format, as shipped."""
from __future__ import annotations

import click

from keybake.formats.json_format import schema_text


@click.command("schema")
def command():
    """Print the JSON Schema of keybake JSON (format version 1).

    \b
    Example:
      keybake schema > keybake.schema.json
    """
    click.echo(schema_text(), nl=False)
