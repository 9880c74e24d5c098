"""Reproduction experiments: fit on a scenario's demonstrations, reproduce from every start
with each method and score every run (M1-M3 and the mode metrics), over one seed
(``reproduce``) or several (``compare``); and a saved model's reproductions from the user's
start points (``reproduce --model``, ``sim --model``)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from ..core import metrics
from ..core.activation import methods as registered_methods
from ..core.model import TrajectoryModel
from ..core.rollout import Rollout
from ..core.velocity import savgol_velocity
from ..data.files import load_demonstrations
from ..data.synthetic import Demonstrations
from ..errors import DataError, ModelError
from ..scenario import Scenario

#: a run that ends this many scenario extents from its goal is not a reproduction
FAR = 10.0


def build_model(sc: Scenario, seed: int) -> TrajectoryModel:
    """An unfitted model with the scenario's ``[model]`` settings."""
    return TrajectoryModel(**sc.model.estimator_params(), random_state=seed)


def fit_scenario(sc: Scenario, seed: int | None = None) -> tuple[Demonstrations, TrajectoryModel]:
    """Synthesise the scenario's demonstrations with ``seed`` and fit a model on ``[x, xdot]``.
    Data the file's settings make unusable (noise that carries a point past the bounds) is a
    one-line :class:`~hmmr_bullet.errors.DataError` naming the file."""
    seed = sc.seed if seed is None else seed
    try:
        demos = sc.demonstrations(seed)
        model = build_model(sc, seed).fit(demos.positions, dt=demos.dt, velocities=demos.velocities,
                                          labels=demos.labels)
    except (DataError, ModelError) as e:  # the file's settings made the data or the fit fail: name it
        raise type(e)(f"{sc.source}: {e}") from None
    return demos, model


def fit_acceleration_model(sc: Scenario, demos: Demonstrations, seed: int) -> TrajectoryModel:
    """The paper's second HMM (section 4.2), on ``[xdot, xddot]``: a model whose "positions"
    are the demonstrations' velocities and whose "velocities" are their accelerations,
    estimated with the Savitzky-Golay differentiator. Pass it to ``reproduce`` as
    ``acceleration_model``."""
    acc = [savgol_velocity(v, demos.dt, sc.model.velocity_window) for v in demos.velocities]
    return build_model(sc, seed).fit(demos.velocities, dt=demos.dt, velocities=acc, labels=demos.labels)


def scenario_rollout(sc: Scenario, model: TrajectoryModel, method: str, starts: np.ndarray | None = None,
              **options) -> Rollout:
    """Roll out ``method`` from the scenario's start points (or ``starts``, (N, D));
    ``options`` go to :func:`~hmmr_bullet.core.rollout.rollout` (e.g. ``acceleration_model``)."""
    pts = np.array([s.point for s in sc.starts]) if starts is None else starts
    return model.reproduce(pts, method=method, n_steps=sc.reproduction.n_steps, tau=sc.tau,
                           **sc.reproduction.rollout_options(), **options)


def evaluate(sc: Scenario, model: TrajectoryModel, roll: Rollout) -> list[dict]:
    """One row per start point of the scenario: M1-M3 and the mode metrics
    (:data:`~hmmr_bullet.experiments.columns.REPRODUCE_COLUMNS`).

    Success: the intended type (from an unbiased start, any one type), no switch, and the
    end within ``completion_tol`` of that type's goal; where the types end at rest, also a
    final speed of at most ``rest_speed``: the reproduction came to rest near the goal.
    """
    T = roll.x.shape[1]
    paths = [t.dense() for t in sc.types]
    expected = [sc.expected(k, T) for k in range(len(sc.types))]
    goals = [t.at(np.array([1.0]))[0] for t in sc.types]
    met = sc.scoring
    rows = []
    for n, start in enumerate(sc.starts):
        x, xd = roll.x[n], roll.xdot[n]
        dist = metrics.type_distances(x, paths)  # shared by the type and switch metrics
        followed = metrics.type_followed(x, paths, distances=dist)
        target = sc.type_index(start.expect) if start.biased else followed
        sw = metrics.n_switches(x, paths, met.switch_margin, met.switch_min_run, distances=dist)
        decided = (metrics.decision_time(roll.h[n], model.state_types_, met.decision_mass)
                   if model.state_types_ is not None else None)
        comp = metrics.completion(x, goals[target])
        speed = float(np.linalg.norm(xd[-1]))
        at_rest = met.rest_speed is None or speed <= met.rest_speed
        ok = sw == 0 and comp <= met.completion_tol and at_rest and (not start.biased or followed == target)
        rows.append({
            "start": start.name, "method": roll.method, "intended": start.expect or "any",
            "followed": sc.types[followed].name, "switched": sw > 0, "n_switches": sw,
            "decision_time": decided, "m1": metrics.rms(x, expected[target]),
            "m2": metrics.dtw_rms(x, expected[target]), "m3": metrics.mean_jerk(x, roll.tau),
            "completion": comp, "final_speed": speed, "fallback_steps": int(roll.fallback_steps[n]),
            "bound_steps": int(roll.bound_steps[n]), "overcommit": metrics.overcommit(xd, sc.mean_speed), "success": bool(ok),
        })
    return rows


@dataclass
class ReproduceResult:
    """One fit and its reproductions: ``rollouts`` per method, ``rows`` per start x method
    (columns :data:`hmmr_bullet.experiments.columns.REPRODUCE_COLUMNS`), ``timings`` M4/M5."""

    scenario: Scenario
    seed: int
    demos: Demonstrations
    model: TrajectoryModel
    rollouts: dict[str, Rollout]
    rows: list[dict]
    timings: dict[str, float] = field(default_factory=dict)


def run_reproduce(sc: Scenario, methods: tuple[str, ...] | list[str] | None = None,
                  seed: int | None = None) -> ReproduceResult:
    """Fit on the scenario's demonstrations and reproduce from every start with each method
    (default: every registered method)."""
    seed = sc.seed if seed is None else seed
    methods = registered_methods() if methods is None else methods
    demos, model = fit_scenario(sc, seed)
    timings = {"m4_fit_s": model.fit_report_.fit_time}  # EM and its initialisation only
    rollouts, rows = {}, []
    model.regression(sc.reproduction.kp_min, sc.reproduction.kp_max)  # precompute, untimed
    if methods:  # load the compiled loop from its disk cache first (once per process): M5 times rollouts only
        model.reproduce(sc.starts[0].point, method=methods[0], n_steps=1, tau=sc.tau,
                        **sc.reproduction.rollout_options())  # the scenario's gains: they are checked too
    for method in methods:
        t0 = time.perf_counter()
        roll = scenario_rollout(sc, model, method)
        elapsed = time.perf_counter() - t0
        # M5: one batched step over all start points, and per start point
        timings[f"m5_{method}_s_per_step"] = elapsed / roll.x.shape[1]
        timings[f"m5_{method}_s_per_start_step"] = elapsed / roll.x.shape[1] / roll.x.shape[0]
        rollouts[method] = roll
        rows.extend(evaluate(sc, model, roll))
    return ReproduceResult(sc, seed, demos, model, rollouts, rows, timings)


def summarise(rows: list[dict]) -> list[dict]:
    """Aggregate per (start, method) over seeds: rates, medians and means."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for r in rows:
        groups.setdefault((r["start"], r["method"]), []).append(r)
    out = []
    for (start, method), rs in groups.items():
        dec = [r["decision_time"] for r in rs if r["decision_time"] is not None]
        followed = [r["followed"] for r in rs]
        out.append({
            "start": start, "method": method, "intended": rs[0]["intended"], "n_seeds": len(rs),
            "success_rate": float(np.mean([r["success"] for r in rs])),
            "switch_rate": float(np.mean([r["switched"] for r in rs])),
            "followed": " ".join(f"{t}:{followed.count(t)}" for t in sorted(set(followed))),
            "decision_median": float(np.median(dec)) if dec else None,
            "m1_mean": float(np.mean([r["m1"] for r in rs])), "m2_mean": float(np.mean([r["m2"] for r in rs])),
            "completion_mean": float(np.mean([r["completion"] for r in rs])),
            "fallback_steps": int(sum(r["fallback_steps"] for r in rs)),
            "bound_steps": int(sum(r["bound_steps"] for r in rs)),
        })
    return out


def far_runs(rows: list[dict], sc: Scenario) -> list[dict]:
    """The runs that ended more than :data:`FAR` times the scenario's size from the goal (a
    start far from the data): their numbers are finite but say nothing about the method."""
    return [r for r in rows if r["completion"] > FAR * sc.extent]


@dataclass(frozen=True)
class CompareResult:
    """Reproductions over several seeds (``compare``): every seed's ``rows``
    (:data:`~hmmr_bullet.experiments.columns.COMPARE_COLUMNS`), their ``summary`` per start
    and method (:func:`summarise`) and every seed's fit report (``fits``)."""

    scenario: Scenario
    methods: tuple[str, ...]
    seeds: tuple[int, ...]
    rows: list[dict]
    summary: list[dict]
    fits: list[dict]


def run_compare(sc: Scenario, methods: Sequence[str], seeds: Sequence[int],
                progress: Callable[[], object] | None = None) -> CompareResult:
    """:func:`run_reproduce` for each seed (demonstrations and EM re-drawn per seed), and the
    summary over seeds. ``progress``: called once per seed."""
    rows, fits = [], []
    for seed in seeds:
        res = run_reproduce(sc, methods, seed=seed)
        rows.extend({**r, "seed": seed} for r in res.rows)
        fits.append({"seed": seed, **res.model.fit_report_.as_dict()})
        if progress is not None:
            progress()
    return CompareResult(sc, tuple(methods), tuple(seeds), rows, summarise(rows), fits)


@dataclass(frozen=True)
class ModelRequest:
    """A saved model's reproductions (``--model``).

    Attributes
    ----------
    path : str
        The model file (from ``hmmr-bullet fit``).
    starts : tuple of tuple of float
        The start points, each with the model's number of coordinates.
    n_steps : int, optional
        Steps per reproduction (default: the median demonstration length).
    demos : str, optional
        Demonstrations to show with the reproductions (the files the model was fitted on).
    """

    path: str
    starts: tuple[tuple[float, ...], ...]
    n_steps: int | None = None
    demos: str | None = None


@dataclass(frozen=True)
class ModelResult:
    """A saved model's reproductions: ``starts`` (N, D) and per method a rollout from all of
    them; ``demos``: the demonstrations asked for, if any."""

    request: ModelRequest
    model: TrajectoryModel
    starts: np.ndarray
    rollouts: dict[str, Rollout]
    demos: Demonstrations | None = None

    @property
    def start_names(self) -> list[str]:
        """``start0``, ``start1``, ...: the names of the start points in result files."""
        return [f"start{n}" for n in range(len(self.starts))]

    @property
    def columns(self) -> list[str] | None:
        """The position columns of the files the model was fitted on (None: not recorded)."""
        return list(getattr(self.model, "columns_", None) or []) or None

    def produced(self, method: str, n: int = 0) -> str | None:
        """The type ``method``'s run from start ``n`` produced: the one holding most of the GMR
        weights along it (None for a model without types)."""
        return _produced(self.model, self.rollouts[method], n)

    def summary(self) -> list[dict]:
        """Per method, the run from the first start: the type holding most of the GMR weights
        along it (None for a model without types), its last point and how many standard
        deviations that is from the nearest state (``off_states``), steps, fallback steps and
        steps stopped on the bound."""
        finals = np.array([roll.x[0, -1] for roll in self.rollouts.values()])
        off = self.model.state_distance(finals)
        out = []
        for (method, roll), final, sigma in zip(self.rollouts.items(), finals, off):
            out.append({"method": method, "type": self.produced(method), "final": final, "off_states": float(sigma),
                        "steps": roll.x.shape[1], "fallback_steps": int(roll.fallback_steps[0]),
                        "bound_steps": int(roll.bound_steps[0])})
        return out


def _produced(model, roll: Rollout, n: int) -> str | None:
    """The type holding most of the GMR weights along start ``n``'s run (None: a model
    without types, or a run that kept no weights)."""
    if model.state_types_ is None or roll.h is None:
        return None
    k = int((roll.h[n] @ model.state_types_).mean(axis=0).argmax())
    types = getattr(model, "type_names_", None)
    return types[k] if types is not None else f"type {k}"


def run_model(request: ModelRequest, methods: Sequence[str], record_h: bool = True) -> ModelResult:
    """Load the saved model and reproduce from every start with each method (each once, in
    the order given); a start with the wrong number of coordinates is a one-line
    :class:`DataError`. ``record_h=False``: keep no activations (nothing reads them)."""
    model = TrajectoryModel.load(request.path)
    D = model.n_dim_
    for st in request.starts:
        if len(st) != D:
            raise DataError(f"--start {' '.join(f'{v:g}' for v in st)}: {len(st)} coordinates, "
                            f"but {request.path} is a {D}-D model")
    starts = np.array(request.starts, dtype=float).reshape(-1, D)
    rollouts = {m: model.reproduce(starts, method=m, n_steps=request.n_steps, record_h=record_h)
                for m in dict.fromkeys(methods)}
    demos = None
    if request.demos is not None:
        columns = getattr(model, "columns_", None)
        demos = load_demonstrations(request.demos, dt=model.dt_, columns=",".join(columns) if columns else None)
        if demos.positions[0].shape[1] != D:
            raise DataError(f"--demos {request.demos}: {demos.positions[0].shape[1]}-D demonstrations, but "
                            f"{request.path} is a {D}-D model")
    return ModelResult(request, model, starts, rollouts, demos)
