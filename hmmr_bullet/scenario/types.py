"""The trajectory types of a scenario: a noise-free path with a timing profile, or the mean
of recorded demonstrations. Both give ``at(s)``, ``timing(u)`` and ``dense(n)``, so metrics
and figures treat recorded and synthetic types alike (docs/algorithm.md section 1).
"""

from __future__ import annotations

import math

import numpy as np

from ..data import lasa
from ..errors import MissingExtraError, ScenarioError
from .config import TIMING_FIELDS
from .schema import validate


def _dense_polyline(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and their arc-length fraction in [0, 1]."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    return points, s / s[-1] if s[-1] > 0 else s  # zero length: refused by the caller


def _segments_to_points(start: list[float], segments: list[dict], label: str) -> np.ndarray:
    pts = [np.asarray(start, float)]
    for i, seg in enumerate(segments):
        cur = pts[-1]
        if seg["to"] is not None and seg["centre"] is None and seg["sweep"] is None:
            to = np.asarray(seg["to"], float)
            if to.shape != cur.shape:
                raise ScenarioError(f"{label} segments #{i + 1} to: expected {cur.size} numbers")
            pts.extend(np.linspace(cur, to, 50)[1:])
        elif seg["centre"] is not None and seg["sweep"] is not None and seg["to"] is None:
            if cur.size != 2:
                raise ScenarioError(f"{label} segments #{i + 1}: arcs need a 2-D path")
            c = np.asarray(seg["centre"], float)
            r = np.linalg.norm(cur - c)
            if r == 0:
                raise ScenarioError(f"{label} segments #{i + 1} centre: equals the current point")
            a0 = math.atan2(cur[1] - c[1], cur[0] - c[0])
            a = a0 + np.radians(seg["sweep"]) * np.linspace(0, 1, 100)[1:]
            pts.extend(c + r * np.stack([np.cos(a), np.sin(a)], axis=1))
        else:
            raise ScenarioError(f"{label} segments #{i + 1}: give either 'to' (a line) or "
                                f"'centre' and 'sweep' (an arc, degrees)")
    return np.asarray(pts)


class TrajectoryType:
    """A noise-free path ``p(s)``, ``s`` in [0, 1], with a timing profile ``s = w(u)``."""

    def __init__(self, spec: dict, dim: int, label: str):
        self.name: str = spec["name"]
        path = spec["path"]
        kind = path["kind"]
        self._kind = kind
        need = {"polyline": ("points",), "segments": ("start", "segments"),
                "sine": ("start", "end", "amplitude")}[kind]
        for key in need:
            if path[key] is None:
                raise ScenarioError(f"{label} path: kind '{kind}' needs the key '{key}'")
        if kind == "sine":
            self._start, self._end, self._amp = (np.asarray(path[k], float) for k in ("start", "end", "amplitude"))
            self._cycles = path["cycles"]
            shapes = {v.size for v in (self._start, self._end, self._amp)}
            if shapes != {dim}:
                raise ScenarioError(f"{label} path: start, end and amplitude need {dim} numbers each")
        else:
            pts = (np.asarray(path["points"], float) if kind == "polyline"
                   else _segments_to_points(path["start"], path["segments"], f"{label} path"))
            if pts.shape[1] != dim:
                raise ScenarioError(f"{label} path: points have {pts.shape[1]} coordinates, [scenario] dim = {dim}")
            self._pts, self._s = _dense_polyline(pts)
            if not np.all(np.diff(self._s) > 0):
                raise ScenarioError(f"{label} path: repeated consecutive points")
        timing = spec["timing"] or validate({}, TIMING_FIELDS, "[timing]", "<defaults>")
        self._timing_kind = timing["kind"]
        self._timing_amp = timing["amplitude"]
        self.end, self._ramp_from, self._rest = timing["end"], timing["ramp_from"], timing["rest"]

    def at(self, s: np.ndarray) -> np.ndarray:
        """Positions ``(len(s), D)`` at path parameters ``s`` (clipped to [0, 1])."""
        s = np.clip(np.asarray(s, float), 0.0, 1.0)
        if self._kind == "sine":
            wave = np.sin(2 * np.pi * self._cycles * s)[:, None]
            return self._start + s[:, None] * (self._end - self._start) + wave * self._amp
        return np.stack([np.interp(s, self._s, self._pts[:, d]) for d in range(self._pts.shape[1])], axis=1)

    def timing(self, u: np.ndarray) -> np.ndarray:
        """Path parameter ``s`` at normalised time ``u`` in [0, 1]: the end profile ``r(u)``,
        then the type's own timing ``s = w(r)`` (docs/algorithm.md section 1)."""
        r = self.progress(u)
        if self._timing_kind == "sine":
            return r + self._timing_amp * np.sin(2 * np.pi * r)
        if self._timing_kind == "minimum_jerk":
            return 10 * r**3 - 15 * r**4 + 6 * r**5
        return r

    def progress(self, u: np.ndarray) -> np.ndarray:
        """The end profile: progress ``r`` in [0, 1] at normalised time ``u``.

        ``none``: ``r = u``. ``rest``: ``r = w = min(u / (1 - rest), 1)``, then at rest.
        ``ramp``: with ``w`` as for ``rest`` and ``w1 = ramp_from``, constant speed
        ``c = 2 / (1 + w1)`` until ``w1``, then falling linearly to zero at ``w = 1``:
        ``r = c w - c max(w - w1, 0)^2 / (2 (1 - w1))``.
        """
        u = np.clip(np.asarray(u, float), 0.0, 1.0)
        if self.end == "none":
            return u
        w = np.minimum(u / (1.0 - self._rest), 1.0)
        if self.end == "rest":
            return w
        w1 = self._ramp_from
        c = 2.0 / (1.0 + w1)
        return np.clip(c * w - c * np.maximum(w - w1, 0.0) ** 2 / (2.0 * (1.0 - w1)), 0.0, 1.0)

    def dense(self, n: int = 1000) -> np.ndarray:
        """The whole path, ``(n, D)``, for timing-free nearest-point distances."""
        return self.at(np.linspace(0.0, 1.0, n))


class DemonstratedType:
    """A type defined by recorded demonstrations: its path is their mean in normalised time.

    Same interface as :class:`TrajectoryType` (``at``, ``timing``, ``dense``), so metrics
    and plots treat recorded and synthetic types alike. ``demos`` is ``(n, T, D)``.
    """

    def __init__(self, name: str, demos: np.ndarray):
        self.name = name
        self.demos = demos
        self._mean = demos.mean(0)

    def at(self, s: np.ndarray) -> np.ndarray:
        """Positions ``(len(s), D)`` of the mean demonstration at path parameters ``s`` in [0, 1]."""
        s = np.clip(np.asarray(s, float), 0.0, 1.0)
        u = np.linspace(0.0, 1.0, len(self._mean))
        return np.stack([np.interp(s, u, self._mean[:, d]) for d in range(self._mean.shape[1])], axis=1)

    end = "recorded"  # recorded demonstrations end as they were recorded

    def timing(self, u: np.ndarray) -> np.ndarray:
        """Recorded types keep their own timing: ``s = u``."""
        return np.clip(np.asarray(u, float), 0.0, 1.0)

    def dense(self, n: int = 1000) -> np.ndarray:
        """The mean path, ``(n, D)``, for timing-free nearest-point distances."""
        return self.at(np.linspace(0.0, 1.0, n))


def build_types(v: dict, sc: dict, source: str) -> list:
    """The ``[[types]]``: synthetic paths, or groups of recorded demonstrations (``[data]``)."""
    specs, dim = v["types"], sc["dim"]
    label = lambda i, t: f"{source}: [[types]] #{i + 1} ({t['name']})"  # noqa: E731
    if v["data"] is None:
        if v["demonstrations"] is None:
            raise ScenarioError(f"{source}: missing table [demonstrations] (or a [data] table naming recorded ones)")
        for i, t in enumerate(specs):
            if t["path"] is None or t["demos"] is not None:
                raise ScenarioError(f"{label(i, t)}: give a path (demos = [...] needs a [data] table)")
        return [TrajectoryType(t, dim, label(i, t)) for i, t in enumerate(specs)]
    data = v["data"]
    if v["demonstrations"] is not None:
        raise ScenarioError(f"{source}: [demonstrations] synthesises data; it cannot be combined with [data]")
    if dim != 2:
        raise ScenarioError(f"{source}: [scenario] dim: LASA demonstrations are 2-D, got dim = {dim}")
    try:
        recorded = lasa.load_shape(data["shape"])
    except MissingExtraError as e:
        raise MissingExtraError(f"{source}: [data] source = 'lasa': {e}") from None
    except ScenarioError as e:
        raise ScenarioError(f"{source}: [data] shape: {e}") from None
    used: set[int] = set()
    types = []
    for i, t in enumerate(specs):
        idx = t["demos"]
        if t["path"] is not None or idx is None:
            raise ScenarioError(f"{label(i, t)}: with [data], a type lists its demonstrations (demos = [0, 1]), not a path")
        if any(k != int(k) or k >= len(recorded) for k in idx):
            shown = ", ".join(f"{k:g}" for k in idx)
            raise ScenarioError(f"{label(i, t)} demos: expected indices 0..{len(recorded) - 1}, got [{shown}]")
        idx = [int(k) for k in idx]
        if used & set(idx) or len(set(idx)) != len(idx):
            raise ScenarioError(f"{label(i, t)} demos: a demonstration belongs to one type only, got {idx}")
        used |= set(idx)
        demos = np.stack([lasa.time_normalise(recorded[k], sc["n_steps"]) for k in idx])
        types.append(DemonstratedType(t["name"], demos))
    return types
