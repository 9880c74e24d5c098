"""Map scenario units to the robot's workspace (metres, Baxter ``base`` frame).

The map is affine and keeps the aspect ratio: ``world = centre + scale * embed(p - c)``,
where ``c`` is the centre of the bounding box of the scenario's noise-free paths and
``embed`` places a 2-D scenario on a plane of the box (``[robot] plane``). ``scale`` is the
scenario's ``[robot] scale`` (m per unit) or, if unset, the largest that fits the paths in
the box. Pure numpy: usable without PyBullet, and without a scenario.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ScenarioError
from ..limits import MIN_SCALE

_PLANES = {"xy": (0, 1), "yz": (1, 2), "xz": (0, 2)}


@dataclass(frozen=True)
class WorkspaceMap:
    """The affine map from scenario units to the workspace box (metres); use :meth:`fit`."""

    centre: np.ndarray  # (3,) m, workspace box centre
    size: np.ndarray  # (3,) m, workspace box edge lengths
    origin: np.ndarray  # (D,) scenario units mapped to ``centre``
    scale: float  # m per scenario unit
    axes: tuple[int, ...]  # workspace axis of each scenario dimension

    @classmethod
    def fit(cls, paths: list[np.ndarray], *, centre, size, plane: str = "yz", scale: float | None = None,
            source: str = "<scenario>") -> "WorkspaceMap":
        """The map that places ``paths`` (noise-free paths, ``(M, D)`` each, scenario units)
        in the box ``centre``/``size`` (m): 2-D paths on ``plane``, 1-D along its first axis,
        scaled by ``scale`` m per unit or, if None, to fill 80 % of the box; 4 or more
        coordinates are a one-line :class:`~hmmr_bullet.errors.ScenarioError` naming ``source``."""
        centre, size = np.asarray(centre, float), np.asarray(size, float)
        dim = paths[0].shape[1]
        if not 1 <= dim <= 3:
            raise ScenarioError(f"{source}: {dim}-D paths: an arm's workspace has 3 axes, so a run on it takes "
                                "paths of 1 to 3 coordinates")
        axes = (0, 1, 2) if dim == 3 else _PLANES[plane][:dim]  # 1-D: along the plane's first axis
        pts = np.vstack(paths)
        lo, hi = pts.min(0), pts.max(0)
        origin = (lo + hi) / 2
        extent = hi - lo
        fit = np.min(np.where(extent > 0, size[list(axes)] / np.maximum(extent, 1e-300), np.inf))
        # auto scale fills 80 % of the box: room for reproductions that stray from the paths
        scale = scale if scale is not None else 0.8 * float(fit)
        if not np.isfinite(scale) or scale <= 0:
            raise ScenarioError(f"{source}: [robot] scale: cannot fit paths of zero extent in the workspace")
        if scale < MIN_SCALE:  # what the paths and starts span would shrink below what --scale allows
            raise ScenarioError(f"{source}: [robot] scale: the paths span {float(extent.max()):.3g} units, which "
                                f"fill the box at {scale:.2g} m per unit, below {MIN_SCALE:g}: give --scale")
        return cls(centre, size, origin, float(scale), tuple(axes))

    def to_world(self, p: np.ndarray) -> np.ndarray:
        """Scenario points ``(..., D)`` to workspace points ``(..., 3)`` in metres."""
        p = np.asarray(p, float)
        out = np.broadcast_to(self.centre, p.shape[:-1] + (3,)).copy()
        out[..., list(self.axes)] += self.scale * (p - self.origin)
        return out

    def to_scenario(self, w: np.ndarray) -> np.ndarray:
        """Workspace points ``(..., 3)`` (m) back to scenario units ``(..., D)``: the inverse of
        :meth:`to_world`, a 2-D scenario's points projected onto its plane."""
        w = np.asarray(w, float)
        return self.origin + (w[..., list(self.axes)] - self.centre[list(self.axes)]) / self.scale

    def outside(self, w: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        """Which workspace points ``(..., 3)`` lie outside the box: bool ``(...)``."""
        return np.any(np.abs(np.asarray(w) - self.centre) > self.size / 2 + tol, axis=-1)
