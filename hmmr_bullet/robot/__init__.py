"""The robot: the Baxter description, the arm in PyBullet (load, IK), path execution,
recording, GUI pacing, and the map from scenario units into the workspace box.

Only this subpackage imports PyBullet (through :mod:`hmmr_bullet.robot.bullet`); the
workspace map is pure numpy. Importing ``hmmr_bullet.robot`` loads PyBullet.
"""

from ..errors import RobotError
from .arm import Baxter
from .description import ARM_JOINTS, HOME_POSE, urdf_path, validate_urdf, yourdfpy_fk
from .execution import ExecutionResult, execute_path
from .video import Camera, VideoRecorder
from .workspace import WorkspaceMap

__all__ = ["ARM_JOINTS", "HOME_POSE", "Baxter", "Camera", "ExecutionResult", "RobotError", "VideoRecorder",
           "WorkspaceMap", "execute_path", "urdf_path", "validate_urdf", "yourdfpy_fk"]
