"""The switch point: sweep start points along the scenario's ``[sweep]`` line and find where
the produced type changes (docs/algorithm.md section 5; the paper's V experiment)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from ..core import metrics
from ..core.model import TrajectoryModel
from ..errors import ScenarioError
from ..scenario import Scenario
from . import paper
from .reproduce import fit_scenario, scenario_rollout


def switch_point(sc: Scenario, model: TrajectoryModel, method: str) -> tuple[dict, np.ndarray]:
    """Reproduce ``method`` from every start of the scenario's ``[sweep]`` line (one batch)
    and find where the produced type changes along it.

    Returns a row (``switch_at``: the midpoint between the last start of the low-end type
    and the first of another; ``n_changes``: every change along the line, 1 for a clean
    split) and the type index produced from each start, (G,).
    """
    values, pts = sc.sweep_starts()
    roll = scenario_rollout(sc, model, method, starts=pts, record_h=False)
    types = metrics.types_followed(roll.x, [t.dense() for t in sc.types])
    change = np.flatnonzero(types[1:] != types[:-1])
    row = {"method": method,
           "switch_at": float((values[change[0]] + values[change[0] + 1]) / 2) if change.size else None,
           "n_changes": int(change.size), "low_type": sc.types[types[0]].name,
           "high_type": sc.types[types[-1]].name}
    return row, types


def sweep_switch_points(sc: Scenario, methods, seeds, progress=None) -> tuple[list[dict], dict[str, np.ndarray]]:
    """:func:`switch_point` for each seed (one fit, reused across methods) and method.

    Returns the rows and, per method, the type produced from every start of the line for
    every seed, ``(n_seeds, G)`` (for the figure). ``progress``: called once per seed.
    """
    rows, types = [], {m: [] for m in methods}
    for seed in seeds:
        _, model = fit_scenario(sc, seed)
        for m in methods:
            row, t = switch_point(sc, model, m)
            rows.append({"seed": seed, **row})
            types[m].append(t)
        if progress is not None:
            progress()
    return rows, {m: np.stack(v) for m, v in types.items()}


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


@dataclass(frozen=True)
class SweepResult:
    """The switch points of ``sweep``: one row per seed and method
    (:data:`~hmmr_bullet.experiments.columns.SWEEP_COLUMNS`), per method the type produced
    from every start of the line for every seed ``(n_seeds, G)``, and the summary per method
    (:func:`summarise_sweep`)."""

    scenario: Scenario
    methods: tuple[str, ...]
    seeds: tuple[int, ...]
    rows: list[dict]
    types: dict[str, np.ndarray]
    summary: list[dict]

    @property
    def values(self) -> np.ndarray:
        """The swept coordinate of every start along the line, (G,)."""
        return self.scenario.sweep_starts()[0]

    @property
    def paper(self) -> dict[str, float]:
        """The paper's switch points to compare with (none for a scenario that is not the paper's V)."""
        return paper.switch_points_for(self.scenario)


def run_sweep(sc: Scenario, methods: Sequence[str], seeds: Sequence[int],
              progress: Callable[[], object] | None = None) -> SweepResult:
    """:func:`sweep_switch_points` and :func:`summarise_sweep`; ``sc`` must have a ``[sweep]``
    table (a one-line :class:`~hmmr_bullet.errors.ScenarioError` otherwise)."""
    if sc.sweep is None:
        raise ScenarioError(f"{sc.source}: no [sweep] table: add one to sweep start points")
    rows, types = sweep_switch_points(sc, methods, seeds, progress=progress)
    return SweepResult(sc, tuple(methods), tuple(seeds), rows, types, summarise_sweep(rows, methods))
