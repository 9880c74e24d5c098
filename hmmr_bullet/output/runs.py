"""The result files of the single-scenario commands (``reproduce``, ``compare``, ``sweep``,
``sim``, ``reproduce --model``): CSV rows in the column order of
:mod:`hmmr_bullet.experiments.columns`, a JSON with the provenance, each written atomically."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from ..experiments.columns import COMPARE_COLUMNS, REPRODUCE_COLUMNS, SIM_COLUMNS, SUMMARY_COLUMNS, SWEEP_COLUMNS
from ..experiments.reproduce import ReproduceResult
from .files import header, provenance, write_csv, write_json

if TYPE_CHECKING:  # the robot (and PyBullet) only for the commands that use it
    from ..experiments.sim import RobotSetup


def write_reproduce(res: ReproduceResult, out: Path) -> list[Path]:
    """``reproduce.csv`` and ``reproduce.json`` of one fit's reproductions."""
    return [write_csv(out / "reproduce.csv", res.rows, REPRODUCE_COLUMNS),
            write_json(out / "reproduce.json", header(res.scenario, res.rollouts, seed=res.seed, rows=res.rows,
                                                      fit=res.model.fit_report_.as_dict(), timings=res.timings))]


def write_compare(sc, methods, seeds, rows: list[dict], summary: list[dict], fits: list[dict],
                  out: Path) -> list[Path]:
    """``compare.csv`` (every seed), ``compare_summary.csv`` and ``compare.json``."""
    return [write_csv(out / "compare.csv", rows, COMPARE_COLUMNS),
            write_csv(out / "compare_summary.csv", summary, SUMMARY_COLUMNS),
            write_json(out / "compare.json", header(sc, methods, seeds=seeds, summary=summary, fits=fits))]


def write_sweep(sc, methods, seeds, rows: list[dict], summary: list[dict], out: Path) -> list[Path]:
    """``sweep.csv`` (every seed and method) and ``sweep.json`` (with the summary)."""
    sw = sc.sweep
    line = {"base": sw.base, "axis": sw.axis, "from": sw.first, "to": sw.last, "step": sw.step}
    return [write_csv(out / "sweep.csv", rows, SWEEP_COLUMNS),
            write_json(out / "sweep.json", header(sc, methods, seeds=seeds, sweep=line, rows=rows, summary=summary))]


def write_sim(sc, methods, seed: int | None, setup: "RobotSetup", rows: list[dict], summary: list[dict],
              wall_time_s: float, out: Path, source: str = "") -> list[Path]:
    """``sim.csv`` (one executed run per start and method) and ``sim.json``; ``sc`` is None
    for a model run (``source``: the model file)."""
    wmap = setup.wmap
    head = header(sc, methods) if sc is not None else {"model_file": source, "methods": list(methods),
                                                       **provenance()}
    meta = {**head, "seed": seed, "robot": setup.robot.name, "mode": setup.mode, "dt_s": setup.dt,
            "workspace": {"centre_m": wmap.centre, "size_m": wmap.size, "scale_m_per_unit": wmap.scale,
                          "axes": list(wmap.axes), "scenario_origin": wmap.origin},
            "rows": rows, "table1": summary, "wall_time_s": wall_time_s}
    return [write_csv(out / "sim.csv", rows, SIM_COLUMNS), write_json(out / "sim.json", meta)]
