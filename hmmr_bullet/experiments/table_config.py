"""What ``hmmr-bullet table`` runs: :class:`TableConfig`, its defaults and its checks, and the
ranges of its numbers (the ``table`` command's flags take theirs from here)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from ..core.activation import methods as registered_methods
from ..core.params import PARAMS
from ..errors import DataError, shown
from ..interval import Interval
from ..limits import MAX_SEED, MAX_SEEDS, grid_problem
from ..scenario.config import SCHEMA

if TYPE_CHECKING:
    from ..scenario import Scenario

SIM_MODES = ("physics", "kinematic", "off")  # how Table 1 runs on the robot
SEED_COUNT = Interval("int", 1, MAX_SEEDS)  # seeds of a table, of its [sweep] lines
SEED = PARAMS["random_state"].interval  # a seed's value
SWEEP_STEP = SCHEMA["sweep"].fields["step"].interval  # a [sweep] step, and the table's override of it


@dataclass(frozen=True)
class TableConfig:
    """What ``make table`` runs.

    Attributes
    ----------
    scenarios : tuple of str
        Names or paths (default: every shipped scenario).
    methods : tuple of str
        Methods (default: every registered one).
    seeds : tuple of int
    grid : int
        Decision-map starts per axis (0: no maps).
    sweep_step : float, optional
        Overrides the scenarios' ``[sweep]`` step.
    sim : {"physics", "kinematic", "off"}
        How Table 1 runs on the robot.
    sweep_seeds : int
        How many seeds the ``[sweep]`` lines (switch points, decision accuracy) are run over
        at least: the table's seeds, then the seeds after its last (a fit and one batched
        rollout per method each, so more seeds than the rest of the table are cheap).
    perturbation : bool
        Push the arm (:mod:`~hmmr_bullet.experiments.perturbation`) on the scenarios whose
        ``[experiments]`` table sets ``perturbation``; with ``sim = "physics"`` only (a
        kinematic arm cannot be pushed).
    """

    scenarios: tuple[str, ...] = ()
    methods: tuple[str, ...] = field(default_factory=registered_methods)
    seeds: tuple[int, ...] = tuple(range(10))
    grid: int = 41
    sweep_step: float | None = None
    sim: str = "physics"
    sweep_seeds: int = 20
    perturbation: bool = True

    def pushes(self, sc: Scenario) -> bool:
        """True if the table pushes the arm on scenario ``sc``."""
        return self.perturbation and self.sim == "physics" and sc.experiments.perturbation

    @property
    def line_seeds(self) -> tuple[int, ...]:
        """The seeds the ``[sweep]`` lines run over, ascending: :attr:`seeds` and as many
        seeds after the last as make :attr:`sweep_seeds`."""
        more = max(0, self.sweep_seeds - len(self.seeds))
        top = max(self.seeds) if self.seeds else -1
        return tuple(sorted(self.seeds)) + tuple(range(top + 1, top + 1 + more))


def check_config(cfg: TableConfig) -> None:
    """One-line :class:`DataError` for settings that cannot make a table."""
    known = registered_methods()
    if not cfg.seeds or not all(SEED.accepts(s) for s in cfg.seeds):
        raise DataError(f"seeds: expected one or more integers {SEED.words()} (numpy and scikit-learn seeds are "
                        f"below 2^32), got {shown(list(cfg.seeds))}")
    if not SEED_COUNT.holds(len(cfg.seeds)):
        raise DataError(f"seeds: {len(cfg.seeds):,} seeds; at most {SEED_COUNT.high:,}")
    if len(set(cfg.seeds)) != len(cfg.seeds):
        raise DataError(f"seeds: repeated seeds {list(cfg.seeds)}")
    if not cfg.methods or any(m not in known for m in cfg.methods) or len(set(cfg.methods)) != len(cfg.methods):
        raise DataError(f"methods: expected distinct methods from {', '.join(known)}, got {list(cfg.methods)}")
    problem = grid_problem(cfg.grid)
    if problem:
        raise DataError(f"grid: {problem}")
    step = cfg.sweep_step
    if step is not None and not SWEEP_STEP.accepts(step):
        raise DataError(f"sweep step: expected {SWEEP_STEP.describe()}, got {shown(step)}")
    if cfg.sim not in SIM_MODES:
        raise DataError(f"sim: expected physics, kinematic or off, got {cfg.sim!r}")
    n = cfg.sweep_seeds
    if not SEED_COUNT.accepts(n):
        raise DataError(f"sweep seeds: expected {SEED_COUNT.describe()}, got {shown(n)}")
    if max(cfg.line_seeds) > MAX_SEED:
        raise DataError(f"sweep seeds: {cfg.sweep_seeds} seeds from {min(cfg.line_seeds)} reach "
                        f"{max(cfg.line_seeds)}, past the largest seed {MAX_SEED}")
