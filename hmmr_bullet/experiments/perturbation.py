"""Perturbation recovery: the learned skill on the impedance-controlled arm, pushed off its path.

For one scenario and training seed, each method runs from the scenario's unbiased start on
the compliant arm (``robot.execution``, impedance mode) and is pushed once, perpendicular to
its path towards the nearest other type (the push most likely to change the type it follows):
at three sizes (:data:`PUSH_SIZES`), at two times (:data:`PUSH_TIMES`: before the method's
decision and after it, from the decision time of its own offline reproduction). Closed loop,
the policy continues from wherever the arm is; open loop, the arm is pulled back to the
time-indexed path. Every run is scored by what it did (:func:`score`): the type followed and
whether the push changed it, success as the reproduction is scored, the time to come back
within tolerance of a path, the peak speed after the push and the extra path length.

Everything here is beyond the paper: the findings are stated as findings, with no verdict
against it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..core import metrics
from ..robot.push import Push
from ..scenario import Scenario
from .reproduce import ReproduceResult
from .stats import median_iqr, wilson
from .arm_runs import Plan, RobotSetup, Run, check_reach, execute_one
from .sim import closing

#: the pushes' sizes: the force that would hold the free arm's tool point this share of the
#: scenario's extent away from its target (force = stiffness x share x extent, in metres);
#: the displacement a push actually gives, over its short window, is measured (:func:`free_arm`)
PUSH_SIZES = {"small": 0.025, "medium": 0.05, "large": 0.1}
#: s, how long every push lasts (a shove, not a lean)
PUSH_DURATION = 0.3
#: when a run is pushed, relative to the method's decision (:func:`push_tick`)
PUSH_TIMES = ("before", "after")
#: the conditions also run open loop: the comparison of a policy with a time-indexed path at one
#: push (every closed-loop condition, but only this one open loop, to keep ``make table`` short)
OPEN_LOOP = (("medium", "after"),)
#: the motors of every run: a rigid arm would not show a push
CONTROL = "impedance"


@dataclass(frozen=True)
class Condition:
    """One pushed run's setting: push size, push time, and loop (``"closed"``/``"open"``)."""

    size: str
    time: str
    loop: str


def conditions() -> tuple[Condition, ...]:
    """Every condition a method runs under, closed loop first."""
    closed = [Condition(s, t, "closed") for s in PUSH_SIZES for t in PUSH_TIMES]
    return tuple(closed) + tuple(Condition(s, t, "open") for s, t in OPEN_LOOP)


def push_tick(decision: int | None, n_points: int, when: str, lasts: int = 0) -> int:
    """The control tick a push starts at.

    ``"before"``: half-way to the decision (``decision`` ticks; None: it never decides, the
    run's first quarter); at tick 1 for a method that decides at once (hmmr commits at t = 0:
    no push can come before its decision). ``"after"``: a quarter of the remaining run past
    the decision. Either way no later than the push of ``lasts`` ticks still ends within the
    run (tick ``n_points - 1`` is its end).
    """
    d = n_points // 4 if decision is None else int(decision)
    tick = max(1, d // 2) if when == "before" else d + max(1, (n_points - d) // 4)
    return max(1, min(n_points - 1 - lasts, tick))


def push_direction(path: np.ndarray, others: list[np.ndarray], tick: int) -> np.ndarray:
    """The unit push direction (3,) at ``tick`` of ``path`` (T, 3), m: perpendicular to the
    path's velocity there, towards the nearest of the other types' expected positions at that
    tick (``others``, each (T, 3)); where that gives no direction (the other type there, or
    ahead on the line of motion), the world axis most perpendicular to the motion."""
    v = path[min(tick + 1, len(path) - 1)] - path[max(tick - 1, 0)]
    speed = np.linalg.norm(v)
    v = v / speed if speed > 0 else np.zeros(3)
    towards = min((o[tick] - path[tick] for o in others), key=np.linalg.norm, default=np.zeros(3))
    perp = towards - (towards @ v) * v
    if np.linalg.norm(perp) <= 1e-9 * max(1.0, np.linalg.norm(towards)):
        axis = np.eye(3)[int(np.argmin(np.abs(v)))]
        perp = axis - (axis @ v) * v
    return perp / np.linalg.norm(perp)


@dataclass(frozen=True)
class PushedRun:
    """One method's run under one condition, as the figure draws it: the arm's path (T, 3), m,
    the offline reproduction it started from (T, 3), m, the push and its ticks."""

    method: str
    condition: Condition
    achieved: np.ndarray
    offline: np.ndarray
    push: Push
    ticks: tuple[int, int]  # first and last control tick the push acts on


@dataclass
class PerturbationResult:
    """One scenario and seed: a row per method and condition (``PERTURBATION_COLUMNS`` but the
    scenario and seed), the free arm's displacement and the force per push size (m, N), the
    arm's Cartesian stiffness (N/m), and the runs of the figure."""

    rows: list[dict]
    displacement: dict[str, float]
    forces: dict[str, float]
    stiffness: float
    runs: list[PushedRun] = dataclasses.field(default_factory=list)


def push_forces(sc: Scenario, setup: RobotSetup, stiffness: float) -> dict[str, float]:
    """N, the force of each push size on this scenario's workspace (:data:`PUSH_SIZES`)."""
    extent_m = sc.extent * setup.wmap.scale
    return {name: float(stiffness * share * extent_m) for name, share in PUSH_SIZES.items()}


def free_arm(arm, setup: RobotSetup, at: np.ndarray, direction: np.ndarray, forces: dict[str, float]) -> dict[str, float]:
    """m, how far each push moves the tool point of the arm held still at ``at`` (3,), m (its
    peak distance from ``at`` during and after the push): what the report states the pushes as."""
    n = int(np.ceil((1.0 + 2 * PUSH_DURATION) / setup.dt))
    hold = np.repeat(np.asarray(at, float)[None], n, axis=0)
    out = {}
    for name, f in forces.items():
        arm.reset_home()
        push = Push(at=setup.dt, force=tuple((f * direction).tolist()), duration=PUSH_DURATION)
        ex = arm.execute(hold, setup.dt, mode=CONTROL, pushes=(push,))
        out[name] = float(np.max(np.linalg.norm(ex.achieved - at, axis=1)))
    return out


def score(sc: Scenario, setup: RobotSetup, run: Run, offline_type: int, tick: int) -> dict:
    """What a pushed run did (the columns after the condition's in ``PERTURBATION_COLUMNS``)."""
    x = setup.wmap.to_scenario(run.achieved)  # scenario units, one row per control tick
    paths = [t.dense() for t in sc.types]
    met = sc.scoring
    dist = metrics.type_distances(x, paths)
    followed = metrics.type_followed(x, paths, distances=dist)
    changed = followed != offline_type or metrics.n_switches(
        x, paths, met.switch_margin, met.switch_min_run, distances=dist) > 0
    goal = sc.types[followed].at(np.array([1.0]))[0]
    speed = float(np.linalg.norm(x[-1] - x[-2]) / sc.tau) if len(x) > 1 else 0.0
    at_rest = met.rest_speed is None or speed <= met.rest_speed
    done = metrics.completion(x, goal) <= met.completion_tol
    # back within tolerance of a path for good (0: the push never took it out of tolerance)
    away = np.flatnonzero(dist[tick:].min(axis=1) > met.completion_tol)
    back = tick if away.size == 0 else tick + int(away[-1]) + 1
    step = np.linalg.norm(np.diff(run.achieved, axis=0), axis=1)
    ref_length = float(np.linalg.norm(np.diff(setup.wmap.to_world(run.plan.path), axis=0), axis=1).sum())
    return {"followed": sc.types[followed].name, "type_changed": bool(changed), "at_goal": bool(done and at_rest),
            "success": bool(not changed and done and at_rest),
            "recovery_s": None if back >= len(x) else float((back - tick) * setup.dt),
            # step[k] is the move from point k to k + 1; the push starts at point tick's time
            "peak_speed_mps": float(step[min(tick, step.size - 1):].max() / setup.dt) if step.size else 0.0,
            "extra_length_m": float(step.sum() - ref_length)}


def run_perturbation(res: ReproduceResult, setup: RobotSetup, methods, *, figure: bool = False) -> PerturbationResult:
    """Every method of ``res`` under every :func:`conditions` from the scenario's unbiased
    start, on one arm (each run from the home pose: deterministic).

    Parameters
    ----------
    res : ReproduceResult
        The scenario's fit and offline reproductions (one seed).
    setup : RobotSetup
        The scenario's robot.
    methods : sequence of str
    figure : bool
        Keep the runs of the conditions also run open loop, both loops, for the figure.
    """
    sc = res.scenario
    n = next(i for i, s in enumerate(sc.starts) if not s.biased)
    by_key = {(r["start"], r["method"]): r for r in res.rows}
    options = {"tau": sc.tau, **sc.reproduction.rollout_options()}
    rows, runs = [], []
    with setup.open() as arm:
        check_reach(arm, setup.wmap)
        stiffness = arm.impedance.stiffness
        forces = push_forces(sc, setup, stiffness)
        # held at the start, pushed along the task's first axis: the same for every method
        # list (the spring is one stiffness in every direction, so the axis hardly matters)
        start_w = setup.wmap.to_world(np.asarray(sc.starts[n].point, float))
        displacement = free_arm(arm, setup, start_w, np.eye(3)[setup.wmap.axes[0]], forces)
        push_ticks = int(np.ceil(PUSH_DURATION / setup.dt - 1e-9))  # the path steps a push lasts
        for method in methods:
            roll = res.rollouts[method]
            x = roll.x[n]
            T = len(x)
            rep = by_key[(sc.starts[n].name, method)]
            k = sc.type_index(rep["followed"])
            path_w = setup.wmap.to_world(x)
            others = [setup.wmap.to_world(sc.expected(j, T)) for j in range(len(sc.types)) if j != k]
            plan = Plan(sc.starts[n].name, method, rep["intended"], rep["followed"], x, sc.expected(k, T),
                        int(roll.bound_steps[n]), control=CONTROL)
            ticks = {w: push_tick(rep["decision_time"], T, w, push_ticks) for w in PUSH_TIMES}
            for cond in conditions():
                tick = ticks[cond.time]
                direction = push_direction(path_w, others, tick)
                push = Push(at=tick * setup.dt, force=tuple((forces[cond.size] * direction).tolist()),
                            duration=PUSH_DURATION)
                pl = dataclasses.replace(plan, pushes=(push,))
                if cond.loop == "closed":
                    pl = closing([pl], res.model, options)[0]
                run = execute_one(arm, setup, pl)
                rows.append({"method": method, "loop": cond.loop, "size": cond.size, "time": cond.time,
                             "force_n": forces[cond.size], "push_at_s": push.at,
                             "decision_s": None if rep["decision_time"] is None
                             else float(rep["decision_time"] * setup.dt),
                             "offline_type": rep["followed"], **score(sc, setup, run, k, tick)})
                if figure and (cond.size, cond.time) in OPEN_LOOP:
                    last = tick + push_ticks - 1
                    runs.append(PushedRun(method, cond, run.achieved, path_w, push, (tick, min(last, T - 1))))
    return PerturbationResult(rows, displacement, forces, stiffness, runs)


def summarise(rows: list[dict], scenario: str, methods) -> list[dict]:
    """Per method and condition of one scenario, over seeds: the share of runs that succeeded
    (with its Wilson interval), that changed type, that ended at rest on a goal of any type, and
    the medians of the recovery time (over the runs that recovered), peak speed and extra length."""
    out = []
    for m in methods:
        for c in conditions():
            rs = [r for r in rows if r["scenario"] == scenario and r["method"] == m and r["loop"] == c.loop
                  and r["size"] == c.size and r["time"] == c.time]
            if not rs:
                continue
            n, k = len(rs), sum(r["success"] for r in rs)
            rec = [r["recovery_s"] for r in rs if r["recovery_s"] is not None]
            out.append({"method": m, "loop": c.loop, "size": c.size, "time": c.time, "n_runs": n,
                        "success_rate": k / n, "success_ci": wilson(k, n),
                        "changed_rate": sum(r["type_changed"] for r in rs) / n,
                        "at_goal_rate": sum(r["at_goal"] for r in rs) / n,
                        "recovered": len(rec), "recovery_median_s": median_iqr(rec)[1],
                        "peak_speed_median_mps": median_iqr([r["peak_speed_mps"] for r in rs])[1],
                        "extra_length_median_m": median_iqr([r["extra_length_m"] for r in rs])[1],
                        "push_at_median_s": median_iqr([r["push_at_s"] for r in rs])[1],
                        "decision_median_s": median_iqr([r["decision_s"] for r in rs
                                                         if r["decision_s"] is not None])[1]})
    return out
