"""Experiments that combine scenario, learning, rollout and metrics into result rows."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import metrics
from .activation import RULES
from .learning import TrajectoryModel, savgol_velocity
from .results import provenance, write_csv, write_json
from .rollout import Rollout, gmr_for
from .scenario import Demonstrations, Scenario

METHODS: tuple[str, ...] = tuple(RULES)

REPRODUCE_COLUMNS = ("start", "method", "intended", "followed", "switched", "n_switches", "decision_time",
                     "m1", "m2", "m3", "completion", "fallback_steps", "overcommit", "success")


def build_model(sc: Scenario, seed: int) -> TrajectoryModel:
    """An unfitted model with the scenario's ``[model]`` settings."""
    m = sc.model
    return TrajectoryModel(m["n_states"], n_iter=m["n_iter"], tol=m["tol"], covars_prior=m["covars_prior"],
                           prune_threshold=m["prune_threshold"], phase_weight=m["phase_weight"],
                           velocity_window=m["velocity_window"], random_state=seed)


def fit_scenario(sc: Scenario, seed: int | None = None) -> tuple[Demonstrations, TrajectoryModel]:
    """Synthesise the scenario's demonstrations with ``seed`` and fit a model on ``[x, xdot]``."""
    seed = sc.seed if seed is None else seed
    demos = sc.demonstrations(seed)
    model = build_model(sc, seed).fit(demos.positions, dt=demos.dt, velocities=demos.velocities,
                                      labels=demos.labels)
    return demos, model


def fit_acceleration_model(sc: Scenario, demos: Demonstrations, seed: int) -> TrajectoryModel:
    """The paper's second HMM (section 4.2), on ``[xdot, xddot]``: a model whose "positions"
    are the demonstrations' velocities and whose "velocities" are their accelerations,
    estimated with the Savitzky-Golay differentiator. Pass it to ``reproduce`` as
    ``acceleration_model``."""
    acc = [savgol_velocity(v, demos.dt, sc.model["velocity_window"]) for v in demos.velocities]
    return build_model(sc, seed).fit(demos.velocities, dt=demos.dt, velocities=acc, labels=demos.labels)


def rollout_options(sc: Scenario) -> dict:
    """Keyword arguments of :meth:`TrajectoryModel.reproduce` from ``[reproduction]``."""
    r = sc.reproduction
    return {k: r[k] for k in ("gain", "kp", "kp_min", "kp_max", "position_given", "bcf_gamma", "bcf_threshold")}


def reproduce(sc: Scenario, model: TrajectoryModel, method: str, starts: np.ndarray | None = None,
              **options) -> Rollout:
    """Roll out ``method`` from the scenario's start points (or ``starts``, (N, D));
    ``options`` go to :func:`~hmmr_bullet.rollout.rollout` (e.g. ``acceleration_model``)."""
    pts = np.array([s.point for s in sc.starts]) if starts is None else starts
    return model.reproduce(pts, method=method, n_steps=sc.reproduction["n_steps"], tau=sc.tau,
                           **rollout_options(sc), **options)


def mean_demo_speed(sc: Scenario) -> float:
    """Mean speed of the noise-free demonstrations (units/s): the scale of velocity jumps."""
    return float(np.mean([np.linalg.norm(np.gradient(sc.expected(k), sc.tau, axis=0), axis=1).mean()
                          for k in range(len(sc.types))]))


def evaluate(sc: Scenario, model: TrajectoryModel, roll: Rollout, demo_speed: float) -> list[dict]:
    """One row per start point of the scenario: M1-M3 and the mode metrics."""
    T = roll.x.shape[1]
    paths = [t.dense() for t in sc.types]
    expected = [sc.expected(k, T) for k in range(len(sc.types))]
    goals = [t.at(np.array([1.0]))[0] for t in sc.types]
    met = sc.metrics
    rows = []
    for n, start in enumerate(sc.starts):
        x, xd = roll.x[n], roll.xdot[n]
        dist = metrics.type_distances(x, paths)  # shared by the type and switch metrics
        followed = metrics.type_followed(x, paths, distances=dist)
        target = sc.type_index(start.expect) if start.biased else followed
        sw = metrics.n_switches(x, paths, met["switch_margin"], met["switch_min_run"], distances=dist)
        dt_ = (metrics.decision_time(roll.h[n], model.state_types_, met["decision_mass"])
               if model.state_types_ is not None else None)
        comp = metrics.completion(x, goals[target])
        ok = sw == 0 and comp <= met["completion_tol"] and (not start.biased or followed == target)
        rows.append({
            "start": start.name, "method": roll.method, "intended": start.expect or "any",
            "followed": sc.types[followed].name, "switched": sw > 0, "n_switches": sw,
            "decision_time": dt_, "m1": metrics.rms(x, expected[target]),
            "m2": metrics.dtw_rms(x, expected[target]), "m3": metrics.mean_jerk(x, roll.tau),
            "completion": comp, "fallback_steps": int(roll.fallback_steps[n]),
            "overcommit": metrics.overcommit(xd, demo_speed), "success": bool(ok),
        })
    return rows


@dataclass
class ReproduceResult:
    scenario: Scenario
    seed: int
    demos: Demonstrations
    model: TrajectoryModel
    rollouts: dict[str, Rollout]
    rows: list[dict]
    timings: dict[str, float] = field(default_factory=dict)


def run_reproduce(sc: Scenario, methods: tuple[str, ...] | list[str] = METHODS,
                  seed: int | None = None) -> ReproduceResult:
    """Fit on the scenario's demonstrations and reproduce from every start with each method."""
    seed = sc.seed if seed is None else seed
    demos, model = fit_scenario(sc, seed)
    timings = {"m4_fit_s": model.fit_report_.fit_time}  # EM and its initialisation only
    speed = mean_demo_speed(sc)
    rollouts, rows = {}, []
    gmr_for(model, sc.reproduction["kp_min"], sc.reproduction["kp_max"])  # precompute, untimed
    for method in methods:
        t0 = time.perf_counter()
        roll = reproduce(sc, model, method)
        elapsed = time.perf_counter() - t0
        # M5: one batched step over all start points, and per start point
        timings[f"m5_{method}_s_per_step"] = elapsed / roll.x.shape[1]
        timings[f"m5_{method}_s_per_start_step"] = elapsed / roll.x.shape[1] / roll.x.shape[0]
        rollouts[method] = roll
        rows.extend(evaluate(sc, model, roll, speed))
    return ReproduceResult(sc, seed, demos, model, rollouts, rows, timings)


SUMMARY_COLUMNS = ("start", "method", "intended", "n_seeds", "success_rate", "switch_rate", "followed",
                   "decision_median", "m1_mean", "m2_mean", "completion_mean", "fallback_steps")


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
        })
    return out


SWEEP_COLUMNS = ("seed", "method", "switch_at", "n_changes", "low_type", "high_type")


def switch_point(sc: Scenario, model: TrajectoryModel, method: str) -> tuple[dict, np.ndarray]:
    """Reproduce ``method`` from every start of the scenario's ``[sweep]`` line (one batch)
    and find where the produced type changes along it.

    Returns a row (``switch_at``: the midpoint between the last start of the low-end type
    and the first of another; ``n_changes``: every change along the line, 1 for a clean
    split) and the type index produced from each start, (G,).
    """
    values, pts = sc.sweep_starts()
    roll = reproduce(sc, model, method, starts=pts, record_h=False)
    types = metrics.types_followed(roll.x, [t.dense() for t in sc.types])
    change = np.flatnonzero(types[1:] != types[:-1])
    row = {"method": method,
           "switch_at": float((values[change[0]] + values[change[0] + 1]) / 2) if change.size else None,
           "n_changes": int(change.size), "low_type": sc.types[types[0]].name,
           "high_type": sc.types[types[-1]].name}
    return row, types


def sweep_switch_points(sc: Scenario, methods, seeds) -> list[dict]:
    """:func:`switch_point` for each seed (one fit, reused across methods) and method."""
    rows = []
    for seed in seeds:
        _, model = fit_scenario(sc, seed)
        rows.extend({"seed": seed, **switch_point(sc, model, m)[0]} for m in methods)
    return rows


def summarise_sweep(rows: list[dict], methods) -> list[dict]:
    """Per method: the switch point of each seed (``per_seed``, None: one type along the
    line) and their median and quartiles over the seeds that split the line."""
    out = []
    for m in methods:
        rs = [r for r in rows if r["method"] == m]
        at = [r["switch_at"] for r in rs if r["switch_at"] is not None]
        q = np.percentile(at, [25, 50, 75]) if at else [None] * 3
        out.append({"method": m, "per_seed": [r["switch_at"] for r in rs], "median": q[1], "q25": q[0],
                    "q75": q[2], "n_split": len(at), "n_seeds": len(rs),
                    "clean": sum(r["n_changes"] == 1 for r in rs)})
    return out


def header(sc: Scenario, methods, **extra) -> dict:
    """What every results JSON starts with: the scenario, methods, versions and git revision."""
    return {"scenario": sc.raw, "scenario_file": sc.source, "methods": list(methods), **extra, **provenance()}


def write_reproduce(res: ReproduceResult, out: Path) -> Path:
    """``reproduce.csv`` and ``reproduce.json`` of one run; returns the CSV path."""
    path = write_csv(out / "reproduce.csv", res.rows, REPRODUCE_COLUMNS)
    write_json(out / "reproduce.json", header(res.scenario, res.rollouts, seed=res.seed, rows=res.rows,
                                              fit=res.model.fit_report_.as_dict(), timings=res.timings))
    return path
