"""The result set of ``hmmr-bullet table``: REPORT.md, its CSVs, report.json and figures,
written from the table's result (:class:`~hmmr_bullet.experiments.table.TableResult`).

The figures that need one job only (a scenario's first seed) can be drawn while the other
jobs run: pass a :class:`JobFigures`'s :meth:`~JobFigures.add` as the ``on_job`` of
:func:`~hmmr_bullet.experiments.table.run_jobs`, and the figures it drew to
:func:`write_table`.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from ..atomic import atomic_write
from ..experiments.columns import (COMPARISON_COLUMNS, DECISION_COLUMNS, DECISION_SUMMARY_COLUMNS, MAP_COLUMNS,
                                   PERTURBATION_COLUMNS, RUN_COLUMNS, TABLE_CSVS, TABLE_SIM_COLUMNS,
                                   TABLE_SWEEP_COLUMNS)
from ..experiments.table import JobResult, TableResult
from ..experiments.verdicts import table_verdicts
from ..robot.description import describe
from ..scenario import Scenario
from .figure_pool import FigurePool
from .files import new_stage, provenance, staged, swap_in, write_csv, write_json
from .report import render_report


#: the entries of an output folder that a table run owns (everything else there is left alone)
TABLE_FILES = ("REPORT.md", *TABLE_CSVS, "report.json", "figures")


class JobFigures:
    """The figures that need only one job (a scenario's first seed: its reproductions and
    decision map), drawn in ``pool`` as the jobs' results arrive, into a temporary folder of
    their own (:attr:`paths`: name -> path) that :func:`write_table` copies them from. Use as
    a context manager: the folder is removed at the end, and on an error the pool is stopped
    first (a figure still drawing would write into it again).

    The folder is a hidden stage inside ``out`` (:data:`~hmmr_bullet.output.files.STAGE_GLOB`),
    not in the system's temporary folder: a run killed with SIGKILL leaves it where the next
    run into ``out`` removes it (:func:`~hmmr_bullet.output.files.new_stage`)."""

    def __init__(self, pool: FigurePool, out: str | Path):
        self.pool = pool
        self.paths: dict[str, Path] = {}
        self._dir = new_stage(out, "figures")

    def add(self, sc: Scenario, seed: int, job: JobResult) -> None:
        """Draw the figures of one job (``on_job`` of :func:`~hmmr_bullet.experiments.table.run_jobs`)."""
        if job.first is None:
            return
        self._draw(f"{sc.name}_reproduce", "reproduce_figure", job.first)
        if job.map is not None:
            mp = job.map
            self._draw(f"{sc.name}_decision_map", "decision_map_figure", sc, job.first.demos, mp.xs, mp.ys, mp.types)

    def _draw(self, name: str, figure: str, *args) -> None:
        self.paths[name] = self._dir / f"{name}.png"
        self.pool.draw(figure, *args, self.paths[name])

    def __enter__(self) -> "JobFigures":
        return self

    def __exit__(self, kind, *exc) -> None:
        if kind is not None:
            self.pool.abort()
        shutil.rmtree(self._dir, ignore_errors=True)


def write_table(res: TableResult, out: Path, figures: bool = True, pool: FigurePool | None = None,
                drawn: dict[str, Path] | None = None) -> tuple[Path, dict[str, Path]]:
    """Write REPORT.md, the CSVs, report.json and (unless ``figures=False``) the figures
    under ``out``; returns the path of REPORT.md and the figures (name -> path).

    ``pool``: draw the figures there, while this process writes the files (default: here,
    one after another). ``drawn``: figures drawn already (in ``pool``, name -> path: a
    :class:`JobFigures`'s), copied into the set once ``pool`` has written them. On an error
    the pool is stopped (aborted), with whatever else it was drawing, before the temporary
    folder is removed.

    The set is written into a fresh temporary folder beside the target and swapped in at the
    end: the old REPORT.md is removed first and the new one moved in last, so a REPORT.md in
    ``out`` always belongs to the files beside it; an interrupted run leaves the old set (or,
    if it dies during the swap of a few renames, no REPORT.md), never a mix presented as one.
    """
    out = Path(out)
    pool = pool or FigurePool(0)
    with staged(out, "table") as tmp:
        try:
            _, made = _write_set(res, tmp, pool, (drawn or {}) if figures else None)
            swap_in(tmp, out, TABLE_FILES)
        except BaseException:
            pool.abort()  # before the folder goes: a figure still drawing would write into it again
            raise
    return out / "REPORT.md", {k: out / v.relative_to(tmp) for k, v in made.items()}


def _write_set(res: TableResult, out: Path, pool: FigurePool,
               drawn: dict[str, Path] | None) -> tuple[Path, dict[str, Path]]:
    """The set under ``out``; ``drawn``: the figures drawn already (None: no figures)."""
    cfg = res.config
    # the pool draws while this process writes the files and the report's statistics
    figs = make_figures(res, out / "figures", pool, drawn) if drawn is not None else {}
    comp = res.comparison_rows()
    contents = {  # name -> (rows, columns), for the files of the experiments the table ran
        "runs.csv": lambda: (res.rows, RUN_COLUMNS),
        "comparison.csv": lambda: (comp, COMPARISON_COLUMNS),
        "sweep.csv": lambda: (res.sweep, TABLE_SWEEP_COLUMNS),
        "decision.csv": lambda: (res.decision, DECISION_COLUMNS),
        "decision_summary.csv": lambda: (res.decision_summaries(), DECISION_SUMMARY_COLUMNS),
        "sim.csv": lambda: (res.sim, TABLE_SIM_COLUMNS),
        "perturbation.csv": lambda: (res.perturbation, PERTURBATION_COLUMNS),
        "decision_maps.csv": lambda: (_map_rows(res), MAP_COLUMNS),
    }
    for name in res.csv_files():
        write_csv(out / name, *contents[name]())
    write_json(out / "report.json", {"scenarios": [s.source for s in res.scenarios], **provenance(),
                                     "config": {k: list(v) if isinstance(v, tuple) else v
                                                for k, v in cfg.__dict__.items()},
                                     "fits": res.fits, "comparison": comp,
                                     "verdicts": [v.summary() for v in table_verdicts(res)],
                                     "wall_time_s": res.wall_time_s})
    path = out / "REPORT.md"
    report = render_report(res, out, figs)
    pool.paths()  # every figure written (a figure's error is raised here) before the report
    for name, src in (drawn or {}).items():
        atomic_write(figs[name], src.read_bytes())
    atomic_write(path, report)
    return path, figs


def _map_rows(res: TableResult) -> list[dict]:
    """``decision_maps.csv``: the type every method gives from every start of every map."""
    return [{"scenario": name, "method": m, "x": float(mp.xs[i]), "y": float(mp.ys[j]),
             "type": res.scenario(name).types[int(t[j, i])].name}
            for name, mp in res.maps.items() for m, t in mp.types.items()
            for j in range(len(mp.ys)) for i in range(len(mp.xs))]


def make_figures(res: TableResult, fig_dir: Path, pool: FigurePool | None = None,
                 drawn: dict[str, Path] | None = None) -> dict[str, Path]:
    """Every figure of the report, in the paper's style; returns name -> path under
    ``fig_dir``. The figures not in ``drawn`` (drawn already, elsewhere) are drawn in
    ``pool`` (default: here, now), and are written once ``pool.paths()`` returns."""
    cfg = res.config
    pool = pool or FigurePool(0)
    figs: dict[str, Path] = {name: fig_dir / f"{name}.png" for name in sorted(drawn or {})}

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
            draw(f"{sc.name}_switch_point", "switch_point_figure", sc, res.switch_values(sc.name),
                 res.sweep_types[sc.name], list(cfg.line_seeds), res.paper_switch_points(sc.name))
            summary = res.decision_summary(sc.name)
            if summary:
                draw(f"{sc.name}_switch_gap", "switch_gap_figure", sc, summary)
    if res.pushes:
        names = list(res.pushes)
        draw("perturbation_success", "push_success_figure", names,
             {n: res.push_summary(n) for n in names},
             {n: res.pushes[n].displacement for n in names}, cfg.methods)
        for n, pushed in res.pushes.items():
            draw(f"{n}_pushed_runs", "pushed_runs_figure", res.scenario(n), pushed.runs, cfg.methods)
    if res.sim_runs:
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
