"""The ``sim`` command as request and result: a :class:`SimRequest` is planned
(:func:`plan_sim`: the reproductions, the arm and its box, one
:class:`~hmmr_bullet.experiments.arm_runs.Plan` per start x method), then executed
(:func:`execute_sim`) into a :class:`SimResult`. A scenario run executes every start x method
of a :class:`ReproduceResult`; a model run (``sim --model``) executes a saved model's
reproductions from the user's start points, with no expected trajectory to compare with.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import DataError, RobotError, ScenarioError
from ..limits import MAX_SIM_RATE, MAX_TIME_SCALE
from ..robot import describe
from ..robot.description import CONTROL_MODES, check_side
from ..robot.push import Push, check_pushes, run_seconds
from ..robot.video import video_problem
from ..scenario import Scenario
from ..scenario.config import ROBOT_FIELDS, RobotConfig, build, table_defaults
from ..scenario.schema import validate_value
from .arm_runs import (Plan, RobotSetup, Run, execute_plans, off_command, plans_of, robot_setup, scenario_plans,
                       table1, video_paths)
from .reproduce import ModelRequest, ReproduceResult, run_model, run_reproduce

#: the ``[robot]`` keys a request may override (its box, scale, time scale and plane)
BOX_KEYS = ("workspace_centre", "workspace_size", "scale", "time_scale", "plane")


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
        for key in BOX_KEYS:  # each checked as the [robot] key it overrides, numpy's numbers as Python's
            v = getattr(self, key)
            if v is not None:
                v = v.tolist() if isinstance(v, (np.ndarray, np.generic)) else v
                v = [x.item() if isinstance(x, np.generic) else x for x in v] if isinstance(v, (tuple, list)) else v
                try:
                    v = validate_value(v, ROBOT_FIELDS[key], key, "SimRequest")
                except ScenarioError as e:
                    raise DataError(str(e)) from None
                object.__setattr__(self, key, tuple(v) if isinstance(v, list) else v)
        if self.model is None and self.scenario is not None:  # a model run's robot is in its file
            check_side(self.robot or self.scenario.robot.model, self.arm)
        # before the fit, not after it: each method's clip, which is what is written
        clips = video_paths(self.video, self.methods) if self.video else []
        problem = next(filter(None, map(video_problem, clips)), None)
        if problem:
            raise RobotError(f"--video {self.video}: {problem}")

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
        changes = {k: getattr(self, k) for k in BOX_KEYS if getattr(self, k) is not None}
        if self.robot is not None and self.scenario is None:
            changes["model"] = self.robot
        if self.arm is not None and self.scenario is None:
            changes["arm"] = self.arm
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
    def notes(self) -> list[str]:
        """What the plan chose that the request did not say, and the runs the arm did not follow
        (:func:`~hmmr_bullet.experiments.arm_runs.off_command`)."""
        return [*self.plan.notes, *off_command(self.rows)]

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
        if not steps_fit(setup):
            # a fast recording (1 kHz, or 500 Hz at its own speed): one physics step per point,
            # so the arm keeps to the run's time stamps, rather than a refusal no flag could mend
            # (a scenario's [robot] sim_rate is the user's to raise: check_motors refuses it)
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
    try:
        check_motors(request, setup, sc.pushes, sc.reproduction.n_steps)
    except RobotError as e:  # the file's pushes and [robot] table: named as the file's
        raise RobotError(f"{sc.source}: {e}") from None
    res = run_reproduce(sc, request.methods, seed=request.seed)
    plans = scenario_plans(res)
    if request.closed_loop or sc.robot.loop == "closed":
        plans = closing(plans, res.model, {"tau": sc.tau, **sc.reproduction.rollout_options()})
    plans = motors(plans, request, setup, sc.pushes)
    return SimPlan(request, sc.name, setup, plans, res, started=started)


def steps_fit(setup: RobotSetup) -> bool:
    """Whether each path point gets at least one physics step (a kinematic arm takes none)."""
    return setup.kinematic or setup.dt * setup.config.sim_rate >= 1 - 1e-9


def check_motors(request: SimRequest, setup: RobotSetup, pushes: tuple[Push, ...], n_points: int) -> tuple[Push, ...]:
    """The pushes of every run (``request.pushes``, else the scenario's ``pushes``), checked
    for runs of ``n_points`` path points; a one-line :class:`RobotError` for a path step shorter
    than a physics step, a push outside a run, pushes or ``request.control`` on a kinematic
    arm, or an unknown ``request.control``."""
    if request.control is not None and request.control not in CONTROL_MODES:
        raise RobotError(f"control: expected one of {', '.join(CONTROL_MODES)}, got {request.control!r}")
    rate, scale = setup.config.sim_rate, setup.config.time_scale
    if not steps_fit(setup):
        least = math.ceil(1e3 * scale / (setup.dt * rate)) / 1e3
        fix = (f"give --time-scale (or [robot] time_scale) {least:g} or more, or a higher [robot] sim_rate"
               if least <= MAX_TIME_SCALE
               else f"give a [robot] sim_rate of {math.ceil(1 / setup.dt):g} Hz or more")
        raise RobotError(f"a path step of {setup.dt * 1e3:.3g} ms (time scale {scale:g}) is shorter than a "
                         f"physics step of {1e3 / rate:.3g} ms, so the run would last longer than its time stamps: "
                         f"{fix}")
    pushes = tuple(pushes if request.pushes is None else request.pushes)
    if pushes and setup.kinematic:
        raise RobotError("pushes need physics: drop --kinematic (or set [robot] kinematic = false)")
    if request.control is not None and setup.kinematic:  # the joints are reset: no motor runs
        raise RobotError(f"--control {request.control} sets the motors of a physics run: drop --kinematic "
                         f"(or set [robot] kinematic = false), or --control")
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
