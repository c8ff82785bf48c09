"""The registry of commands the ``keybake`` group is built from.

Adding a command is one module defining a :class:`click.Command` plus one
:func:`register_command` line in :mod:`keybake.cli.main`; a command registered
at run time (a plug-in, a test) is listed and runnable at once.
"""
from __future__ import annotations

import click

__all__ = ["COMMANDS", "register_command", "RegistryGroup"]

#: Command name -> click command, in registration order (the order of ``--help``).
COMMANDS: dict[str, click.Command] = {}


def register_command(command: click.Command) -> click.Command:
    """Add ``command`` under its name (replacing one of the same name); return it."""
    COMMANDS[command.name] = command
    return command


class RegistryGroup(click.Group):
    """A group whose subcommands are read from :data:`COMMANDS` when it runs."""

    def list_commands(self, ctx):
        return list(COMMANDS)

    def get_command(self, ctx, name):
        return COMMANDS.get(name)
