"""The result set of ``hmmr-bullet table``: REPORT.md, its CSVs, report.json and figures."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from ..atomic import atomic_write
from ..errors import OutputError
from ..experiments import paper
from ..experiments.columns import (COMPARISON_COLUMNS, MAP_COLUMNS, RUN_COLUMNS, TABLE_SIM_COLUMNS,
                                   TABLE_SWEEP_COLUMNS)
from ..experiments.stats import comparison
from ..experiments.table import JobResult, TableResult, run_job
from . import figures as plots
from .figure_pool import FigurePool
from .files import provenance, write_csv, write_json
from .report import render_report


#: the entries of an output folder that a table run owns (everything else there is left alone)
TABLE_FILES = ("REPORT.md", "runs.csv", "comparison.csv", "sweep.csv", "sim.csv", "decision_maps.csv",
               "report.json", "figures")


def write_table(res: TableResult, out: Path, figures: bool = True,
                pool: FigurePool | None = None) -> tuple[Path, dict[str, Path]]:
    """Write REPORT.md, the CSVs, report.json and (unless ``figures=False``) the figures
    under ``out``; returns the path of REPORT.md and the figures (name -> path).

    ``pool``: draw the figures that need every seed there, while this process writes the
    files (default: here, one after another). On an error the pool is stopped (aborted),
    with whatever else it was drawing, before the temporary folder is removed.

    The set is written into a fresh temporary folder beside the target and swapped in at the
    end: the old REPORT.md is removed first and the new one moved in last, so a REPORT.md in
    ``out`` always belongs to the files beside it; an interrupted run leaves the old set (or,
    if it dies during the swap of a few renames, no REPORT.md), never a mix presented as one.
    """
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".table-", suffix=".tmp", dir=out))
    except OSError as e:
        raise OutputError(f"{out}: cannot write ({e.strerror or type(e).__name__})") from None
    pool = pool or FigurePool(0)
    try:
        _, drawn = _write_set(res, tmp, figures, pool)
        _swap_in(tmp, out)
    except BaseException:
        pool.abort()  # before the folder goes: a figure still drawing would write into it again
        raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out / "REPORT.md", {k: out / v.relative_to(tmp) for k, v in drawn.items()}


def _swap_in(tmp: Path, out: Path) -> None:
    """Replace the table's entries in ``out`` by those in ``tmp``: REPORT.md out first, in last."""
    old = Path(tempfile.mkdtemp(prefix=".table-old-", suffix=".tmp", dir=out))
    try:
        for name in TABLE_FILES:  # REPORT.md first: from here on no report presents the old files
            if (out / name).exists():
                os.replace(out / name, old / name)
        for name in reversed(TABLE_FILES):  # REPORT.md last
            if (tmp / name).exists():
                os.replace(tmp / name, out / name)
    finally:
        shutil.rmtree(old, ignore_errors=True)


def _write_set(res: TableResult, out: Path, figures: bool, pool: FigurePool) -> tuple[Path, dict[str, Path]]:
    cfg, methods = res.config, res.config.methods
    # the pool draws while this process writes the files and the report's statistics
    drawn = make_figures(res, out / "figures", pool) if figures else {}
    write_csv(out / "runs.csv", res.rows, RUN_COLUMNS)
    comp = [c for sc in res.scenarios for h in (1, 2) for c in comparison(res.rows, sc.name, methods, h)]
    write_csv(out / "comparison.csv", comp, COMPARISON_COLUMNS)
    if res.sweep:
        write_csv(out / "sweep.csv", res.sweep, TABLE_SWEEP_COLUMNS)
    if res.sim:
        write_csv(out / "sim.csv", res.sim, TABLE_SIM_COLUMNS)
    if res.maps:
        map_rows = [{"scenario": name, "method": m, "x": float(mp.xs[i]), "y": float(mp.ys[j]),
                     "type": res.scenario(name).types[int(t[j, i])].name}
                    for name, mp in res.maps.items() for m, t in mp.types.items()
                    for j in range(len(mp.ys)) for i in range(len(mp.xs))]
        write_csv(out / "decision_maps.csv", map_rows, MAP_COLUMNS)
    write_json(out / "report.json", {"scenarios": [s.source for s in res.scenarios], **provenance(),
                                     "config": {k: list(v) if isinstance(v, tuple) else v
                                                for k, v in cfg.__dict__.items()},
                                     "fits": res.fits, "comparison": comp, "wall_time_s": res.wall_time_s})
    path = out / "REPORT.md"
    report = render_report(res, out, drawn)
    pool.paths()  # every figure written (a figure's error is raised here) before the report
    atomic_write(path, report)
    return path, drawn


def make_figures(res: TableResult, fig_dir: Path, pool: FigurePool | None = None) -> dict[str, Path]:
    """Every figure of the report, in the paper's style; returns name -> path. The figures
    the workers drew are written here; the rest are drawn in ``pool`` (default: here, now),
    and are written once ``pool.paths()`` returns."""
    cfg = res.config
    pool = pool or FigurePool(0)
    figs: dict[str, Path] = {name: atomic_write(fig_dir / f"{name}.png", png)  # drawn by the workers
                             for name, png in sorted(res.figures.items())}

    def draw(name: str, figure: str, *args) -> None:
        figs[name] = fig_dir / f"{name}.png"
        pool.draw(figure, *args, figs[name])

    for sc in res.scenarios:
        if sc.name in res.first and f"{sc.name}_reproduce" not in figs:
            draw(f"{sc.name}_reproduce", "reproduce_figure", res.first[sc.name])
        if sc.name in res.maps and f"{sc.name}_decision_map" not in figs:
            mp = res.maps[sc.name]
            draw(f"{sc.name}_decision_map", "decision_map_figure", res.scenario(sc.name), res.first[sc.name].demos,
                 mp.xs, mp.ys, mp.types)
        if sc.name in res.sweep_types:
            values, _ = sc.sweep_starts()
            draw(f"{sc.name}_switch_point", "switch_point_figure", sc, values, res.sweep_types[sc.name],
                 list(cfg.seeds), paper.SWITCH_AT if sc.experiments.paper_switch_point else {})
    if res.sim_runs:
        from ..robot.description import describe

        sc = res.with_experiment("table1")[0]
        draw("table1", "sim_figure", f"Table 1, {res.robot_title}, unbiased start",
             describe(sc.robot.model, sc.robot.arm).title, res.sim_runs)
    crossing = res.with_experiment("crossing")
    cross = crossing[0] if crossing else None
    if cross is not None and res.crossings:
        c = res.crossings[0]
        draw("crossing_failure", "crossing_figure", cross, c["x"], f"gmm, seed {c['seed']}, start {c['start']}")
    if cross is not None and cross.name in res.first and "hmmr" in res.first[cross.name].rollouts:
        first = res.first[cross.name]
        n = next((i for i, s in enumerate(cross.starts) if not s.biased), 0)
        draw("overcommit", "overcommit_figure", cross, first.rollouts, n, cross.mean_speed)
    return figs


def _decision_map(sc, demos, mp, fig_dir: Path) -> Path:
    return plots.decision_map_figure(sc, demos, mp.xs, mp.ys, mp.types, fig_dir / f"{sc.name}_decision_map.png")


def job_with_figures(sc, seed: int, cfg) -> "JobResult":
    """:func:`~hmmr_bullet.experiments.table.run_job`, then the figures that need only this
    job (the first seed's reproductions and decision map), drawn in the worker: the table's
    serial tail keeps only the few figures that need every seed."""
    j = run_job(sc, seed, cfg)
    if j.first is None:
        return j
    with tempfile.TemporaryDirectory() as tmp:
        drawn = [plots.reproduce_figure(j.first, Path(tmp) / f"{sc.name}_reproduce.png")]
        if j.map is not None:
            drawn.append(_decision_map(sc, j.first.demos, j.map, Path(tmp)))
        j.figures = {p.stem: p.read_bytes() for p in drawn}
    return j
