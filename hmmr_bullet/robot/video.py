"""Recording runs to ``.gif`` / ``.mp4``: TinyRenderer frames (headless), path markers,
and a camera set from the scenario's ``[robot]`` table."""

from __future__ import annotations

import io
import os
import pathlib
import tempfile
from dataclasses import dataclass

import numpy as np

from ..atomic import FILE_MODE, atomic_write, write_problem
from ..errors import OutputError, RobotError
from ..limits import MIN_CAMERA_DISTANCE
from .bullet import p


#: a GIF's colours outside its palette are matched to the palette this many at a time, so
#: that the distance table stays small (this many x 256 x 3)
NEAREST_BLOCK = 4096
#: a clip whose sampled frames hold more colours than this is not a flat-shaded render (frames
#: a user adds from a camera, noise): each frame then gets its own palette from Pillow, since
#: matching so many colours to one palette would take far longer
FLAT_COLOURS = 4096


def palette_of(colours: np.ndarray, counts: np.ndarray, size: int = 256) -> np.ndarray:
    """Which of ``colours`` (n, 3) to keep in a palette of ``size``: all of them if they fit.
    Otherwise the ``size // 2`` most frequent, then, one at a time, the colour furthest from
    those kept. Frequency alone would drop a small object's few shades (the path markers),
    whose pixels would then take a far colour; the second half bounds how far any goes."""
    if len(colours) <= size:
        return np.arange(len(colours))
    order = np.argsort(-counts, kind="stable")
    c = colours.astype(np.int64)
    keep: list[int] = []
    gap = np.full(len(c), np.iinfo(np.int64).max)  # squared distance to the nearest colour kept
    while len(keep) < size:
        k = int(order[len(keep)]) if len(keep) < size // 2 else int(gap.argmax())
        keep.append(k)
        gap = np.minimum(gap, ((c - c[k]) ** 2).sum(-1))  # one colour at a time: memory stays O(n)
    return np.array(keep)


SCENE_DEPTH = 5.0  # m past the target the camera still sees: the arm, its box and the floor around them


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

    @classmethod
    def framing(cls, box_centre, distance: float = 2.0, yaw: float = 50.0, pitch: float = -25.0) -> "Camera":
        """A camera that frames the robot base (at the origin, up to ~1 m) and the box in front."""
        c = np.asarray(box_centre, float)
        return cls((0.5 * c[0], 0.5 * c[1], 0.5 * (c[2] + 0.55)), distance, yaw, pitch)

    def _matrices(self, client_id: int):
        view = p.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=list(self.target), distance=self.distance, yaw=self.yaw, pitch=self.pitch,
            roll=0.0, upAxisIndex=2, physicsClientId=client_id,
        )
        proj = p.computeProjectionMatrixFOV(fov=50.0, aspect=self.width / self.height, nearVal=MIN_CAMERA_DISTANCE,
                                            farVal=self.distance + SCENE_DEPTH, physicsClientId=client_id)
        return view, proj

    def render(self, client_id: int) -> np.ndarray:
        """(H, W, 3) uint8 RGB frame of the scene (TinyRenderer, works headless)."""
        view, proj = self._matrices(client_id)
        _, _, rgba, _, _ = p.getCameraImage(self.width, self.height, view, proj, renderer=p.ER_TINY_RENDERER,
                                            physicsClientId=client_id)
        return np.asarray(rgba, dtype=np.uint8).reshape(self.height, self.width, 4)[:, :, :3].copy()

    def project(self, points: np.ndarray, client_id: int) -> np.ndarray:
        """Pixel coordinates ``(N, 2)`` of world points ``(N, 3)`` in this camera's frames."""
        view, proj = self._matrices(client_id)
        V = np.asarray(view).reshape(4, 4).T  # PyBullet's matrices are column-major
        P = np.asarray(proj).reshape(4, 4).T
        h = np.c_[points, np.ones(len(points))] @ (P @ V).T
        ndc = h[:, :2] / h[:, 3:4]
        return np.c_[(ndc[:, 0] + 1) * 0.5 * self.width, (1 - ndc[:, 1]) * 0.5 * self.height]


def video_problem(path: str | os.PathLike) -> str | None:
    """What keeps a clip from being written at ``path``, or None: a ``.gif`` or an ``.mp4``
    (with imageio-ffmpeg), in a folder that exists and may be written into (the clip of each
    method is written beside ``path``)."""
    path = pathlib.Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        return "expected a .gif or .mp4 file name"
    if suffix == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            return "writing .mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg) - or use .gif"
    if not path.parent.exists():
        return f"directory {path.parent} does not exist"
    problem = write_problem(path)
    return None if problem is None else f"cannot write ({problem})"


class VideoRecorder:
    """Collect frames and write them as .gif (Pillow) or .mp4 (imageio-ffmpeg) on :meth:`close`.

    Pass one to several :func:`~hmmr_bullet.robot.execution.execute_path` calls to record them into one file.
    """

    FPS = 20.0

    def __init__(self, path: str | os.PathLike, fps: float = FPS, camera: Camera | None = None) -> None:
        self.fps = float(fps)
        self.camera = camera or Camera()
        self._markers: dict[int, list[int]] = {}  # per PyBullet client: the marker pool
        self.path = pathlib.Path(path)
        problem = video_problem(self.path)
        if problem:
            raise RobotError(f"video: {self.path}: {problem}")
        self.suffix = self.path.suffix.lower()
        self.frames: list[np.ndarray] = []
        self.caption = ""  # drawn on every frame: scenario / method / start of the run
        self._expected: np.ndarray | None = None  # pixel path of the expected trajectory
        self._trail: list[tuple[float, float]] = []  # pixel path of the end effector so far

    def add(self, frame: np.ndarray) -> None:
        """Append one (H, W, 3) uint8 frame."""
        self.frames.append(frame)

    def capture(self, arm, ee: np.ndarray | None = None) -> None:
        """Render the arm's scene with :attr:`camera`, draw the expected path (blue), the end
        effector's trail (red) up to ``ee`` and the caption, and append the frame."""
        from PIL import Image, ImageDraw  # imported here, as imageio below: only a recorded run pays for them

        frame = Image.fromarray(self.camera.render(arm.client_id))
        draw = ImageDraw.Draw(frame)
        if self._expected is not None:
            draw.line([tuple(q) for q in self._expected], fill=(40, 90, 230), width=2)
        if ee is not None:
            self._trail.append(tuple(self.camera.project(np.asarray(ee, float)[None], arm.client_id)[0]))
            if len(self._trail) > 1:
                draw.line(self._trail, fill=(220, 30, 30), width=3)
        if self.caption:
            draw.rectangle([0, 0, self.camera.width, 14], fill=(255, 255, 255))
            draw.text((4, 2), self.caption, fill=(0, 0, 0))
        self.add(np.asarray(frame))

    def show_path(self, arm, path: np.ndarray, every: int = 2, expected: np.ndarray | None = None) -> None:
        """Place small green spheres along the commanded path, so it shows in TinyRenderer
        frames (debug lines only draw in the GUI), and start a new trail; ``expected`` (T, 3)
        is drawn over the frames. Visual only: no collision, no mass.

        The spheres are a pool reused across runs and parked out of view by :meth:`hide_path`:
        PyBullet's removeBody of batch-created bodies corrupts later joint indexing.
        """
        arm.show_scenery()  # the whole robot in the frames, not only the simulated chain
        c = arm.client_id
        self._trail = []
        self._expected = None if expected is None else self.camera.project(np.asarray(expected, float), c)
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
        """Write the collected frames to :attr:`path` (nothing without frames), through a
        temporary file: an interrupted write leaves no half clip."""
        if not self.frames:
            return
        try:
            if self.suffix == ".gif":
                atomic_write(self.path, self._gif())
            else:
                self._mp4()
        except OutputError as exc:  # already names the file and the reason
            raise RobotError(f"video: {exc}") from None
        except OSError as exc:
            raise RobotError(f"video: {self.path}: cannot write ({exc.strerror or exc})") from None

    def _gif(self) -> bytes:
        from PIL import Image

        # One palette for the whole clip instead of one per frame, from the colours of frames
        # spread over it (see palette_of); every pixel then maps through one lookup table.
        def rgb(keys):
            return np.stack([keys >> 16, (keys >> 8) & 255, keys & 255], axis=-1)

        keys = [(f[..., 0].astype(np.int32) << 16) | (f[..., 1].astype(np.int32) << 8) | f[..., 2]
                for f in self.frames]
        ms = round(1000.0 / self.fps)  # a frame's duration
        seen, counts = np.unique(np.concatenate(keys[:: max(1, len(keys) // 16)]), return_counts=True)
        if len(seen) > FLAT_COLOURS:
            import imageio.v3 as iio

            return iio.imwrite("<bytes>", np.stack(self.frames), extension=".gif", duration=ms, loop=0)
        table = seen[palette_of(rgb(seen), counts)]
        index = np.full(1 << 24, -1, dtype=np.int16)
        index[table] = np.arange(len(table))
        colours = rgb(table)
        palette = np.zeros((256, 3), dtype=np.uint8)
        palette[: len(table)] = colours
        indexed = []
        for k in keys:
            at = index[k]
            if (at < 0).any():  # colours first seen in this frame: their nearest in the palette
                others = np.unique(k[at < 0])
                for part in np.array_split(others, -(-len(others) // NEAREST_BLOCK)):
                    index[part] = ((rgb(part)[:, None] - colours[None]) ** 2).sum(-1).argmin(1)
                at = index[k]
            indexed.append(Image.fromarray(at.astype(np.uint8)))
            indexed[-1].putpalette(palette.tobytes())  # an "L" image with a palette becomes a "P" one
        buf = io.BytesIO()
        indexed[0].save(buf, format="GIF", save_all=True, append_images=indexed[1:],
                        duration=ms, loop=0)
        return buf.getvalue()

    def _mp4(self) -> None:
        import imageio.v2 as iio2

        fd, tmp = tempfile.mkstemp(dir=self.path.parent, prefix=f".{self.path.stem}.", suffix=".mp4")
        os.close(fd)
        try:
            iio2.mimwrite(tmp, self.frames, fps=self.fps, macro_block_size=1)
            os.chmod(tmp, FILE_MODE)
            os.replace(tmp, self.path)
        finally:
            pathlib.Path(tmp).unlink(missing_ok=True)
