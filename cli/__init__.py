"""keybake's click front end (``keybake.cli``). No maths or file formats here."""
