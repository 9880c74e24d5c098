"""The robot: descriptions of the arms (Baxter, Panda, iiwa), the arm in PyBullet (load, IK),
path execution, recording, GUI pacing, the map from scenario units into the workspace box,
and the export of joint trajectories.

The descriptions, the workspace map and the exports are pure numpy; the rest goes through
PyBullet (:mod:`hmmr_bullet.robot.bullet`), loaded on first use of :class:`Arm`,
:class:`Baxter`, :func:`execute_path` or the video classes, so that reading a scenario file
does not load a physics engine.
"""

import importlib

from ..errors import RobotError
from .description import (ARM_JOINTS, HOME_POSE, ROBOTS, RobotDescription, describe, fk_independent, robot_names,
                          urdf_path, validate_urdf, yourdfpy_fk)
from .workspace import WorkspaceMap

_LAZY = {"Arm": "arm", "Baxter": "arm", "ExecutionResult": "execution", "execute_path": "execution",
         "Camera": "video", "VideoRecorder": "video"}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["ARM_JOINTS", "HOME_POSE", "ROBOTS", "Arm", "RobotDescription", "describe", "fk_independent",
           "robot_names", "Baxter", "Camera", "ExecutionResult", "RobotError", "VideoRecorder", "WorkspaceMap",
           "execute_path", "urdf_path", "validate_urdf", "yourdfpy_fk"]
