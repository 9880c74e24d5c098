"""Recording runs to ``.gif`` / ``.mp4``: TinyRenderer frames (headless), path markers,
and a camera set from the scenario's ``[robot]`` table."""

from __future__ import annotations

import os
import pathlib
from dataclasses import dataclass

import numpy as np

from ..errors import RobotError
from .bullet import p


@dataclass(frozen=True)
class Camera:
    """Where the video camera looks: ``target`` (m, base frame), ``distance`` (m), ``yaw`` and
    ``pitch`` (degrees), as PyBullet's ``computeViewMatrixFromYawPitchRoll`` takes them."""

    target: tuple[float, float, float] = (0.55, 0.25, -0.05)
    distance: float = 1.5
    yaw: float = 150.0
    pitch: float = -20.0
    width: int = 320
    height: int = 240

    def render(self, client_id: int) -> np.ndarray:
        """(H, W, 3) uint8 RGB frame of the scene (TinyRenderer, works headless)."""
        view = p.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=list(self.target), distance=self.distance, yaw=self.yaw, pitch=self.pitch,
            roll=0.0, upAxisIndex=2, physicsClientId=client_id,
        )
        proj = p.computeProjectionMatrixFOV(fov=50.0, aspect=self.width / self.height, nearVal=0.05, farVal=6.0,
                                            physicsClientId=client_id)
        _, _, rgba, _, _ = p.getCameraImage(self.width, self.height, view, proj, renderer=p.ER_TINY_RENDERER,
                                            physicsClientId=client_id)
        return np.asarray(rgba, dtype=np.uint8).reshape(self.height, self.width, 4)[:, :, :3].copy()


class VideoRecorder:
    """Collect frames and write them as .gif (imageio) or .mp4 (imageio-ffmpeg) on :meth:`close`.

    Pass one to several :func:`~hmmr_bullet.robot.execution.execute_path` calls to record them into one file.
    """

    FPS = 20.0

    def __init__(self, path: str | os.PathLike, fps: float = FPS, camera: Camera | None = None) -> None:
        self.fps = float(fps)
        self.camera = camera or Camera()
        self._markers: dict[int, list[int]] = {}  # per PyBullet client: the marker pool
        self.path = pathlib.Path(path)
        suffix = self.path.suffix.lower()
        if suffix not in (".gif", ".mp4"):
            raise RobotError(f"video: {self.path}: expected a .gif or .mp4 file name")
        if suffix == ".mp4":
            try:
                import imageio_ffmpeg  # noqa: F401
            except ImportError:
                raise RobotError(
                    f"video: {self.path}: writing .mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg) - or use .gif"
                ) from None
        if not self.path.parent.exists():
            raise RobotError(f"video: {self.path}: directory {self.path.parent} does not exist")
        self.suffix = suffix
        self.frames: list[np.ndarray] = []

    def add(self, frame: np.ndarray) -> None:
        """Append one (H, W, 3) uint8 frame."""
        self.frames.append(frame)

    def capture(self, arm) -> None:
        """Render the arm's scene with :attr:`camera` and append the frame."""
        self.add(self.camera.render(arm.client_id))

    def show_path(self, arm, path: np.ndarray, every: int = 2) -> None:
        """Place small green spheres along the commanded path, so it shows in TinyRenderer
        frames (debug lines only draw in the GUI). Visual only: no collision, no mass.

        The spheres are a pool reused across runs and parked out of view by :meth:`hide_path`:
        PyBullet's removeBody of batch-created bodies corrupts later joint indexing.
        """
        c = arm.client_id
        pts = path[::every]
        pool = self._markers.setdefault(c, [])
        if len(pool) < len(pts):
            shape = p.createVisualShape(p.GEOM_SPHERE, radius=0.004, rgbaColor=[0.1, 0.8, 0.2, 1.0],
                                        physicsClientId=c)
            for _ in range(len(pts) - len(pool)):
                pool.append(p.createMultiBody(baseMass=0.0, baseVisualShapeIndex=shape,
                                              baseCollisionShapeIndex=-1, physicsClientId=c))
        for m, q in zip(pool, pts):
            p.resetBasePositionAndOrientation(m, q.tolist(), [0, 0, 0, 1], physicsClientId=c)

    def hide_path(self, arm) -> None:
        """Park the path markers out of view until the next recorded run."""
        c = arm.client_id
        for m in self._markers.get(c, []):
            p.resetBasePositionAndOrientation(m, [0.0, 0.0, -50.0], [0, 0, 0, 1], physicsClientId=c)

    def close(self) -> None:
        """Write the collected frames to :attr:`path` (nothing without frames)."""
        import imageio.v2 as iio2
        import imageio.v3 as iio3

        if not self.frames:
            return
        try:
            if self.suffix == ".gif":
                iio3.imwrite(self.path, np.stack(self.frames), duration=1000.0 / self.fps, loop=0)
            else:
                iio2.mimwrite(self.path, self.frames, fps=self.fps, macro_block_size=1)
        except OSError as exc:
            raise RobotError(f"video: {self.path}: cannot write ({exc})") from None
