"""A scenario file, loaded and validated: the single source of truth of an experiment.

A scenario (``scenarios/*.toml``) names the trajectory types (a noise-free path and a
timing profile each, or groups of recorded demonstrations), how demonstrations are made,
the model and reproduction settings, the start points with the type each should produce,
which experiments of the report apply, and the robot mapping. Every table becomes a frozen
dataclass (:mod:`hmmr_bullet.scenario.config`).
"""

from __future__ import annotations

import copy
import dataclasses
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..core.velocity import savgol_velocity
from ..data.synthetic import Demonstrations, synthesise
from ..core.params import PARAMS, check_rollout_options
from ..errors import DataError, HmmrError, RobotError, ScenarioError, shown
from ..filekind import home, other_kind
from ..limits import MAX_NESTING, MAX_SCENARIO_BYTES, MAX_SWEEP_POINTS
from .config import (SCHEMA, SWEEP_KEYS, SWEEP_TOL, DemonstrationConfig, ExperimentsConfig, ModelConfig,
                     ReproductionConfig, RobotConfig, ScoringConfig, SweepConfig, build, table_defaults)
from ..robot.push import Push
from .schema import validate
from .types import DemonstratedType, build_types

#: "came to rest": a final speed below this share of the expected trajectories' mean speed
REST_FRACTION = 0.2

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


_NESTING_RULE = f"tables and arrays nest at most {MAX_NESTING} levels"
# A dotted key (``a.b.c... = 1``) of more than MAX_NESTING parts, read before parsing: the
# parser's time grows with the square of a key's length, so a long one would hold it for hours.
# Looked for where a key can start (a line's start, after ``[``, ``{`` or ``,``), which also keeps
# the search linear in the file's size; a string holding such a run is refused too, harmlessly.
_KEY_PART = r"""(?:[A-Za-z0-9_-]+|"(?:[^"\\\n]|\\.)*"|'[^'\n]*')"""
_DEEP_KEY = re.compile(rf"(?:^|[\[{{,])[ \t]*(?:{_KEY_PART}[ \t]*\.[ \t]*){{{MAX_NESTING}}}{_KEY_PART}", re.M)


def _check_nesting(data: Any, source: str) -> None:
    """A one-line :class:`ScenarioError` if tables or arrays nest deeper than :data:`MAX_NESTING`.

    Dotted keys (``a.b.c... = 1``) and ``[a.b.c...]`` headers build nested tables without the
    parser recursing, so a file can hold tables far deeper than any recursive step after it
    (copying, validating) could walk; the walk here keeps its own stack.

    Parameters
    ----------
    data : object
        The parsed file (a dict of dicts, lists and values).
    source : str
        The file's name, for the message.

    Raises
    ------
    ScenarioError
        Naming the first keys of the too-deep path.
    """
    stack: list[tuple[Any, int, tuple[str, ...]]] = [(data, 0, ())]
    while stack:
        x, depth, keys = stack.pop()
        if isinstance(x, dict):
            children = [(v, (*keys, str(k))) for k, v in x.items()]
        elif isinstance(x, list):
            children = [(v, (*keys, f"#{i + 1}")) for i, v in enumerate(x)]
        else:
            continue
        if depth > MAX_NESTING:
            where = ".".join(keys[:4]) + (f"... ({len(keys)} keys deep)" if len(keys) > 4 else "")
            raise ScenarioError(f"{source}: {where or 'file'}: nested too deeply ({_NESTING_RULE})")
        stack.extend((v, depth + 1, k) for v, k in children)


_BOUNDARY_KEYS = ("boundary", "margin", "low_type", "high_type")


def _check_boundary(sweep: dict[str, Any], types: list[str], source: str) -> None:
    """A one-line :class:`ScenarioError` for a ``[sweep]`` boundary that cannot be scored:
    ``boundary``, ``margin``, ``low_type`` and ``high_type`` come together, the types are two
    of the scenario's, the boundary lies inside the line, and the counted starts (``window``,
    within the line) reach ``margin`` past it on both sides.

    Parameters
    ----------
    sweep : dict
        The validated ``[sweep]`` table (``from``/``to`` keys).
    types : list of str
        The scenario's type names.
    source : str
        The file's name, for the message.
    """
    where = f"{source}: [sweep]"
    given = [k for k in _BOUNDARY_KEYS if sweep[k] is not None]
    if not given:
        if sweep["window"] is not None:
            raise ScenarioError(f"{where} window: needs a boundary (boundary, margin, low_type and high_type)")
        return
    missing = [k for k in _BOUNDARY_KEYS if sweep[k] is None]
    if missing:
        raise ScenarioError(f"{where} {missing[0]}: needed with {given[0]} (give boundary, margin, low_type and "
                            "high_type together)")
    for key in ("low_type", "high_type"):
        if sweep[key] not in types:
            raise ScenarioError(f"{where} {key}: '{sweep[key]}' is not a type (types: {', '.join(types)})")
    if sweep["low_type"] == sweep["high_type"]:
        raise ScenarioError(f"{where} high_type: '{sweep['high_type']}' is low_type too; expected another type")
    b, lo, hi = sweep["boundary"], sweep["from"], sweep["to"]
    if not lo < b < hi:
        raise ScenarioError(f"{where} boundary: {b:g} is not inside the line from = {lo:g} to = {hi:g}")
    w = sweep["window"]
    if w is not None and not lo <= w[0] < w[1] <= hi:
        raise ScenarioError(f"{where} window: expected [a, b] with from = {lo:g} <= a < b <= to = {hi:g}, "
                            f"got [{w[0]:g}, {w[1]:g}]")
    a, z = (lo, hi) if w is None else w
    m = sweep["margin"]
    if not (a <= b - m + SWEEP_TOL and b + m - SWEEP_TOL <= z):  # as SweepConfig.sides counts
        raise ScenarioError(f"{where} margin: {m:g} leaves no counted start on one side of the boundary {b:g} "
                            f"(counted: {a:g} to {z:g})")


@dataclass(frozen=True)
class Start:
    """A start point and the type it should produce (``None``: unbiased, any type)."""

    name: str
    point: np.ndarray
    expect: str | None

    @property
    def biased(self) -> bool:
        """True if the start should produce one particular type."""
        return self.expect is not None


@dataclass(frozen=True)
class Scenario:
    """A validated scenario file. Use :meth:`load` (a name such as ``"v_shape"`` or a path).

    Attributes
    ----------
    name, source, description : str
        The ``[scenario]`` name, the file it came from, and its description.
    dim : int
        Spatial dimension D (2 or 3).
    tau : float
        Time step (s).
    n_steps : int
        Steps per demonstration T.
    seed : int
        Default seed of demonstrations and EM.
    types : list of TrajectoryType or DemonstratedType
    starts : list of Start
    demonstration : DemonstrationConfig or None
        ``None`` for recorded demonstrations (``[data]``).
    model, reproduction, scoring, robot, experiments, sweep
        The typed ``[model]``, ``[reproduction]``, ``[metrics]``, ``[robot]``,
        ``[experiments]`` and ``[sweep]`` tables (``sweep`` may be ``None``).
    pushes : tuple of Push
        The ``[[push]]`` tables: forces on the end effector during every run on the robot.
    extent : float
        Diagonal of the bounding box of all noise-free paths (scenario units).
    mean_speed : float
        Mean speed of the expected trajectories (units/s).
    raw : dict
        The file as parsed, for the results' provenance.
    """

    name: str
    source: str
    raw: dict[str, Any]
    dim: int
    tau: float
    n_steps: int
    seed: int
    types: list
    starts: list[Start]
    demonstration: DemonstrationConfig | None
    model: ModelConfig
    reproduction: ReproductionConfig
    scoring: ScoringConfig
    robot: RobotConfig
    experiments: ExperimentsConfig
    sweep: SweepConfig | None = None
    description: str = ""
    units: str = "units"
    extent: float = field(default=0.0, repr=False)
    mean_speed: float = field(default=0.0, repr=False)
    pushes: tuple[Push, ...] = ()

    # -- loading -------------------------------------------------------------
    @classmethod
    def load(cls, path: str | Path) -> "Scenario":
        """Read and validate a scenario file.

        Parameters
        ----------
        path : str or Path
            A path to a ``.toml`` file (a leading ``~`` is the home folder), or the name of a
            shipped scenario (``"v_shape"`` or ``"v_shape.toml"``; a bare name that is no file
            here is looked up as :func:`find_scenario` does, so ``Scenario.load(sc.source)``
            loads ``sc`` again).

        Raises
        ------
        ScenarioError
            One line naming the file and the key.
        """
        if not isinstance(path, (str, os.PathLike)):
            raise ScenarioError(f"Scenario.load: expected a path or a scenario's name, got {shown(path)}")
        if not str(path).strip():
            find_scenario(str(path))  # the one message for an empty name
        try:
            p = Path(home(path))
            if "\x00" in str(path):  # exists() says False for it, which would look the name up
                raise ValueError(path)
            if not p.exists():  # a shipped scenario's name (find_scenario says so of a missing path)
                p = find_scenario(str(path))
            kind = other_kind(p)
            if kind:  # a pipe or a device would be read forever
                raise ScenarioError(f"{p}: {kind}, not a scenario file")
            if p.is_file() and p.stat().st_size > MAX_SCENARIO_BYTES:
                raise ScenarioError(f"{p}: {p.stat().st_size:,} bytes; a scenario file has at most "
                                    f"{MAX_SCENARIO_BYTES:,}")
            text = p.read_text(encoding="utf-8-sig")  # -sig: Windows editors start the file with a BOM
        except ScenarioError:
            raise
        except FileNotFoundError:
            raise ScenarioError(f"{path}: scenario file not found") from None
        except UnicodeDecodeError as e:
            raise ScenarioError(f"{path}: not a UTF-8 text file (byte {e.start}); save it as UTF-8") from None
        except ValueError:  # a NUL byte or another character no path may hold
            raise ScenarioError(f"{path!r}: not a valid file name") from None
        except OSError as e:
            raise ScenarioError(f"{path}: cannot read scenario file ({e.strerror or type(e).__name__})") from None
        src = p.name
        deep = _DEEP_KEY.search(text)
        if deep:
            line = text.count("\n", 0, deep.start()) + 1
            raise ScenarioError(f"{src}: line {line}: a dotted key of more than {MAX_NESTING} parts: nested too "
                                f"deeply ({_NESTING_RULE})")
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise ScenarioError(f"{src}: not valid TOML ({e})") from None
        except RecursionError:  # arrays or inline tables thousands deep: the parser recurses
            raise ScenarioError(f"{src}: not valid TOML (nested too deeply: {_NESTING_RULE})") from None
        return cls.from_dict(data, source=src)

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "<dict>") -> "Scenario":
        """Validate a parsed scenario (same rules as :meth:`load`)."""
        _check_nesting(data, source)
        raw = copy.deepcopy(data)
        v = validate(data, SCHEMA, "", source)
        sc, dim = v["scenario"], v["scenario"]["dim"]
        types = build_types(v, sc, source)
        names = [t.name for t in types]
        if len(set(names)) != len(names):
            raise ScenarioError(f"{source}: [[types]] name: type names must be unique, got {names}")
        if "any" in names:
            raise ScenarioError(f"{source}: [[types]] name: 'any' is reserved for unbiased starts; rename the type")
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
        rep = v["reproduction"] or table_defaults("reproduction")
        if rep["n_steps"] is None:
            rep["n_steps"] = sc["n_steps"]
        try:  # what a rollout will check (each key's bounds are the schema's, from the same table)
            check_rollout_options(tau=sc["tau"], **rep)
        except HmmrError as e:  # the gains' stability also depends on [scenario] tau
            where = "[scenario] tau, [reproduction]" if str(e).startswith("unstable gains") else "[reproduction]"
            raise ScenarioError(f"{source}: {where} {e}") from None
        sweep = v["sweep"]
        if sweep is not None:
            if sweep["base"] not in [s.name for s in starts]:
                raise ScenarioError(f"{source}: [sweep] base: '{sweep['base']}' is not a start point name")
            if sweep["axis"] >= dim:
                raise ScenarioError(f"{source}: [sweep] axis: {sweep['axis']} is not below dim = {dim}")
            line = build(SweepConfig, sweep, SWEEP_KEYS)
            problem = line.problem()
            if problem:
                raise ScenarioError(f"{source}: [sweep] {problem}")
            n = line.n_points
            if n > MAX_SWEEP_POINTS:
                raise ScenarioError(f"{source}: [sweep] step: {n:.3g} start points on the line; at most "
                                    f"{MAX_SWEEP_POINTS:,}")
            _check_boundary(sweep, names, source)
            problem = line.sides_problem()
            if problem:
                raise ScenarioError(f"{source}: [sweep] {problem}")
        for i, t in enumerate(types):
            d = t.dense(200)
            if not np.linalg.norm(np.diff(d, axis=0), axis=1).sum() > 0:
                raise ScenarioError(f"{source}: [[types]] #{i + 1} ({t.name}) path: it has zero length")
        allpts = np.vstack([t.dense(200) for t in types])
        extent = float(np.linalg.norm(allpts.max(0) - allpts.min(0)))
        scoring = v["metrics"] or table_defaults("metrics")
        if scoring["switch_margin"] is None:
            scoring["switch_margin"] = 0.05 * extent
        if scoring["completion_tol"] is None:
            scoring["completion_tol"] = 0.1 * extent
        mean_speed = _mean_speed(types, sc["n_steps"], sc["tau"])
        if scoring["rest_speed"] is None and all(t.end in ("rest", "ramp") for t in types):
            scoring["rest_speed"] = REST_FRACTION * mean_speed
        if dim == 3 and "plane" in (raw.get("robot") or {}):  # read for 2-D paths only: refused, not ignored
            raise ScenarioError(f"{source}: [robot] plane: used only by 2-D scenarios (a 3-D path keeps its three "
                                f"axes), here dim = 3 (remove the key)")
        pushes = []
        for i, push in enumerate(v["push"] or []):
            try:
                pushes.append(Push(push["at"], tuple(push["force"]), push["duration"]))
            except RobotError as e:  # pragma: no cover - the schema's bounds are the Push's
                raise ScenarioError(f"{source}: [[push]] #{i + 1}: {e}") from None
        demo = v["demonstrations"]
        return cls(name=sc["name"], source=source, raw=raw, dim=dim, tau=sc["tau"], n_steps=sc["n_steps"],
                   seed=sc["seed"], types=types, starts=starts,
                   demonstration=None if demo is None else build(DemonstrationConfig, demo),
                   model=build(ModelConfig, model), reproduction=build(ReproductionConfig, rep),
                   scoring=build(ScoringConfig, scoring),
                   robot=build(RobotConfig, v["robot"] or table_defaults("robot")),
                   experiments=build(ExperimentsConfig, v["experiments"] or table_defaults("experiments")),
                   sweep=None if sweep is None else build(SweepConfig, sweep, SWEEP_KEYS),
                   description=sc["description"], units=sc["units"], extent=extent, mean_speed=mean_speed,
                   pushes=tuple(pushes))

    def replace(self, **changes) -> "Scenario":
        """A copy with some attributes changed, validated as a file is, e.g.
        ``sc.replace(model=dataclasses.replace(sc.model, n_states=8))`` (configs are frozen:
        ``dataclasses.replace`` them too).

        The changes are written into :attr:`raw`, which results files record, and the
        scenario is built again from it by :meth:`from_dict`: every rule of a file holds, and
        a result names the values that ran. ``[scenario]`` keys (``tau``, ``n_steps``, ...),
        the tables' configs, ``starts`` and ``pushes`` can change; the types are the file's.

        Raises
        ------
        ScenarioError
            One line, for a value a file could not hold or an attribute that cannot change.
        """
        raw = copy.deepcopy(self.raw)
        for key, value in changes.items():
            kind = _CONFIG_OF.get(key) or {"starts": Start, "pushes": Push}.get(key)
            items = [value] if key in _CONFIG_OF else value if key in ("starts", "pushes") else []
            if kind is not None and not (value is None and key in _CONFIG_OF) and not (
                    isinstance(items, (list, tuple)) and all(isinstance(v, kind) for v in items)):
                what = f"a {kind.__name__}" if key in _CONFIG_OF else f"a list of {kind.__name__}"
                raise ScenarioError(f"replace: {key}: expected {what}, got {shown(value)}")
            if key in _SCENARIO_KEYS:  # numpy's numbers as the file's
                raw.setdefault("scenario", {})[key] = value.item() if isinstance(value, np.generic) else value
            elif key in _TABLE_OF:
                table = _TABLE_OF[key]
                raw.pop(table, None)
                if value is not None:
                    raw[table] = _as_table(value, table)
            elif key == "starts":
                raw["starts"] = [{"name": s.name, "point": [float(v) for v in s.point], "expect": s.expect or "any"}
                                 for s in value]
            elif key == "pushes":
                raw.pop("push", None)
                if value:
                    raw["push"] = [{"at": p.at, "force": list(p.force), "duration": p.duration} for p in value]
            else:
                known = ", ".join([*_SCENARIO_KEYS, *_TABLE_OF, "starts", "pushes"])
                raise ScenarioError(f"replace: '{key}' cannot be changed (can: {known}); edit the scenario file")
        try:
            return Scenario.from_dict(raw, source=self.source)
        except ScenarioError as e:
            raise ScenarioError(f"replace: {e}") from None

    # -- trajectories --------------------------------------------------------
    @property
    def type_names(self) -> tuple[str, ...]:
        """The names of the types, in file order."""
        return tuple(t.name for t in self.types)

    def type_index(self, name: str) -> int:
        """The index of the type called ``name`` (a one-line :class:`ScenarioError` if none is)."""
        if name not in self.type_names:
            raise ScenarioError(f"{self.source}: no type {name!r} (types: {', '.join(self.type_names)})")
        return self.type_names.index(name)

    def expected(self, k: int, n_steps: int | None = None) -> np.ndarray:
        """Noise-free trajectory of type ``k`` at steps ``t = i * tau``: ``(n_steps, D)``.

        Past the demonstration length the trajectory rests at its goal. ``k`` is one of
        ``range(len(self.types))`` and ``n_steps`` one of a rollout's (one line otherwise).
        """
        if isinstance(k, (bool, np.bool_)) or not isinstance(k, (int, np.integer)) or not 0 <= k < len(self.types):
            raise ScenarioError(f"{self.source}: no type {shown(k)} (types 0-{len(self.types) - 1}: "
                                f"{', '.join(self.type_names)})")
        n = self.n_steps if n_steps is None else PARAMS["n_steps"].check(n_steps, f"{self.source}: n_steps", ScenarioError)
        u = np.arange(n) / (self.n_steps - 1)
        t = self.types[k]
        return t.at(t.timing(u))

    def sweep_starts(self) -> tuple[np.ndarray, np.ndarray]:
        """The ``[sweep]`` line of start points: the swept values ``(G,)`` and points ``(G, D)``."""
        if self.sweep is None:
            raise ScenarioError(f"{self.source}: no [sweep] table: add one to sweep start points")
        sw = self.sweep
        values = np.array(sw.values)
        base = next(s.point for s in self.starts if s.name == sw.base)
        pts = np.repeat(base[None], len(values), axis=0)
        pts[:, sw.axis] = values
        return values, pts

    def demonstrations(self, seed: int | None = None) -> Demonstrations:
        """Seeded demonstrations of every type (docs/algorithm.md section 1).

        Synthetic types: :func:`hmmr_bullet.data.synthetic.synthesise` from the expected
        trajectories with the ``[demonstrations]`` noise model. Recorded types (``[data]``):
        the recordings, with velocities by the Savitzky-Golay differentiator ``fit`` uses.

        Parameters
        ----------
        seed : int, optional
            Seed of the noise, in [0, 2^32 - 1] as a model's ``random_state`` (default: the
            scenario's ``seed``).
        """
        seed = PARAMS["random_state"].check(seed, "seed", error=DataError)
        if isinstance(self.types[0], DemonstratedType):
            return self._recorded()
        d = self.demonstration
        return synthesise([self.expected(k) for k in range(len(self.types))], self.type_names, self.tau,
                          per_type=d.per_type, noise=d.noise, variance=d.variance, harmonics=d.smooth_harmonics,
                          seed=self.seed if seed is None else seed)

    def _recorded(self) -> Demonstrations:
        # velocities by the same Savitzky-Golay differentiator `fit` uses on positions alone
        pos, labels = [], []
        for k, t in enumerate(self.types):
            pos.extend(x.copy() for x in t.demos)
            labels.extend([k] * len(t.demos))
        vel = [savgol_velocity(x, self.tau, self.model.velocity_window) for x in pos]
        return Demonstrations(pos, vel, np.asarray(labels), self.type_names, self.tau)


def _mean_speed(types, n_steps: int, tau: float) -> float:
    """Mean speed (units/s) of the types' expected trajectories: the scale of velocity
    jumps and of the rest check."""
    u = np.arange(n_steps) / (n_steps - 1)
    return float(np.mean([np.linalg.norm(np.gradient(t.at(t.timing(u)), tau, axis=0), axis=1).mean()
                          for t in types]))


def shipped_scenarios() -> list[Path]:
    """The scenario files shipped with the package (repository checkout or installed wheel)."""
    here = Path(__file__).resolve().parents[1]  # the package directory
    for base in (here.parent / "scenarios", here / "scenarios"):
        if base.is_dir():
            return sorted(base.glob("*.toml"))
    return []


# what Scenario.replace writes back into the file's tables: [scenario] keys, and each config
# attribute's table (its fields are the table's keys, the sweep's from/to aside)
_SCENARIO_KEYS = ("name", "description", "units", "dim", "tau", "n_steps", "seed")
_TABLE_OF = {"model": "model", "reproduction": "reproduction", "scoring": "metrics", "robot": "robot",
             "experiments": "experiments", "sweep": "sweep", "demonstration": "demonstrations"}
_CONFIG_OF = {"model": ModelConfig, "reproduction": ReproductionConfig, "scoring": ScoringConfig,
              "robot": RobotConfig, "experiments": ExperimentsConfig, "sweep": SweepConfig,
              "demonstration": DemonstrationConfig}


def _as_table(config, table: str) -> dict[str, Any]:
    """A config as the keys of its table: a value the table's default gives is left out (so
    no key the file's kind does not read is written), tuples become lists."""
    keys = SCHEMA[table].fields
    back = {f: k for k, f in SWEEP_KEYS.items()} if table == "sweep" else {}
    out = {}
    for f in dataclasses.fields(config):
        key, value = back.get(f.name, f.name), getattr(config, f.name)
        value = list(value) if isinstance(value, tuple) else value
        if value is not None and value != keys[key].default:
            out[key] = value
    return out


def _has_folder(name: str) -> bool:
    """Whether ``name`` is a path with a folder in it (``./v_shape`` is one: pathlib drops its ``./``)."""
    return any(sep and sep in str(name) for sep in (os.sep, os.altsep))


def shadowing(name: str) -> Path | None:
    """The ``scenarios/<name>.toml`` of the working folder that the bare ``name`` reads
    (:func:`find_scenario`), where a shipped scenario of that name is another file (so a
    command can say which it read), or None."""
    name = home(name)
    if not str(name).strip() or _has_folder(name) or Path(name).exists():
        return None
    try:
        found = find_scenario(name)
    except ScenarioError:
        return None
    shipped = next((q for q in shipped_scenarios() if q.name == found.name), None)
    if found.parent != Path("scenarios") or shipped is None or found.resolve() == shipped.resolve():
        return None
    return found


def shadowing_note(name: str) -> str | None:
    """The note a command prints for :func:`shadowing`, or None."""
    local = shadowing(name)
    return None if local is None else f"read {local} (in this folder), not the shipped {local.stem}"



def find_scenario(name_or_path: str) -> Path:
    """Resolve ``v_shape``, ``v_shape.toml`` or a path to a scenario file.

    Looks at the path as given, then ``scenarios/`` in the working directory, then the
    scenarios shipped with the package. Only a bare name is looked up: a path with a folder
    (``../v_shape``) that does not exist is not found, not read as the shipped scenario.
    """
    if not str(name_or_path).strip():
        raise ScenarioError("scenario: an empty name; give a scenario's name (hmmr-bullet list) or a .toml file")
    name_or_path = home(name_or_path)
    p = Path(name_or_path)
    if (p.suffix == ".toml" and p.exists()) or _has_folder(name_or_path):
        named = p if p.suffix == ".toml" or p.exists() else p.with_name(p.name + ".toml")  # dir/exp: dir/exp.toml
        if not named.exists():
            raise ScenarioError(f"{name_or_path}: scenario file not found")
        return named
    stem = p.name if p.suffix == ".toml" else p.name + ".toml"
    local = Path("scenarios") / stem
    if local.exists():
        return local
    for q in shipped_scenarios():
        if q.name == stem:
            return q
    available = [q.stem for q in shipped_scenarios()]
    raise ScenarioError(f"{name_or_path}: no such scenario (available: {', '.join(available) or 'none'})")
