"""Skinning: deform meshes by their joints (linear blend and dual-quaternion skinning).

The maths (:func:`lbs`, :func:`dqs`) is plain numpy and cheap to import;
reading UsdSkel bindings and baking a stage live in :mod:`keybake.skin.usd`
(which imports pxr).  Formulas: ``docs/skinning.md``.
"""
from __future__ import annotations

from .blend import DEFAULT_BLOCK, dqs, lbs, split_rigid

__all__ = ["lbs", "dqs", "split_rigid", "bake_any", "DEFAULT_BLOCK", "SKINNING", "SKINNING_CHOICES"]

#: ``--skinning`` choices: the two blends, and ``source`` (each mesh's own
#: ``primvars:skel:skinningMethod``).
SKINNING = {"lbs": lbs, "dqs": dqs}
#: ``--skinning`` values, the default first.
SKINNING_CHOICES = ("source", "dqs", "lbs")


def bake_any(path, *, overlay: bool = False, **options):
    """Prepare a skinning bake of a USD stage or a glTF file (by its extension), see :func:`keybake.skin.bake.bake_skinning`.

    ``overlay=True``: the result is for a USD overlay, which only a USD
    input can have (a glTF input is refused with a message saying so).
    """
    import os

    from ..errors import KeybakeError

    if os.path.splitext(str(path))[1].lower() in (".gltf", ".glb"):
        if overlay:
            raise KeybakeError("expected a mesh-sequence output (NAME_####.ply|obj|glb|stl) for a glTF input, "
                               "got a USD overlay (it sublayers a USD input)", file=str(path))
        from .gltf import bake_gltf_skinning

        return bake_gltf_skinning(path, **options)
    from .bake import bake_skinning

    return bake_skinning(path, **options)
