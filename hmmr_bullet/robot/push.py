"""Pushes: an external force on the end effector for a while, as a hand shoving the arm.

A :class:`Push` is data (pure Python, no PyBullet), so a scenario file's ``[[push]]`` tables and
``sim --push`` become pushes without loading the physics; :mod:`hmmr_bullet.robot.execution`
applies them (``applyExternalForce``, base frame, at the end-effector link's origin, at every
physics step of the push's window).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import RobotError
from ..limits import MAX_PUSH_DURATION, MAX_PUSH_FORCE, MAX_PUSH_TIME, MAX_PUSHES

_EPS = 1e-9  # s: push times are decimal seconds; a window edge this close to a step counts as on it


def _number(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if isinstance(value, bool) or not math.isfinite(v):
        raise RobotError(f"push {name}: expected a finite number, got {value!r}")
    return v


@dataclass(frozen=True)
class Push:
    """A constant force on the end effector from ``at`` for ``duration`` seconds.

    Parameters
    ----------
    at : float
        Seconds from the start of the run, in [0, ``MAX_PUSH_TIME``].
    force : sequence of 3 floats
        Newtons in the arm's base frame, magnitude at most ``MAX_PUSH_FORCE``.
    duration : float
        Seconds, in (0, ``MAX_PUSH_DURATION``].

    Raises
    ------
    RobotError
        A value out of its bounds (:mod:`hmmr_bullet.limits`), one line naming it.
    """

    at: float
    force: tuple[float, float, float]
    duration: float

    def __post_init__(self):
        at, duration = _number(self.at, "at"), _number(self.duration, "duration")
        if not 0.0 <= at <= MAX_PUSH_TIME:
            raise RobotError(f"push at: expected seconds in [0, {MAX_PUSH_TIME:g}], got {self.at!r}")
        if not 0.0 < duration <= MAX_PUSH_DURATION:
            raise RobotError(f"push duration: expected seconds in (0, {MAX_PUSH_DURATION:g}], got {self.duration!r}")
        try:
            force = tuple(self.force)
        except TypeError:
            force = ()
        if len(force) != 3:
            raise RobotError(f"push force: expected 3 numbers (N, base frame), got {self.force!r}")
        force = tuple(_number(f, "force") for f in force)
        size = math.sqrt(sum(f * f for f in force))
        if size > MAX_PUSH_FORCE:
            raise RobotError(f"push force: {size:.4g} N is more than {MAX_PUSH_FORCE:g} N")
        object.__setattr__(self, "at", at)
        object.__setattr__(self, "duration", duration)
        object.__setattr__(self, "force", force)

    @property
    def end(self) -> float:
        """s from the start of the run: when the push stops."""
        return self.at + self.duration

    def steps(self, sim_rate: float) -> range:
        """The physics steps it acts on: step ``i`` (starting at ``i / sim_rate`` s) with
        ``at <= i / sim_rate < at + duration``."""
        return range(math.ceil(self.at * sim_rate - _EPS * sim_rate), math.ceil(self.end * sim_rate - _EPS * sim_rate))

    def __str__(self) -> str:
        f = ", ".join(f"{v:g}" for v in self.force)
        return f"({f}) N at {self.at:g} s for {self.duration:g} s"


def run_seconds(n_points: int, dt: float) -> float:
    """s, the length of a run of ``n_points`` path points ``dt`` apart: point 0 is its start
    (0 s), point k is reached at ``k * dt``."""
    return (n_points - 1) * dt


def check_pushes(pushes, run_time: float, sim_rate: float) -> tuple[Push, ...]:
    """The pushes of one run, each inside it and at least one physics step long.

    Parameters
    ----------
    pushes : sequence of Push
    run_time : float
        s, the run's length.
    sim_rate : float
        Hz, physics steps per second.

    Returns
    -------
    tuple of Push

    Raises
    ------
    RobotError
        Too many pushes, one that ends after the run or covers no physics step: one line
        naming it (``push #2 ...``).
    """
    pushes = tuple(pushes)
    if len(pushes) > MAX_PUSHES:
        raise RobotError(f"pushes: {len(pushes)} in one run; at most {MAX_PUSHES}")
    for n, push in enumerate(pushes, 1):
        if not isinstance(push, Push):
            raise RobotError(f"push #{n}: expected a Push(at, force, duration), got {push!r}")
        if push.end > run_time + _EPS:
            raise RobotError(f"push #{n} {push} ends at {push.end:g} s, after the run ({run_time:g} s long)")
        if len(push.steps(sim_rate)) == 0:
            raise RobotError(f"push #{n} {push} acts on no physics step (one every {1 / sim_rate:.3g} s): "
                             f"make it longer")
    return pushes
