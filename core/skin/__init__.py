"""Skinning: deform meshes by their joints (linear blend and dual-quaternion skinning).

The maths (:func:`lbs`, :func:`dqs`) is plain numpy and cheap to import;
reading UsdSkel bindings and baking a stage live in :mod:`keybake.skin.usd`
(which imports pxr).  Formulas: ``docs/skinning.md``.
"""
from __future__ import annotations

from .blend import DEFAULT_BLOCK, dqs, lbs, split_rigid

__all__ = ["lbs", "dqs", "split_rigid", "DEFAULT_BLOCK", "SKINNING", "SKINNING_CHOICES"]

#: ``--skinning`` choices: the two blends, and ``source`` (each mesh's own
#: ``primvars:skel:skinningMethod``).
SKINNING = {"lbs": lbs, "dqs": dqs}
#: ``--skinning`` values, the default first.
SKINNING_CHOICES = ("source", "dqs", "lbs")
