"""keybake: resample keyframed 3D transforms with rotation-correct interpolation."""
from __future__ import annotations

__version__ = "0.1.0"

from .errors import KeybakeError, KeybakeWarning  # noqa: E402
from .model import Animation, Track, EULER_ORDERS  # noqa: E402
from .formats import load, save  # noqa: E402
