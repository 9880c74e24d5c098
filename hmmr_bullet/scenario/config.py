"""What a scenario file may say: the schema (every key, its type and bounds, in one place)
and the typed, frozen configuration each table becomes.

Messages name the file and the key, e.g.
``v_shape.toml: [model] n_states: expected an integer >= 1 <= 500, got 0``. The keys of
``[model]`` and ``[reproduction]`` are rows of :mod:`hmmr_bullet.core.params`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ..core.metrics import DECISION_MASS
from ..core.params import MODEL_PARAMS, PARAMS, ROLLOUT_PARAMS
from ..data.synthetic import NOISE_MODELS
from ..limits import (
    BAXTER_SIDES,
    MAX_COORD,
    MAX_DEMOS_PER_TYPE,
    MAX_HARMONICS,
    MAX_PUSH_DURATION,
    MAX_PUSH_FORCE,
    MAX_PUSH_TIME,
    MAX_PUSHES,
    MAX_SIM_RATE,
    MAX_STEPS,
    MAX_TIME_SCALE,
    MAX_VARIANCE,
    MAX_WORLD,
    MIN_CAMERA_DISTANCE,
    MIN_SCALE,
)
from ..robot.description import CONTROL_MODES, robot_names
from .schema import Field, nonzero, param_field, plain_name, validate

PATH_KINDS = ("polyline", "segments", "sine")
TIMING_KINDS = ("constant", "sine", "minimum_jerk")
END_PROFILES = ("none", "rest", "ramp")  # how a demonstration ends (docs/algorithm.md section 1)
DATA_SOURCES = ("lasa",)

_SEGMENT = {
    "to": Field("vector", default=None, min_len=2),
    "centre": Field("vector", default=None, length=2),
    "sweep": Field("float", default=None, low=-360.0, high=360.0),
}
_PATH = {
    "kind": Field("str", choices=PATH_KINDS),
    "points": Field("points", default=None, min_len=2, when=("kind", ("polyline",))),
    "start": Field("vector", default=None, min_len=2, when=("kind", ("segments", "sine"))),
    "segments": Field("tables", default=None, min_len=1, fields=_SEGMENT, when=("kind", ("segments",))),
    "end": Field("vector", default=None, min_len=2, when=("kind", ("sine",))),
    "amplitude": Field("vector", default=None, min_len=2, when=("kind", ("sine",))),
    "cycles": Field("float", default=1.0, low=0.0, high=1000.0, when=("kind", ("sine",))),
}
TIMING_FIELDS = {
    "kind": Field("str", default="constant", choices=TIMING_KINDS),
    # s = u + amplitude * sin(2 pi u); |amplitude| < 1/(2 pi) keeps s monotonic
    "amplitude": Field("float", default=0.0, low=-1 / (2 * math.pi), high=1 / (2 * math.pi), when=("kind", ("sine",))),
    # "none": moving until the last step (ends at speed); "rest": stop, then rest on the goal
    # for the last `rest` of the time; "ramp": the same, the speed falling linearly to zero
    # over the stroke after `ramp_from` (velocity continuous)
    "end": Field("str", default="none", choices=END_PROFILES),
    "ramp_from": Field("float", default=0.85, low=0.0, high=0.99, when=("end", ("ramp",))),
    "rest": Field("float", default=1 / 6, low=0.0, high=0.9, when=("end", ("rest", "ramp"))),
}
_TYPE = {
    "name": Field("str", check=plain_name),
    "path": Field("table", default=None, fields=_PATH),  # synthetic types
    "demos": Field("vector", default=None, min_len=1, low=0.0, high=1e6),  # [data] types: demonstration indices
    "timing": Field("table", default=None, fields=TIMING_FIELDS),
}
_START = {
    "name": Field("str", check=plain_name),
    "point": Field("vector", min_len=2),
    "expect": Field("str"),  # a type name, or "any" for an unbiased start
}


def _push_force(v: list[float]) -> str | None:
    size = math.sqrt(sum(f * f for f in v))
    return f"{size:.4g} N is more than {MAX_PUSH_FORCE:g} N" if size > MAX_PUSH_FORCE else None


_PUSH = {
    "at": Field("float", low=0.0, high=MAX_PUSH_TIME),  # s from the start of the run on the robot
    "force": Field("vector", length=3, low=-MAX_PUSH_FORCE, high=MAX_PUSH_FORCE, check=_push_force),  # N, base frame
    "duration": Field("float", low=0.0, strict_low=True, high=MAX_PUSH_DURATION),  # s
}
SCHEMA: dict[str, Field] = {
    "scenario": Field("table", fields={
        "name": Field("str", check=plain_name),  # becomes file and folder names
        "description": Field("str", default=""),
        "units": Field("str", default="units"),  # of positions (mm for LASA): the report's tables say it
        "dim": Field("int", low=2, high=3),
        # the rollout's tau and n_steps (at least 2, as [reproduction] n_steps) and the fit's seed
        "tau": param_field(PARAMS["tau"], required=True),
        "n_steps": param_field(PARAMS["n_steps"], required=True, low=2),
        "seed": param_field(PARAMS["random_state"], default=0),
    }),
    # recorded demonstrations instead of synthetic ones: types then list their demos
    "data": Field("table", default=None, fields={
        "source": Field("str", choices=DATA_SOURCES),
        "shape": Field("str"),
    }),
    "demonstrations": Field("table", default=None, fields={
        "per_type": Field("int", low=2, high=MAX_DEMOS_PER_TYPE),
        "noise": Field("str", default="iid_xv", choices=NOISE_MODELS),
        "variance": Field("float", low=0.0, high=MAX_VARIANCE),
        "smooth_harmonics": Field("int", default=4, low=1, high=MAX_HARMONICS, when=("noise", ("smooth",))),
    }),
    "types": Field("tables", min_len=1, fields=_TYPE),
    # TrajectoryModel's hyper-parameters but the seed, which is [scenario] seed; a scenario says
    # how many states it fits
    "model": Field("table", fields={
        p.name: param_field(p, required=p.name == "n_states") for p in MODEL_PARAMS if p.name != "random_state"}),
    # the rollout's options but tau, which is [scenario] tau; n_steps (default: [scenario]
    # n_steps) keeps that key's floor of 2 (a rollout alone may run 1 step)
    "reproduction": Field("table", default=None, fields={
        p.name: param_field(p, low=2) if p.name == "n_steps" else param_field(p)
        for p in ROLLOUT_PARAMS if p.name != "tau"}),
    "metrics": Field("table", default=None, fields={
        "switch_margin": Field("float", default=None, low=0.0, strict_low=True, high=MAX_COORD),
        "switch_min_run": Field("int", default=5, low=1, high=MAX_STEPS),
        "decision_mass": Field("float", default=DECISION_MASS, low=0.5, high=1.0),
        "completion_tol": Field("float", default=None, low=0.0, strict_low=True, high=MAX_COORD),
        # "came to rest": final speed at most this (units/s); default 0.2 x the mean speed
        # of the expected trajectories when every type ends at rest, else not checked
        "rest_speed": Field("float", default=None, low=0.0, strict_low=True, high=1e12),
    }),
    "starts": Field("tables", min_len=1, fields=_START),
    # start points along a line, to find where the produced type changes (docs/algorithm.md section 5)
    "sweep": Field("table", default=None, fields={
        "base": Field("str"),  # the start point whose other coordinates are kept
        "axis": Field("int", default=0, low=0, high=2),
        "from": Field("float", low=-MAX_COORD, high=MAX_COORD),
        "to": Field("float", low=-MAX_COORD, high=MAX_COORD),
        "step": Field("float", low=0.0, strict_low=True, high=2 * MAX_COORD),
        # where the start is expected to pick the type (docs/algorithm.md section 5, decision
        # accuracy): starts at most `margin` below `boundary` should give `low_type`, at least
        # `margin` above it `high_type`; counted over the starts within `window` (default: the line)
        "boundary": Field("float", default=None, low=-MAX_COORD, high=MAX_COORD),
        "margin": Field("float", default=None, low=0.0, strict_low=True, high=2 * MAX_COORD),
        "low_type": Field("str", default=None),
        "high_type": Field("str", default=None),
        "window": Field("vector", default=None, length=2),
    }),
    # which of the report's experiments apply to this scenario (`hmmr-bullet table`)
    "experiments": Field("table", default=None, fields={
        "table1": Field("bool", default=False),  # execute on the robot: the paper's Table 1
        "crossing": Field("bool", default=False),  # paths that cross: the paper's Fig. 3 and 5
        "two_hmms": Field("bool", default=False),  # a second HMM on [xdot, xddot]: section 4.2
        "decision_map": Field("bool", default=True),  # 2-D only: the type produced over a grid
        "paper_switch_point": Field("bool", default=False),  # compare [sweep] with the paper's values
        "perturbation": Field("bool", default=False),  # pushed runs on the impedance arm (beyond the paper)
    }),
    "robot": Field("table", default=None, fields={
        "model": Field("str", default="baxter", choices=robot_names()),  # hmmr-bullet robots
        "arm": Field("str", default="left", choices=BAXTER_SIDES, when=("model", ("baxter",))),  # Baxter's side
        # None: the robot's default box (reachable with the gripper down) and gripper-down orientation
        "workspace_centre": Field("vector", default=None, length=3, low=-MAX_WORLD, high=MAX_WORLD),
        "workspace_size": Field("vector", default=None, length=3, low=0.0, strict_low=True, high=MAX_WORLD),
        "scale": Field("float", default=None, low=MIN_SCALE, high=MAX_WORLD),  # None: fill 80 % of the box
        "plane": Field("str", default="yz", choices=("xy", "yz", "xz")),
        "ee_orientation": Field("vector", default=None, length=4, low=-1.0, high=1.0, check=nonzero),
        "sim_rate": Field("float", default=240.0, low=1.0, high=MAX_SIM_RATE),
        "time_scale": Field("float", default=4.0, low=0.0, strict_low=True, high=MAX_TIME_SCALE),
        "position_gain": Field("float", default=None, low=0.0, strict_low=True, high=1.0),
        "velocity_gain": Field("float", default=None, low=0.0, high=1.0),
        "max_force": Field("float", default=None, low=0.0, strict_low=True, high=1e6),  # None: 10x URDF effort
        "kinematic": Field("bool", default=False),
        # "closed": the arm runs the learned policy around its measured end effector (sim --closed-loop)
        "loop": Field("str", default="open", choices=("open", "closed")),
        # the motors: rigid "position" control or compliant "impedance" (torques); None:
        # impedance for closed-loop and pushed runs, position otherwise
        "control": Field("str", default=None, choices=CONTROL_MODES),
        # the video camera (`sim --video`): where it looks (None: the box centre) and from how far
        "camera_target": Field("vector", default=None, length=3, low=-MAX_WORLD, high=MAX_WORLD),
        # None: the camera's own (robot.video.Camera; framing the arm and its box without a target)
        "camera_distance": Field("float", default=None, low=MIN_CAMERA_DISTANCE, high=MAX_WORLD),
        "camera_yaw": Field("float", default=None, low=-360.0, high=360.0),
        "camera_pitch": Field("float", default=None, low=-90.0, high=90.0),
    }),
    # external forces on the end effector during every run on the robot (sim --push)
    "push": Field("tables", default=None, min_len=1, fields=_PUSH,
                  check=lambda v: f"at most {MAX_PUSHES} pushes, got {len(v)}" if len(v) > MAX_PUSHES else None),
}


#: the keys of ``[robot]``: ``sim``'s flags and requests that override one check it as the key
ROBOT_FIELDS: dict[str, Field] = SCHEMA["robot"].fields or {}


def table_defaults(key: str) -> dict[str, Any]:
    """The defaults of the top-level table ``key``, validated like a file's."""
    return validate({}, SCHEMA[key].fields or {}, f"[{key}]", "<defaults>")


def build(cls, values: dict[str, Any], rename: dict[str, str] | None = None):
    """A frozen config ``cls`` from a validated table (``rename``: TOML key -> field name).
    Vectors become tuples, so configs are immutable and hashable."""
    rename = rename or {}
    kw = {rename.get(k, k): tuple(v) if isinstance(v, list) else v for k, v in values.items()}
    return cls(**kw)


@dataclass(frozen=True)
class DemonstrationConfig:
    """``[demonstrations]``: how synthetic demonstrations are made."""

    per_type: int
    noise: str
    variance: float
    smooth_harmonics: int


@dataclass(frozen=True)
class ModelConfig:
    """``[model]``: the hyper-parameters of :class:`~hmmr_bullet.core.model.TrajectoryModel`."""

    n_states: int
    n_iter: int
    n_init: int
    tol: float
    covars_prior: float
    prune_threshold: float
    phase_weight: float
    velocity_window: int

    def estimator_params(self) -> dict[str, Any]:
        """Keyword arguments of ``TrajectoryModel`` (all but ``random_state``)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class ReproductionConfig:
    """``[reproduction]``: the rollout's length, gains and options."""

    n_steps: int
    gain: str
    kp: float
    kp_min: float
    kp_max: float
    position_given: str
    bcf_gamma: float
    bcf_threshold: float

    def rollout_options(self) -> dict[str, Any]:
        """Keyword arguments of :func:`hmmr_bullet.core.rollout.rollout` (all but ``n_steps``)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "n_steps"}


@dataclass(frozen=True)
class ScoringConfig:
    """``[metrics]``: thresholds of the mode metrics (scenario units)."""

    switch_margin: float
    switch_min_run: int
    decision_mass: float
    completion_tol: float
    rest_speed: float | None  # None: the types do not end at rest, so the final speed is not checked


#: values of the swept coordinate closer than this count as equal (the line's values are
#: rounded to 12 digits; ``2.0 - 0.1`` is not exactly 1.9 in binary)
SWEEP_TOL = 1e-9


@dataclass(frozen=True)
class SweepConfig:
    """``[sweep]``: start points along a line (``from``/``to`` in the file) and, if
    ``boundary`` is set, the type each side of it should give (decision accuracy): starts at
    most ``margin`` below ``boundary`` ``low_type``, at least ``margin`` above it
    ``high_type``, counted over the starts within ``window`` (None: the whole line)."""

    base: str
    axis: int
    first: float
    last: float
    step: float
    boundary: float | None = None
    margin: float | None = None
    low_type: str | None = None
    high_type: str | None = None
    window: tuple[float, float] | None = None

    @property
    def n_points(self) -> int:
        """How many start points the line holds: from ``first`` by ``step``, never past ``last``."""
        return math.floor((self.last - self.first) / self.step + 1e-9) + 1

    @property
    def values(self) -> list[float]:
        """The swept values, ``first`` first (rounded to 12 decimals: the same on every machine)."""
        return [round(self.first + self.step * k, 12) for k in range(self.n_points)]

    def problem(self) -> str | None:
        """What makes the line no line (None: nothing): ``to`` not past ``from``, or a step
        longer than the line, which would sweep its first start alone."""
        if self.last <= self.first:
            return f"to: {self.last} must exceed from = {self.first}"
        if self.step > self.last - self.first:
            return f"step: {self.step:g} is longer than the line from {self.first:g} to {self.last:g}"
        return None

    @property
    def decides(self) -> bool:
        """True if the line has a boundary, so decision accuracy can be measured on it."""
        return self.boundary is not None

    @property
    def counted(self) -> tuple[float, float]:
        """The swept values decision accuracy counts the starts of: ``window``, else the line."""
        return (self.first, self.last) if self.window is None else self.window

    def sides(self, values) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Which of the swept ``values`` (G,) decision accuracy counts: boolean masks (G,) of
        the counted window (:attr:`counted`), its low side (at most ``margin`` below the
        boundary) and its high side (at least ``margin`` above it). Values within
        :data:`SWEEP_TOL` of a limit count as on it."""
        v = np.asarray(values, float)
        a, z = self.counted
        window = (v >= a - SWEEP_TOL) & (v <= z + SWEEP_TOL)
        return (window, window & (v <= self.boundary - self.margin + SWEEP_TOL),
                window & (v >= self.boundary + self.margin - SWEEP_TOL))

    def sides_problem(self) -> str | None:
        """What leaves a side of the boundary without a counted start of the line (None:
        nothing, or no boundary): a step that jumps over it, so that decision accuracy would
        count nothing there."""
        if not self.decides:
            return None
        _, low, high = self.sides(self.values)
        a, z = self.counted
        ax = "xyz"[self.axis]
        for side, mask, limit in (("low", low, f"<= {self.boundary - self.margin:g}"),
                                  ("high", high, f">= {self.boundary + self.margin:g}")):
            if not mask.any():
                return (f"step: {self.step:g} puts no start of the line at {ax} {limit} (the {side} side of the "
                        f"boundary {self.boundary:g}, counted within {a:g}..{z:g}); give a smaller step")
        return None


SWEEP_KEYS = {"from": "first", "to": "last"}


@dataclass(frozen=True)
class ExperimentsConfig:
    """``[experiments]``: which of the report's experiments run on this scenario."""

    table1: bool
    crossing: bool
    two_hmms: bool
    decision_map: bool
    paper_switch_point: bool
    perturbation: bool


@dataclass(frozen=True)
class RobotConfig:
    """``[robot]``: the arm, the workspace box scenario units map into, and the motors
    (``None``: the robot description's default)."""

    model: str
    arm: str
    workspace_centre: tuple[float, float, float] | None
    workspace_size: tuple[float, float, float] | None
    scale: float | None
    plane: str
    ee_orientation: tuple[float, float, float, float] | None
    sim_rate: float
    time_scale: float
    position_gain: float | None
    velocity_gain: float | None
    max_force: float | None
    kinematic: bool
    loop: str
    control: str | None
    camera_target: tuple[float, float, float] | None
    camera_distance: float | None
    camera_yaw: float | None
    camera_pitch: float | None
