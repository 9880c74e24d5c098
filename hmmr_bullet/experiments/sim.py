"""Executing reproductions on an arm: map to the workspace, run in PyBullet, keep the executed
motion (joint angles and velocities, commanded and measured end-effector paths) and score it
(docs/algorithm.md section 6).

A :class:`SimRequest` is planned (:func:`plan_sim`: the reproductions, the arm and its box,
one :class:`Plan` per start x method), then executed (:func:`execute_sim`) into a
:class:`SimResult`. A scenario run executes every start x method of a
:class:`ReproduceResult`; a model run (``sim --model``) executes a saved model's
reproductions from the user's start points, with no expected trajectory to compare with.
Both build their plans with :func:`plans_of` and run them with :func:`execute_plans`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..core import metrics
from ..core.rollout import Rollout
from ..errors import RobotError, ScenarioError
from ..limits import MAX_SIM_RATE, MAX_TIME_SCALE
from ..processes import Pool
from ..robot import Arm, Camera, VideoRecorder, WorkspaceMap, describe
from ..robot.description import CONTROL_MODES, RobotDescription, check_side
from ..robot.execution import execute_closed
from ..robot.push import Push, check_pushes, run_seconds
from ..scenario import Scenario
from ..scenario.config import RobotConfig, build, table_defaults
from .reproduce import ModelRequest, ReproduceResult, run_model, run_reproduce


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
        if r.camera_target is None:
            return Camera.framing(self.wmap.centre)
        return Camera(tuple(r.camera_target), r.camera_distance, r.camera_yaw, r.camera_pitch)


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
        v = Path(video)
        recorders = {m: VideoRecorder(v.with_name(f"{v.stem}-{m}{v.suffix}"), fps=10.0, camera=setup.camera())
                     for m in dict.fromkeys(pl.method for pl in plans)}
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
                         f"{best * 1000:.0f} mm off); give a box inside the arm's reach (see hmmr-bullet robots)")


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


# ------------------------------------------------------------------ sim: request, plan, result
@dataclass(frozen=True)
class SimRequest:
    """What ``hmmr-bullet sim`` runs: a scenario's fit and reproductions, or a saved model's
    (give one of ``scenario`` and ``model``; ``model`` wins), executed on a simulated arm.

    Attributes
    ----------
    methods : tuple of str
        The methods, each run once, in this order.
    scenario : Scenario, optional
        A scenario run: fit with ``seed`` (default: the scenario's), reproduce from its starts.
    model : ModelRequest, optional
        A model run: the saved model's reproductions from its start points.
    seed : int, optional
    robot : str, optional
        The arm (default: the ``[robot]`` table's; a model run: the defaults').
    arm : {"left", "right"}, optional
        Baxter's side (default: the ``[robot]`` table's; a model run: the side it was recorded
        on, else left). A model recorded on the other side runs as on another arm.
    workspace_centre, workspace_size : tuple of float, optional
        The box (m, robot base frame) the paths map into (default: the table's, or the arm's).
    scale : float, optional
        Metres per scenario unit (default: fill 80 % of the box; a model recorded on an arm: 1).
    time_scale : float, optional
        Seconds on the robot per second of the paths (default: the table's ``time_scale``; a
        model recorded on an arm: 1, real time).
    plane : str, optional
        The box's plane a 2-D path is drawn on.
    kinematic : bool
        Reset the joints to the IK answer instead of simulating physics (False: the table's choice).
    gui : bool
        Open the PyBullet window.
    video : str, optional
        Record one clip per method beside this path (``.gif``/``.mp4``).
    workers : int
        Processes sharing the headless runs.
    closed_loop : bool
        Run the learned policy around the arm's measured end effector (False: the table's
        ``loop``).
    control : {"position", "impedance"}, optional
        The motors (default: the table's ``control``, else impedance for closed-loop and
        pushed runs, position control otherwise).
    pushes : tuple of Push, optional
        Forces on the end effector during every run (default: the scenario's ``[[push]]``;
        none for a model run).
    """

    methods: tuple[str, ...]
    scenario: Scenario | None = None
    model: ModelRequest | None = None
    seed: int | None = None
    robot: str | None = None
    arm: str | None = None
    workspace_centre: tuple[float, float, float] | None = None
    workspace_size: tuple[float, float, float] | None = None
    scale: float | None = None
    time_scale: float | None = None
    plane: str | None = None
    kinematic: bool = False
    gui: bool = False
    video: str | None = None
    workers: int = 1
    closed_loop: bool = False
    control: str | None = None
    pushes: tuple[Push, ...] | None = None

    def __post_init__(self):
        object.__setattr__(self, "methods", tuple(dict.fromkeys(self.methods)))
        if self.model is None and self.scenario is not None:  # a model run's robot is in its file
            check_side(self.robot or self.scenario.robot.model, self.arm)

    @property
    def name(self) -> str | None:
        """A scenario run's name (its default folder), known before the fit: the scenario's,
        with the arm's when it is not the scenario's own (``s_shape-panda``). None for a model
        run, whose arm its file names (:attr:`SimPlan.name`)."""
        if self.model is not None or self.scenario is None:
            return None
        sc, table = self.scenario, self.scenario.robot
        robot = describe(self.robot or table.model, self.arm or table.arm).name
        return sc.name if robot == describe(table.model, table.arm).name else f"{sc.name}-{robot}"

    def robot_config(self, base: RobotConfig) -> RobotConfig:
        """``base`` (a ``[robot]`` table) with this request's box, scale, time scale and plane on
        top (and its robot and arm, for a model run: a scenario run passes them to :func:`robot_setup`)."""
        changes = {k: v for k, v in (("workspace_centre", self.workspace_centre),
                                     ("workspace_size", self.workspace_size), ("scale", self.scale),
                                     ("time_scale", self.time_scale), ("plane", self.plane)) if v is not None}
        if self.robot is not None and self.scenario is None:
            changes["model"] = self.robot
        if self.arm is not None and self.scenario is None:
            changes["arm"] = self.arm
        for key in ("workspace_centre", "workspace_size"):
            if key in changes:
                changes[key] = tuple(changes[key])
        return dataclasses.replace(base, **changes)


@dataclass(frozen=True)
class SimPlan:
    """A sim run before the arm moves: the ``setup`` (arm and box), one :class:`Plan` per
    start x method, and for a scenario run the ``reproduction`` they come from."""

    request: SimRequest
    title: str  # the scenario's name, or the model file's
    setup: RobotSetup
    plans: list[Plan]
    reproduction: ReproduceResult | None = None
    started: float = field(default_factory=time.perf_counter, compare=False)  # when planning began
    # a model run's plans' last points: standard deviations from the nearest HMM state
    # (TrajectoryModel.state_distance), in the order of ``plans``
    off_states: tuple[float, ...] = ()
    notes: tuple[str, ...] = ()  # what the plan chose that the request did not say (a note each)

    @property
    def name(self) -> str:
        """The run's name (its default folder): :attr:`SimRequest.name`, or ``model-<arm>``."""
        return f"model-{self.setup.robot.name}" if self.reproduction is None else self.request.name

    @property
    def seed(self) -> int | None:
        """The fit's seed (None for a model run)."""
        return None if self.reproduction is None else self.reproduction.seed


@dataclass(frozen=True)
class SimResult:
    """An executed sim run: its ``runs``, their ``sim.csv`` ``rows``
    (:data:`~hmmr_bullet.experiments.columns.SIM_COLUMNS`), Table 1 per method (``summary``,
    :func:`table1`) and the seconds from planning to the last run (``wall_time_s``)."""

    plan: SimPlan
    runs: list[Run]
    rows: list[dict]
    summary: list[dict]
    wall_time_s: float

    @property
    def videos(self) -> list[Path]:
        """The clips written (one per method; none without ``video``)."""
        video = self.plan.request.video
        return video_paths(video, (r.plan.method for r in self.runs)) if video else []


def plan_sim(request: SimRequest) -> SimPlan:
    """Reproduce (fit on the scenario, or roll the saved model out), map the paths into the
    arm's workspace box and make one plan per start x method."""
    started = time.perf_counter()
    kinematic = True if request.kinematic else None
    if request.model is not None:
        run = run_model(request.model, request.methods)  # the weights say which type each run produced
        model = run.model
        _check_plane(request, model.n_dim_, Path(request.model.path).name)
        config = request.robot_config(build(RobotConfig, table_defaults("robot")))
        # the box holds the model's own data (the state centres, the demonstrations' box), not the
        # start points: a run from one start is the same whatever other starts go with it
        pts = [model.means_[:, :model.n_dim_]]
        if getattr(model, "bounds_", None) is not None:
            pts.append(model.bounds_)
        robot = getattr(model, "robot_", None)
        if robot is not None or getattr(model, "units_", None) == "m":
            config = recorded_on(config, robot, np.vstack(pts), request, getattr(model, "arm_", None))
        check_side(config.model, request.arm)
        setup = robot_setup(config, pts, model.dt_, kinematic=kinematic, source=str(request.model.path))
        notes = ()
        if not setup.kinematic and setup.dt * config.sim_rate < 1 - 1e-9:
            # a fast recording (1 kHz, or 500 Hz at its own speed): one physics step per point,
            # so the arm keeps to the run's time stamps, rather than a refusal no flag could mend
            rate = float(min(MAX_SIM_RATE, math.ceil(1 / setup.dt - 1e-9)))
            notes = (f"physics at {rate:g} Hz, not {config.sim_rate:g} Hz: one step per path point of "
                     f"{setup.dt * 1e3:.3g} ms",)
            config = dataclasses.replace(config, sim_rate=rate)
            setup = dataclasses.replace(setup, config=config)
        plans = plans_of(run.rollouts, run.start_names, lambda n, m: ("-", run.produced(m, n) or "-", None))
        if request.closed_loop or config.loop == "closed":
            plans = closing(plans, model, {"tau": model.dt_})
        plans = motors(plans, request, setup, ())
        off = model.state_distance(np.array([pl.path[-1] for pl in plans]))
        return SimPlan(request, Path(request.model.path).name, setup, plans, started=started,
                       off_states=tuple(float(d) for d in off), notes=notes)
    sc = request.scenario
    _check_plane(request, sc.dim, sc.source)
    setup = robot_setup(request.robot_config(sc.robot), [t.dense(500) for t in sc.types], sc.tau,
                        robot=request.robot, arm=request.arm, kinematic=kinematic, source=sc.source)
    # the runs' length is known before the fit: a push outside them is refused at once
    check_motors(request, setup, sc.pushes, sc.reproduction.n_steps)
    res = run_reproduce(sc, request.methods, seed=request.seed)
    plans = scenario_plans(res)
    if request.closed_loop or sc.robot.loop == "closed":
        plans = closing(plans, res.model, {"tau": sc.tau, **sc.reproduction.rollout_options()})
    plans = motors(plans, request, setup, sc.pushes)
    return SimPlan(request, sc.name, setup, plans, res, started=started)


def check_motors(request: SimRequest, setup: RobotSetup, pushes: tuple[Push, ...], n_points: int) -> tuple[Push, ...]:
    """The pushes of every run (``request.pushes``, else the scenario's ``pushes``), checked
    for runs of ``n_points`` path points; a one-line :class:`RobotError` for a path step shorter
    than a physics step, a push outside a run, pushes on a kinematic arm, or an unknown
    ``request.control``."""
    if request.control is not None and request.control not in CONTROL_MODES:
        raise RobotError(f"control: expected one of {', '.join(CONTROL_MODES)}, got {request.control!r}")
    rate, scale = setup.config.sim_rate, setup.config.time_scale
    if not setup.kinematic and setup.dt * rate < 1 - 1e-9:  # a point gets at least one physics step
        least = math.ceil(1e3 * scale / (setup.dt * rate)) / 1e3
        fix = (f"give --time-scale {least:g} or more, or a higher [robot] sim_rate" if least <= MAX_TIME_SCALE
               else f"give a [robot] sim_rate of {math.ceil(1 / setup.dt):g} Hz or more")
        raise RobotError(f"a path step of {setup.dt * 1e3:.3g} ms (time scale {scale:g}) is shorter than a "
                         f"physics step of {1e3 / rate:.3g} ms, so the run would last longer than its time stamps: "
                         f"{fix}")
    pushes = tuple(pushes if request.pushes is None else request.pushes)
    if pushes and setup.kinematic:
        raise RobotError("pushes need physics: drop --kinematic (or set [robot] kinematic = false)")
    return check_pushes(pushes, run_seconds(n_points, setup.dt), setup.config.sim_rate)


def motors(plans: list[Plan], request: SimRequest, setup: RobotSetup, pushes: tuple[Push, ...]) -> list[Plan]:
    """The plans with their motors' mode and pushes (:class:`SimRequest`'s ``control`` and
    ``pushes``): the request's, else the ``[robot]`` table's, else impedance for closed-loop
    and pushed runs (a rigid arm would not show a push) and position control otherwise."""
    out = []
    for pl in plans:
        pl_pushes = check_motors(request, setup, pushes, len(pl.path))
        control = request.control or setup.config.control or (
            "impedance" if pl.closed_loop is not None or pl_pushes else "position")
        out.append(dataclasses.replace(pl, control=control, pushes=pl_pushes))
    return out


def _check_plane(request: SimRequest, dim: int, name: str) -> None:
    """``--plane`` places a 2-D path in the box (a 1-D one along its first axis): for a 3-D
    one it would do nothing."""
    if request.plane is not None and dim == 3:
        raise ScenarioError(f"--plane {request.plane} places a 1-D or 2-D model in the arm's box; {name} is 3-D")


def recorded_on(config: RobotConfig, robot: str | None, points: np.ndarray, request: SimRequest,
                arm: str | None = None) -> RobotConfig:
    """The ``[robot]`` table of a model learned from an arm's own recordings (``points``: its
    data, metres in that arm's base frame; seconds). Its units are kept: scale 1 and real time
    (``time_scale`` 1) unless the request gives them. On its own arm (``robot``, when the
    request names no other) it runs where it was recorded, centred on the points' own centre
    (at scale 1 the identity map; a ``--scale`` shrinks or grows it in place) unless the request
    gives a box centre; on another arm, or when the arm is not known (``robot`` None: an arm of
    the user's own URDF, or poses), centred in the box of the arm it runs on. ``arm``: the
    side of Baxter it was recorded on, where it then runs (the other side, by the request's
    ``arm``, is another arm)."""
    changes = {"scale": 1.0 if request.scale is None else request.scale,
               "time_scale": 1.0 if request.time_scale is None else request.time_scale}
    if robot == "baxter" and arm is None:  # a model saved before the side was kept: fit reads the left
        arm = "left"
    own = robot is not None and request.robot in (None, robot) and (arm is None or request.arm in (None, arm))
    if own:
        changes["model"] = robot
        if arm is not None:
            changes["arm"] = arm
    if own and request.workspace_centre is None and points.shape[1] == 3:
        lo, hi = points.min(0), points.max(0)
        changes["workspace_centre"] = tuple(((lo + hi) / 2).tolist())
        if request.workspace_size is None:
            changes["workspace_size"] = tuple((np.maximum(hi - lo, 0.01) * 1.5).tolist())
    return dataclasses.replace(config, **changes)


def closing(plans: list[Plan], model, options: dict) -> list[Plan]:
    """The plans run closed loop: each arm runs ``model.policy(method, **options)``."""
    return [dataclasses.replace(pl, closed_loop=(model, options)) for pl in plans]


def execute_sim(plan: SimPlan, progress: Callable[[], object] | None = None) -> SimResult:
    """Execute every plan on the arm and score the runs. ``progress``: called once per run."""
    r = plan.request
    runs = execute_plans(plan.setup, plan.plans, gui=r.gui, video=r.video, progress=progress, title=plan.title,
                         workers=r.workers)
    rows = [run.row() for run in runs]
    return SimResult(plan, runs, rows, table1(rows), time.perf_counter() - plan.started)
