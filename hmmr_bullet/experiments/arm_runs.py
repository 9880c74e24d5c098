"""Executing paths on an arm: the arm and the box its paths map into (:class:`RobotSetup`),
one :class:`Plan` per path, run in PyBullet into a :class:`Run` that keeps the executed motion
(joint angles and velocities, commanded and measured end-effector paths) and scores it
(docs/algorithm.md section 6), and the paper's Table 1 of a set of runs (:func:`table1`).

Plans are built by :func:`plans_of` and run by :func:`execute_plans`, for the ``sim`` command
(:mod:`hmmr_bullet.experiments.sim`), the table and the perturbation section alike.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..core import metrics
from ..core.rollout import Rollout
from ..errors import RobotError, ScenarioError
from ..processes import Pool
from ..robot import Arm, Camera, VideoRecorder, WorkspaceMap, describe
from ..robot.description import RobotDescription
from ..robot.execution import execute_closed
from ..robot.push import Push
from ..scenario import Scenario
from ..scenario.config import RobotConfig
from .reproduce import ReproduceResult

@dataclass(frozen=True)
class RobotSetup:
    """What a sim run executes on: the arm, the map into its workspace box, the time per
    path point, and the motor and camera settings."""

    robot: RobotDescription
    wmap: WorkspaceMap
    dt: float  # s per path point on the robot
    config: RobotConfig
    kinematic: bool

    @property
    def mode(self) -> str:
        """``"kinematic"`` or ``"physics"``."""
        return "kinematic" if self.kinematic else "physics"

    def open(self, gui: bool = False) -> Arm:
        """The arm in its own PyBullet client (close it, or use ``with``)."""
        r = self.config
        return Arm(self.robot, gui=gui, kinematic=self.kinematic, sim_rate=r.sim_rate,
                   ee_orientation=r.ee_orientation, position_gain=r.position_gain,
                   velocity_gain=r.velocity_gain, max_force=r.max_force)

    def camera(self) -> Camera:
        """The video camera: the scenario's target, or one that frames the arm and its box."""
        r = self.config
        given = {k: v for k, v in (("distance", r.camera_distance), ("yaw", r.camera_yaw), ("pitch", r.camera_pitch))
                 if v is not None}
        if r.camera_target is None:
            return Camera.framing(self.wmap.centre, **given)
        return Camera(tuple(r.camera_target), **given)


def robot_setup(config: RobotConfig, paths: list[np.ndarray], tau: float, *, robot: str | None = None,
                arm: str | None = None, kinematic: bool | None = None, source: str = "<scenario>") -> RobotSetup:
    """The setup for ``paths`` (scenario units) under ``config`` (a ``[robot]`` table).

    ``robot`` overrides ``config.model`` and ``arm`` its ``arm``; then the table's box and
    scale, written for its own arm, give way to the chosen arm's default box (scaled to fit),
    so that ``sim s_shape --robot panda`` stays inside the Panda's reach.
    """
    name, side = robot or config.model, arm or config.arm
    try:
        desc = describe(name, side)
    except RobotError as e:
        raise ScenarioError(f"{source}: [robot] model: {e}") from None
    own = desc.name == describe(config.model, config.arm).name  # the arm the table was written for
    centre = config.workspace_centre if own and config.workspace_centre is not None else desc.workspace_centre
    size = config.workspace_size if own and config.workspace_size is not None else desc.workspace_size
    wmap = WorkspaceMap.fit(paths, centre=centre, size=size, plane=config.plane,
                            scale=config.scale if own else None, source=source)
    return RobotSetup(desc, wmap, tau * config.time_scale, config,
                      config.kinematic if kinematic is None else bool(kinematic))


def scenario_setup(sc: Scenario, robot: str | None = None, kinematic: bool | None = None,
                   arm: str | None = None) -> RobotSetup:
    """:func:`robot_setup` for a scenario's noise-free paths and ``[robot]`` table."""
    return robot_setup(sc.robot, [t.dense(500) for t in sc.types], sc.tau, robot=robot, arm=arm, kinematic=kinematic,
                       source=sc.source)


def workspace_map(sc: Scenario) -> WorkspaceMap:
    """The scenario's map into its robot's workspace box."""
    return scenario_setup(sc).wmap


@dataclass(frozen=True)
class Plan:
    """One reproduction to execute: its path (scenario units, ``(T, D)``) and, where there is
    one, the expected trajectory it is scored against."""

    start: str
    method: str
    intended: str
    followed: str
    path: np.ndarray
    expected: np.ndarray | None = None
    bound_steps: int = 0  # steps of the reproduction stopped on the demonstrations' bound
    # closed loop: the fitted model and the policy's options; the arm then runs model.policy
    # around its measured end effector, one tick per path point, and ``path`` is what the
    # offline rollout predicted (the open-loop run)
    closed_loop: tuple | None = None
    control: str = "position"  # the motors: "position" or "impedance" (robot.execution)
    pushes: tuple[Push, ...] = ()  # forces on the end effector during the run

    @property
    def loop(self) -> str:
        """``"open"`` or ``"closed"``: the ``loop`` column of ``sim.csv``."""
        return "open" if self.closed_loop is None else "closed"


@dataclass
class Run:
    """One executed reproduction: times ``t`` (T,), joint angles ``q`` and velocities ``qd``
    (T, dof), the commanded and measured end-effector paths and the expected one (T, 3), m."""

    plan: Plan
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    commanded: np.ndarray
    achieved: np.ndarray
    expected: np.ndarray | None
    ik_failures: int
    outside_box: int
    wall_time_s: float

    @property
    def name(self) -> str:
        """``<method>__<start>``: the file name of this run's exports."""
        return f"{self.plan.method}__{self.plan.start}"

    def row(self) -> dict:
        """The ``sim.csv`` row (:data:`~hmmr_bullet.experiments.columns.SIM_COLUMNS`)."""
        p = self.plan
        err = None if self.expected is None else np.linalg.norm(self.achieved - self.expected, axis=1)
        return {"start": p.start, "method": p.method, "loop": p.loop, "control": p.control, "pushes": len(p.pushes),
                "intended": p.intended, "followed": p.followed,
                "rms_expected_m": None if err is None else metrics.rms(self.achieved, self.expected),
                "rms_expected_coord_m": None if err is None else metrics.rms_per_coordinate(self.achieved,
                                                                                            self.expected),
                "rms_commanded_m": metrics.rms(self.achieved, self.commanded),
                "max_error_m": None if err is None else float(err.max()),
                "ik_failures": self.ik_failures, "outside_box": self.outside_box, "bound_steps": p.bound_steps,
                "wall_time_s": self.wall_time_s}


def execute_plans(setup: RobotSetup, plans: list[Plan], *, gui: bool = False, video: str | None = None,
                  progress=None, title: str = "", workers: int = 1) -> list[Run]:
    """Execute every plan on the arm (each from the home pose: deterministic), in order.

    ``video``: a ``.gif``/``.mp4`` path; one clip per method is written beside it
    (``<stem>-<method><suffix>``), each run captioned with ``title``, method and start.
    ``progress``: called once per executed plan (a progress bar's ``update``).
    ``workers``: headless runs without video are shared among this many forked processes,
    each with its own PyBullet client. A plan starts from the home pose, so where it runs
    does not change a bit of its result (a test compares with ``workers=1``).
    """
    recorders: dict[str, VideoRecorder] = {}
    if video:
        methods = list(dict.fromkeys(pl.method for pl in plans))
        recorders = {m: VideoRecorder(clip, fps=10.0, camera=setup.camera())
                     for m, clip in zip(methods, video_paths(video, methods))}
    runs = []
    with setup.open(gui=gui) as arm:
        check_reach(arm, setup.wmap)
        if workers > 1 and len(plans) > 1 and not gui and not recorders:
            arm.close()  # no PyBullet client in the parent across the fork
            return _execute_forked(setup, plans, min(workers, len(plans)), progress)
        for plan in plans:
            recorder = recorders.get(plan.method)
            if recorder is not None:
                recorder.caption = f"{title} | {plan.method} | start {plan.start}".strip(" |")
            runs.append(execute_one(arm, setup, plan, recorder))
            if progress is not None:
                progress()
    for recorder in recorders.values():
        recorder.close()
    return runs


def execute_one(arm: Arm, setup: RobotSetup, plan: Plan, recorder: VideoRecorder | None = None) -> Run:
    """One plan from the home pose (open loop: the path; closed loop: the policy)."""
    commanded = setup.wmap.to_world(plan.path)
    expected = None if plan.expected is None else setup.wmap.to_world(plan.expected)
    arm.reset_home()
    t0 = time.perf_counter()
    if plan.closed_loop is None:
        ex = arm.execute(commanded, setup.dt, video=recorder, expected=expected, mode=plan.control,
                         pushes=plan.pushes)
    else:
        ex = execute_closed(arm, _policy_target(plan, setup.wmap), commanded[0], len(commanded), setup.dt,
                            video=recorder, expected=expected, mode=plan.control, pushes=plan.pushes)
        commanded = ex.commanded
    return Run(plan, np.arange(len(commanded)) * setup.dt, ex.q, ex.qd, commanded, ex.achieved, expected,
               ex.ik_failures, int(setup.wmap.outside(commanded).sum()), time.perf_counter() - t0)


def _policy_target(plan: Plan, wmap: WorkspaceMap) -> Callable[[np.ndarray], np.ndarray]:
    """The closed loop's controller in metres: the measured end effector mapped into the
    model's units, one policy step at the arm's tick, the position it moves to mapped back."""
    model, options = plan.closed_loop
    policy = model.policy(plan.method, **options).reset(plan.path[0])

    def target(measured: np.ndarray) -> np.ndarray:
        x_next, _ = policy.step(wmap.to_scenario(measured))
        return wmap.to_world(x_next)

    return target


_worker_arm: Arm | None = None  # each forked worker's own arm (one pool, one setup), opened once


def _worker_execute(setup: RobotSetup, plan: Plan) -> Run:
    global _worker_arm
    if _worker_arm is None:
        _worker_arm = setup.open()  # closed when the worker exits
    return execute_one(_worker_arm, setup, plan)


def _execute_forked(setup: RobotSetup, plans: list[Plan], workers: int, progress) -> list[Run]:
    """:func:`execute_plans` on ``workers`` forked processes, in plan order (fork: the parent's
    imports and compiled code are shared, so a worker is ready at once; spawn would import the
    package again in each)."""
    with Pool(workers, start="fork") as pool:
        return pool.map(partial(_worker_execute, setup), plans, progress=progress)


def video_paths(video: str, methods) -> list[Path]:
    """The clips :func:`execute_plans` writes for ``video``: one per method."""
    v = Path(video)
    return [v.with_name(f"{v.stem}-{m}{v.suffix}") for m in dict.fromkeys(methods)]


REACH_TOL = 1e-4  # m: an IK answer further than this from its target counts as out of reach
# m: a run further than this (RMS) from its commanded path did not follow it, the motors could
# not (too weak, too slow a physics rate); the arm tracks to microns, and a push moves a
# compliant arm a few millimetres
OFF_COMMAND_M = 0.02


def off_command(rows: list[dict], where: str = "") -> list[str]:
    """One note (or none) on the ``sim.csv`` rows whose arm was more than :data:`OFF_COMMAND_M`
    (RMS) off its commanded path: their numbers are the motors', not the methods'. ``where``
    starts the note (``"s_shape, seed 0: "``)."""
    off = [r for r in rows if r["rms_commanded_m"] > OFF_COMMAND_M]
    if not off:
        return []
    lo, hi = (f"{v * 1e3:.3g}" for v in (min(r["rms_commanded_m"] for r in off), max(r["rms_commanded_m"] for r in off)))
    size = f"{lo} mm" if lo == hi else f"{lo}-{hi} mm"
    runs = ", ".join(f"{r['method']} from {r['start']}" for r in off[:3]) + (", ..." if len(off) > 3 else "")
    why = ("pushes moved it" if all(r["pushes"] for r in off)
           else "raise [robot] sim_rate, max_force or the gains, or run --kinematic")
    return [f"{where}on {len(off)} of {len(rows)} runs ({runs}) the arm was {size} (RMS) off its commanded path: the "
            f"motors did not follow it ({why})"]


def check_reach(arm: Arm, wmap: WorkspaceMap) -> None:
    """A one-line :class:`RobotError` if the whole workspace box is out of the arm's reach
    (no IK answer within ``REACH_TOL`` at its centre or any corner, gripper down). A box that
    is partly out of reach is not an error: those targets are counted as IK failures."""
    corners = np.array([[sx, sy, sz] for sx in (-0.5, 0.5) for sy in (-0.5, 0.5) for sz in (-0.5, 0.5)])
    targets = np.vstack([wmap.centre, wmap.centre + corners * wmap.size])
    best = min(arm.ik(t, np.asarray(arm.robot.home))[1] for t in targets)
    arm.reset_home()
    if best >= REACH_TOL:
        c, z = wmap.centre, wmap.size
        raise RobotError(f"{arm.robot.title}: the workspace box centred at ({c[0]:g}, {c[1]:g}, {c[2]:g}) m, "
                         f"size {z[0]:g} x {z[1]:g} x {z[2]:g} m, is out of reach (closest IK answer "
                         f"{best * 1000:.0f} mm off, the end effector at orientation "
                         f"({', '.join(f'{q:.3g}' for q in arm.ee_orientation)})); give a box inside the arm's reach "
                         f"(see hmmr-bullet robots), or another [robot] ee_orientation")


def plans_of(rollouts: dict[str, Rollout], start_names: Sequence[str], targets=None) -> list[Plan]:
    """Every start x method of a reproduction, method by method: each start's path and, where
    ``targets`` gives one, what it is scored against. ``targets(n, method)`` returns the
    ``(intended, followed, expected)`` of start ``n`` (names of types, and the expected
    trajectory (T, D), None for a saved model's run, which has nothing to compare with)."""
    plans = []
    for method, roll in rollouts.items():
        for n, name in enumerate(start_names):
            intended, followed, expected = ("-", "-", None) if targets is None else targets(n, method)
            plans.append(Plan(name, method, intended, followed, roll.x[n], expected, int(roll.bound_steps[n])))
    return plans


def scenario_plans(res: ReproduceResult) -> list[Plan]:
    """Every start x method of a scenario run, each with the expected trajectory of the type
    it should produce (the intended one; from an unbiased start, the one it followed)."""
    sc = res.scenario
    by_key = {(row["start"], row["method"]): row for row in res.rows}

    def target(n: int, method: str):
        start = sc.starts[n]
        rep = by_key[(start.name, method)]
        k = sc.type_index(rep["intended"] if start.biased else rep["followed"])
        return rep["intended"], rep["followed"], sc.expected(k, res.rollouts[method].x.shape[1])

    return plans_of(res.rollouts, [s.name for s in sc.starts], target)


def execute_all(res: ReproduceResult, setup: RobotSetup, *, gui: bool = False, video: str | None = None,
                progress=None) -> list[Run]:
    """Execute every reproduction of ``res`` on the arm; one run per start x method."""
    return execute_plans(setup, scenario_plans(res), gui=gui, video=video, progress=progress)


def table1(rows: list[dict]) -> list[dict]:
    """The paper's Table 1 for one run, per method: the end-effector RMS from the unbiased
    start(s) in both norms (Euclidean and per coordinate), and from the biased ones apart
    (they begin off the path, which the paper's figure does not include)."""
    out = []
    for method in dict.fromkeys(r["method"] for r in rows):
        rs = [r for r in rows if r["method"] == method]
        unb = [r for r in rs if r["intended"] == "any"]
        biased = [r for r in rs if r["intended"] != "any"]

        def over(group, key, of=np.mean):  # the rows that have the value
            vals = [r[key] for r in group if r[key] is not None]
            return float(of(vals)) if vals else None

        out.append({"method": method, "n_unbiased": len(unb), "rms_unbiased_m": over(unb, "rms_expected_m"),
                    "rms_unbiased_coord_m": over(unb, "rms_expected_coord_m"),
                    "n_biased": len(biased), "rms_biased_m": over(biased, "rms_expected_m"),
                    "rms_commanded_m": over(rs, "rms_commanded_m"),
                    "max_error_m": over(rs, "max_error_m", max),
                    "ik_failures": int(sum(r["ik_failures"] for r in rs)),
                    "outside_box": int(sum(r["outside_box"] for r in rs))})
    return out
