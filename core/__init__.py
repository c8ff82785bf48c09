"""keybake: resample keyframed 3D transforms with rotation-correct interpolation.

Conventions: quaternions are w first; matrices are column-vector (translation
in the last column); times are USD time codes; Euler angles are degrees
listed x, y, z with USD's order meaning (rotateXYZ: R = Rz·Ry·Rx).
"""
from __future__ import annotations

__version__ = "0.1.0"

from .errors import KeybakeError, KeybakeWarning  # noqa: E402
from .model import Animation, Track, EULER_ORDERS, track_euler  # noqa: E402
from .formats import load, save  # noqa: E402
from .resample import resample, evaluate, RESAMPLE_DEFAULTS  # noqa: E402
from .reduce import reduce, reduce_with_report, REDUCE_DEFAULTS  # noqa: E402
from . import methods, interpolate  # noqa: E402
from .batch import batch, expand_inputs  # noqa: E402  (the function shadows the module name; import keybake.batch as a module via importlib)
from .methods import Method, METHODS, register_method, get_method  # noqa: E402
from .quaternion import (  # noqa: E402
    quat_multiply, quat_conjugate, quat_normalize, quat_make_continuous, quat_rotate,
    matrix_from_quat, quat_from_matrix, quat_from_axis_angle, axis_angle_from_quat,
    quat_angle, quat_slerp, quat_nlerp, quat_power,
)
from .euler import quat_from_euler, euler_from_quat, matrix_from_euler, euler_from_matrix  # noqa: E402
from .dualquat import (  # noqa: E402
    dq_from_quat_translation, quat_translation_from_dq, matrix_from_dq, dq_multiply,
    dq_conjugate_quat, dq_conjugate_dual, dq_conjugate_both, dq_normalize, dq_transform_point,
    screw_from_dq, dq_sclerp, dq_dlb,
)
from .matrix import matrix_from_trs, trs_from_matrix  # noqa: E402
from .world import world, world_matrices  # noqa: E402
from . import skin  # noqa: E402  (numpy only; keybake.skin.usd / .bake import pxr when used)

__all__ = [name for name in dir() if not name.startswith("_")]
