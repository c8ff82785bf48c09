"""``python -m keybake``: the command line (the only place the library reaches the CLI)."""
from keybake.cli.main import main

main()
