"""Scenario files: load, validate, and synthesise seeded demonstrations.

A scenario (``scenarios/*.toml``) is the single source of truth of an experiment: the
trajectory types (a noise-free path and a timing profile each), how demonstrations are
made from them, the model and reproduction settings, the start points with the type each
should produce, and the robot mapping.
"""

from __future__ import annotations

import copy
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import MissingExtraError, ScenarioError
from .schema import Field, validate

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

NOISE_MODELS = ("iid_xv", "iid_x", "smooth")
PATH_KINDS = ("polyline", "segments", "sine")
TIMING_KINDS = ("constant", "sine", "minimum_jerk")
DATA_SOURCES = ("lasa",)
METHODS = ("gmm", "calinon", "hmmr", "hmmr_maxproduct", "bcf")

_SEGMENT = {
    "to": Field("vector", default=None, min_len=2),
    "centre": Field("vector", default=None, length=2),
    "sweep": Field("float", default=None, low=-360.0, high=360.0),
}
_PATH = {
    "kind": Field("str", choices=PATH_KINDS),
    "points": Field("points", default=None, min_len=2),  # polyline
    "start": Field("vector", default=None, min_len=2),  # segments, sine
    "segments": Field("tables", default=None, min_len=1, fields=_SEGMENT),
    "end": Field("vector", default=None, min_len=2),  # sine
    "amplitude": Field("vector", default=None, min_len=2),  # sine
    "cycles": Field("float", default=1.0, low=0.0),  # sine
}
_TIMING = {
    "kind": Field("str", default="constant", choices=TIMING_KINDS),
    # s = u + amplitude * sin(2 pi u); |amplitude| < 1/(2 pi) keeps s monotonic
    "amplitude": Field("float", default=0.0, low=-1 / (2 * math.pi), high=1 / (2 * math.pi)),
}
_TYPE = {
    "name": Field("str"),
    "path": Field("table", default=None, fields=_PATH),  # synthetic types
    "demos": Field("vector", default=None, min_len=1, low=0.0),  # [data] types: demonstration indices
    "timing": Field("table", default=None, fields=_TIMING),
}
_START = {
    "name": Field("str"),
    "point": Field("vector", min_len=2),
    "expect": Field("str"),  # a type name, or "any" for an unbiased start
}
SCHEMA: dict[str, Field] = {
    "scenario": Field("table", fields={
        "name": Field("str"),
        "description": Field("str", default=""),
        "dim": Field("int", low=2, high=3),
        "tau": Field("float", low=0.0, strict_low=True),
        "n_steps": Field("int", low=2),
        "seed": Field("int", default=0, low=0),
    }),
    # recorded demonstrations instead of synthetic ones: types then list their demos
    "data": Field("table", default=None, fields={
        "source": Field("str", choices=DATA_SOURCES),
        "shape": Field("str"),
    }),
    "demonstrations": Field("table", default=None, fields={
        "per_type": Field("int", low=2),
        "noise": Field("str", default="iid_xv", choices=NOISE_MODELS),
        "variance": Field("float", low=0.0),
        "smooth_harmonics": Field("int", default=4, low=1),
    }),
    "types": Field("tables", min_len=1, fields=_TYPE),
    "model": Field("table", fields={
        "n_states": Field("int", low=2),
        "n_iter": Field("int", default=100, low=1),
        "tol": Field("float", default=1e-2, low=0.0, strict_low=True),
        "covars_prior": Field("float", default=1e-3, low=0.0, strict_low=True),
        "prune_threshold": Field("float", default=1e-3, low=0.0),
        "phase_weight": Field("float", default=1.0, low=0.0),
        "velocity_window": Field("int", default=0, low=0),
    }),
    "reproduction": Field("table", default=None, fields={
        "n_steps": Field("int", default=None, low=2),
        "gain": Field("str", default="adaptive", choices=("adaptive", "constant")),
        "kp": Field("float", default=100.0, low=0.0),
        "kp_min": Field("float", default=50.0, low=0.0),
        "kp_max": Field("float", default=200.0, low=0.0),
        "position_given": Field("str", default="estimated_velocity",
                                choices=("estimated_velocity", "current_velocity")),
        "bcf_gamma": Field("float", default=0.5, low=0.0, high=1.0, strict_low=True),
        "bcf_threshold": Field("float", default=0.01, low=0.0, high=1.0),
    }),
    "metrics": Field("table", default=None, fields={
        "switch_margin": Field("float", default=None, low=0.0, strict_low=True),
        "switch_min_run": Field("int", default=5, low=1),
        "decision_mass": Field("float", default=0.9, low=0.5, high=1.0),
        "completion_tol": Field("float", default=None, low=0.0, strict_low=True),
    }),
    "starts": Field("tables", min_len=1, fields=_START),
    # start points along a line, to find where the produced type changes (ALGORITHM.md 5)
    "sweep": Field("table", default=None, fields={
        "base": Field("str"),  # the start point whose other coordinates are kept
        "axis": Field("int", default=0, low=0, high=2),
        "from": Field("float"),
        "to": Field("float"),
        "step": Field("float", low=0.0, strict_low=True),
    }),
    "robot": Field("table", default=None, fields={
        "arm": Field("str", default="left", choices=("left", "right")),
        "workspace_centre": Field("vector", default=[0.60, 0.30, -0.05], length=3),
        "workspace_size": Field("vector", default=[0.25, 0.60, 0.60], length=3, low=0.0, strict_low=True),
        "scale": Field("float", default=None, low=0.0, strict_low=True),
        "plane": Field("str", default="yz", choices=("xy", "yz", "xz")),
        "ee_orientation": Field("vector", default=[0.0, 1.0, 0.0, 0.0], length=4),
        "sim_rate": Field("float", default=240.0, low=1.0),
        "time_scale": Field("float", default=4.0, low=0.0, strict_low=True),
        "position_gain": Field("float", default=0.3, low=0.0, strict_low=True, high=1.0),
        "velocity_gain": Field("float", default=1.0, low=0.0, high=1.0),
        "max_force": Field("float", default=None, low=0.0, strict_low=True),  # None: 10x URDF effort
        "kinematic": Field("bool", default=False),
    }),
}


def _table_defaults(key: str) -> dict[str, Any]:
    return validate({}, SCHEMA[key].fields or {}, f"[{key}]", "<defaults>")


# ---------------------------------------------------------------------------- paths


def _dense_polyline(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and their arc-length fraction in [0, 1]."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    return points, s / s[-1]


def _segments_to_points(start: list[float], segments: list[dict], label: str) -> np.ndarray:
    pts = [np.asarray(start, float)]
    for i, seg in enumerate(segments):
        cur = pts[-1]
        if seg["to"] is not None and seg["centre"] is None:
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
        timing = spec["timing"] or validate({}, _TIMING, "[timing]", "<defaults>")
        self._timing_kind = timing["kind"]
        self._timing_amp = timing["amplitude"]

    def at(self, s: np.ndarray) -> np.ndarray:
        """Positions ``(len(s), D)`` at path parameters ``s`` (clipped to [0, 1])."""
        s = np.clip(np.asarray(s, float), 0.0, 1.0)
        if self._kind == "sine":
            wave = np.sin(2 * np.pi * self._cycles * s)[:, None]
            return self._start + s[:, None] * (self._end - self._start) + wave * self._amp
        return np.stack([np.interp(s, self._s, self._pts[:, d]) for d in range(self._pts.shape[1])], axis=1)

    def timing(self, u: np.ndarray) -> np.ndarray:
        """Path parameter ``s`` at normalised time ``u`` in [0, 1]."""
        u = np.clip(np.asarray(u, float), 0.0, 1.0)
        if self._timing_kind == "sine":
            return u + self._timing_amp * np.sin(2 * np.pi * u)
        if self._timing_kind == "minimum_jerk":
            return 10 * u**3 - 15 * u**4 + 6 * u**5
        return u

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
        s = np.clip(np.asarray(s, float), 0.0, 1.0)
        u = np.linspace(0.0, 1.0, len(self._mean))
        return np.stack([np.interp(s, u, self._mean[:, d]) for d in range(self._mean.shape[1])], axis=1)

    def timing(self, u: np.ndarray) -> np.ndarray:
        return np.clip(np.asarray(u, float), 0.0, 1.0)

    def dense(self, n: int = 1000) -> np.ndarray:
        return self.at(np.linspace(0.0, 1.0, n))


def _types(v: dict, sc: dict, source: str) -> list:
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
    from . import lasa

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


# ---------------------------------------------------------------------------- demonstrations


@dataclass
class Demonstrations:
    """Synthetic demonstrations: one entry per demonstration.

    ``positions[n]`` and ``velocities[n]`` are ``(T, D)`` arrays (scenario units and units/s),
    ``labels[n]`` the index of its type in ``type_names``, ``dt`` the time step (s).
    """

    positions: list[np.ndarray]
    velocities: list[np.ndarray]
    labels: np.ndarray
    type_names: tuple[str, ...]
    dt: float

    @property
    def features(self) -> list[np.ndarray]:
        """``[x, xdot]`` arrays, ``(T, 2D)`` each, as the HMM sees them."""
        return [np.hstack([x, v]) for x, v in zip(self.positions, self.velocities)]


@dataclass(frozen=True)
class Start:
    """A start point and the type it should produce (``None``: unbiased, any type)."""

    name: str
    point: np.ndarray
    expect: str | None

    @property
    def biased(self) -> bool:
        return self.expect is not None


@dataclass
class Scenario:
    """A validated scenario file. Use :meth:`load`."""

    name: str
    source: str
    raw: dict[str, Any]
    dim: int
    tau: float
    n_steps: int
    seed: int
    types: list[TrajectoryType]
    starts: list[Start]
    demo: dict[str, Any]
    model: dict[str, Any]
    reproduction: dict[str, Any]
    metrics: dict[str, Any]
    robot: dict[str, Any]
    sweep: dict[str, Any] | None = None
    description: str = ""
    _extent: float = field(default=0.0, repr=False)

    # -- loading -------------------------------------------------------------
    @classmethod
    def load(cls, path: str | Path) -> "Scenario":
        """Read and validate a scenario file; raise :class:`ScenarioError` naming file and key."""
        p = Path(path)
        src = p.name
        try:
            text = p.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise ScenarioError(f"{p}: scenario file not found") from None
        except OSError as e:
            raise ScenarioError(f"{p}: cannot read scenario file ({e.strerror})") from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise ScenarioError(f"{src}: not valid TOML ({e})") from None
        return cls.from_dict(data, source=src)

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "<dict>") -> "Scenario":
        """Validate a parsed scenario (same rules as :meth:`load`)."""
        raw = copy.deepcopy(data)
        v = validate(data, SCHEMA, "", source)
        sc, dim = v["scenario"], v["scenario"]["dim"]
        types = _types(v, sc, source)
        names = [t.name for t in types]
        if len(set(names)) != len(names):
            raise ScenarioError(f"{source}: [[types]] name: type names must be unique, got {names}")
        start_names = [s["name"] for s in v["starts"]]
        if len(set(start_names)) != len(start_names):
            raise ScenarioError(f"{source}: [[starts]] name: start names must be unique, got {start_names}")
        starts = []
        for i, s in enumerate(v["starts"]):
            where = f"{source}: [[starts]] #{i + 1} ({s['name']})"
            if len(s["point"]) != dim:
                raise ScenarioError(f"{where} point: expected {dim} numbers, got {len(s['point'])}")
            if s["expect"] != "any" and s["expect"] not in names:
                raise ScenarioError(f"{where} expect: '{s['expect']}' is not a type (types: {', '.join(names)}, or 'any')")
            starts.append(Start(s["name"], np.asarray(s["point"], float),
                                None if s["expect"] == "any" else s["expect"]))
        model = v["model"]
        if sc["n_steps"] < model["n_states"]:
            raise ScenarioError(f"{source}: [scenario] n_steps = {sc['n_steps']} is smaller than "
                                f"[model] n_states = {model['n_states']}")
        rep = v["reproduction"] or _table_defaults("reproduction")
        if rep["n_steps"] is None:
            rep["n_steps"] = sc["n_steps"]
        if rep["kp_min"] > rep["kp_max"]:
            raise ScenarioError(f"{source}: [reproduction] kp_min = {rep['kp_min']} exceeds kp_max = {rep['kp_max']}")
        sweep = v["sweep"]
        if sweep is not None:
            if sweep["base"] not in [s.name for s in starts]:
                raise ScenarioError(f"{source}: [sweep] base: '{sweep['base']}' is not a start point name")
            if sweep["axis"] >= dim:
                raise ScenarioError(f"{source}: [sweep] axis: {sweep['axis']} is not below dim = {dim}")
            if sweep["to"] <= sweep["from"]:
                raise ScenarioError(f"{source}: [sweep] to: {sweep['to']} must exceed from = {sweep['from']}")
        out = cls(name=sc["name"], source=source, raw=raw, dim=dim, tau=sc["tau"], n_steps=sc["n_steps"],
                  seed=sc["seed"], types=types, starts=starts, demo=v["demonstrations"], model=model,
                  reproduction=rep, metrics=v["metrics"] or _table_defaults("metrics"),
                  robot=v["robot"] or _table_defaults("robot"), sweep=sweep, description=sc["description"])
        allpts = np.vstack([t.dense(200) for t in types])
        out._extent = float(np.linalg.norm(allpts.max(0) - allpts.min(0)))
        if out.metrics["switch_margin"] is None:
            out.metrics["switch_margin"] = 0.05 * out._extent
        if out.metrics["completion_tol"] is None:
            out.metrics["completion_tol"] = 0.1 * out._extent
        return out

    # -- trajectories --------------------------------------------------------
    @property
    def type_names(self) -> tuple[str, ...]:
        return tuple(t.name for t in self.types)

    @property
    def extent(self) -> float:
        """Diagonal of the bounding box of all noise-free paths (scenario units)."""
        return self._extent

    def type_index(self, name: str) -> int:
        return self.type_names.index(name)

    def expected(self, k: int, n_steps: int | None = None) -> np.ndarray:
        """Noise-free trajectory of type ``k`` at steps ``t = i * tau``: ``(n_steps, D)``.

        Past the demonstration length the trajectory rests at its goal.
        """
        n = self.n_steps if n_steps is None else n_steps
        u = np.arange(n) / (self.n_steps - 1)
        t = self.types[k]
        return t.at(t.timing(u))

    def sweep_starts(self) -> tuple[np.ndarray, np.ndarray]:
        """The ``[sweep]`` line of start points: the swept values ``(G,)`` and points ``(G, D)``."""
        if self.sweep is None:
            raise ScenarioError(f"{self.source}: no [sweep] table: add one to sweep start points")
        sw = self.sweep
        values = np.round(np.arange(sw["from"], sw["to"] + sw["step"] / 2, sw["step"]), 12)
        base = next(s.point for s in self.starts if s.name == sw["base"])
        pts = np.repeat(base[None], len(values), axis=0)
        pts[:, sw["axis"]] = values
        return values, pts

    def demonstrations(self, seed: int | None = None) -> Demonstrations:
        """Seeded synthetic demonstrations (ALGORITHM.md section 1).

        Velocities are ``np.gradient`` of the clean positions; noise is then added as the
        ``[demonstrations] noise`` model says: ``iid_xv`` N(0, variance) on every position
        and velocity sample, ``iid_x`` on positions with velocities by finite differences of
        the noisy positions, ``smooth`` a random low-frequency deformation of the same variance.
        """
        if isinstance(self.types[0], DemonstratedType):
            return self._recorded()
        rng = np.random.default_rng(self.seed if seed is None else seed)
        T, dt, var = self.n_steps, self.tau, self.demo["variance"]
        sd = math.sqrt(var)
        pos, vel, labels = [], [], []
        u = np.linspace(0.0, 1.0, T)
        for k in range(len(self.types)):
            clean = self.expected(k)
            clean_v = np.gradient(clean, dt, axis=0)
            for _ in range(self.demo["per_type"]):
                noise = self.demo["noise"]
                if noise == "iid_xv":
                    x = clean + rng.normal(0.0, sd, clean.shape)
                    v = clean_v + rng.normal(0.0, sd, clean.shape)
                elif noise == "iid_x":
                    x = clean + rng.normal(0.0, sd, clean.shape)
                    v = np.gradient(x, dt, axis=0)
                else:  # smooth: sum of M random harmonics with total variance `var` at every u
                    m = np.arange(1, self.demo["smooth_harmonics"] + 1)
                    a, b = (rng.normal(0.0, sd / math.sqrt(m.size), (m.size, self.dim)) for _ in range(2))
                    ph = np.pi * np.outer(u, m)  # (T, M)
                    x = clean + np.sin(ph) @ a + np.cos(ph) @ b
                    dph = np.pi * m / ((T - 1) * dt)
                    v = clean_v + (np.cos(ph) * dph) @ a - (np.sin(ph) * dph) @ b
                pos.append(x)
                vel.append(v)
                labels.append(k)
        return Demonstrations(pos, vel, np.asarray(labels), self.type_names, dt)


    def _recorded(self) -> Demonstrations:
        # velocities by the same Savitzky-Golay differentiator `fit` uses on positions alone
        from .learning import savgol_velocity

        pos, labels = [], []
        for k, t in enumerate(self.types):
            pos.extend(x.copy() for x in t.demos)
            labels.extend([k] * len(t.demos))
        vel = [savgol_velocity(x, self.tau, self.model["velocity_window"]) for x in pos]
        return Demonstrations(pos, vel, np.asarray(labels), self.type_names, self.tau)


def shipped_scenarios() -> list[Path]:
    """The scenario files shipped with the package (repository checkout or installed wheel)."""
    here = Path(__file__).resolve().parent
    for base in (here.parent / "scenarios", here / "scenarios"):
        if base.is_dir():
            return sorted(base.glob("*.toml"))
    return []


def find_scenario(name_or_path: str) -> Path:
    """Resolve ``v_shape``, ``v_shape.toml`` or a path to a scenario file.

    Looks at the path as given, then ``scenarios/`` in the working directory, then the
    scenarios shipped with the package.
    """
    p = Path(name_or_path)
    if p.suffix == ".toml" and (p.exists() or len(p.parts) > 1):
        if not p.exists():
            raise ScenarioError(f"{p}: scenario file not found")
        return p
    stem = p.name if p.suffix == ".toml" else p.name + ".toml"
    local = Path("scenarios") / stem
    if local.exists():
        return local
    for q in shipped_scenarios():
        if q.name == stem:
            return q
    available = [q.stem for q in shipped_scenarios()]
    raise ScenarioError(f"{name_or_path}: no such scenario (available: {', '.join(available) or 'none'})")
