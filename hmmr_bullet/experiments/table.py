"""``hmmr-bullet table``'s jobs: every scenario x method over seeds.

One job per (scenario, seed) fits the model once and reuses it for every method and for
the experiments the scenario's ``[experiments]`` table names: the ``[sweep]`` line (and its
decision accuracy), the two-HMM variant, the crossing, the decision map and the robot
(Table 1). A ``[sweep]`` line is run over more seeds than the rest (``sweep_seeds``): the
seeds past the table's get a job of their own that fits and runs the line only. Jobs run in worker
processes; each depends only on its scenario file and seed, and results are assembled in
job order, so the numbers do not depend on the number of workers. A job returns data only
(:class:`JobResult`): the figures are drawn from the results by :mod:`hmmr_bullet.output`.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator

import numpy as np
from tqdm import tqdm

from ..core import kernel, metrics
from ..core.em import fit_notes
from ..core.threads import load_fit_libraries
from ..errors import DataError, MissingExtraError
from ..limits import MAX_SWEEP_POINTS
from ..processes import Pool, default_workers
from ..scenario import Scenario, find_scenario, shadowing_note, shipped_scenarios
from . import paper, stats
from .columns import TABLE_CSVS
from .cluster import run_on_dask
from .decision import decision_row, summarise_decision
from .perturbation import PerturbationResult, run_perturbation
from .perturbation import summarise as summarise_pushes
from .reproduce import (ReproduceResult, evaluate, fit_acceleration_model, fit_scenario, run_reproduce,
                        scenario_rollout)
from .arm_runs import execute_all, off_command, scenario_setup
from .sweep import switch_point
from .table_config import TableConfig, check_config

__all__ = ["TableConfig", "TablePlan", "JobResult", "TableResult", "DecisionMap", "plan_table", "run_table",
           "run_jobs", "run_job", "default_workers"]

@dataclass
class DecisionMap:
    """The type produced from each start of a grid: axes ``xs`` (nx,), ``ys`` (ny,) and per
    method a (ny, nx) array of type indices."""

    xs: np.ndarray
    ys: np.ndarray
    types: dict[str, np.ndarray]


@dataclass
class JobResult:
    """Everything the report needs from one scenario and seed."""

    rows: list[dict]  # scenario, seed, hmms + REPRODUCE_COLUMNS
    fit: dict  # scenario, seed + the fit report
    sweep: list[dict] = field(default_factory=list)
    sweep_types: dict[str, np.ndarray] = field(default_factory=dict)  # method -> (G,) type index
    decision: list[dict] = field(default_factory=list)  # DECISION_COLUMNS (a [sweep] with a boundary)
    line_only: bool = False  # a seed past the table's: the [sweep] line only (rows and fit not reported)
    sim: list[dict] = field(default_factory=list)
    map: DecisionMap | None = None
    crossings: list[dict] = field(default_factory=list)  # gmm runs that switched: seed, start, x
    first: ReproduceResult | None = None  # the first seed's reproduction, for the figures
    sim_runs: list = field(default_factory=list)  # the first seed's robot runs from the unbiased start
    perturbation: PerturbationResult | None = None  # its rows tagged with scenario and seed
    notes: list[str] = field(default_factory=list)  # its fits' FitWarnings, one line each


@dataclass
class TableResult:
    """The assembled jobs, in job order."""

    config: TableConfig
    scenarios: list[Scenario]
    rows: list[dict] = field(default_factory=list)  # every run: RUN_COLUMNS
    sweep: list[dict] = field(default_factory=list)  # TABLE_SWEEP_COLUMNS, every seed of config.line_seeds
    sweep_types: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)  # scenario -> method -> (n_seeds, G)
    decision: list[dict] = field(default_factory=list)  # DECISION_COLUMNS, the same seeds
    sim: list[dict] = field(default_factory=list)  # TABLE_SIM_COLUMNS
    maps: dict[str, DecisionMap] = field(default_factory=dict)
    first: dict[str, ReproduceResult] = field(default_factory=dict)
    crossings: list[dict] = field(default_factory=list)
    fits: list[dict] = field(default_factory=list)
    sim_runs: list = field(default_factory=list)  # the robot runs of Table 1's figure (first seed, unbiased)
    robot_title: str = ""
    perturbation: list[dict] = field(default_factory=list)  # PERTURBATION_COLUMNS
    # per scenario that pushed the arm, the first seed's: its pushes' settings and figure runs
    pushes: dict[str, PerturbationResult] = field(default_factory=dict)
    wall_time_s: float = 0.0
    notes: list[str] = field(default_factory=list)  # scenarios left out and why, the fits' warnings
    # the summaries below, each computed once from the rows, which are fixed once assembled
    # (:func:`assemble`): (which, scenario, hmms) -> rows; a copy (dataclasses.replace) starts empty
    _summaries: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def once(self, key: tuple, compute: Callable[[], list]) -> list:
        """``compute()``, the first time ``key`` is asked for; what it gave after that (a
        summary of the assembled rows, e.g. :func:`~hmmr_bullet.experiments.verdicts.table_verdicts`)."""
        if key not in self._summaries:
            self._summaries[key] = compute()
        return self._summaries[key]

    def comparison(self, name: str, hmms: int = 1) -> list[dict]:
        """Scenario ``name``'s rows of ``comparison.csv`` for the runs with ``hmms`` HMMs, per
        method (:func:`~hmmr_bullet.experiments.stats.comparison`)."""
        return self.once(("comparison", name, hmms),
                             lambda: stats.comparison(self.rows, name, self.config.methods, hmms))

    def comparison_rows(self) -> list[dict]:
        """Every row of ``comparison.csv``: each scenario's, with one HMM then two."""
        return [c for sc in self.scenarios for h in (1, 2) for c in self.comparison(sc.name, h)]

    def two_hmm_comparison(self, name: str) -> list[dict]:
        """Scenario ``name``'s one-HMM against two-HMM runs, per method
        (:func:`~hmmr_bullet.experiments.stats.two_hmm_comparison`)."""
        return self.once(("two_hmms", name, 0),
                             lambda: stats.two_hmm_comparison(self.rows, name, self.config.methods))

    def sweep_summary(self, name: str) -> list[dict]:
        """Scenario ``name``'s switch points per method over seeds
        (:func:`~hmmr_bullet.experiments.stats.sweep_summary`)."""
        return self.once(("sweep", name, 0), lambda: stats.sweep_summary(self.sweep, name, self.config.methods))

    def decision_summary(self, name: str) -> list[dict]:
        """Scenario ``name``'s rows of ``decision_summary.csv``
        (:func:`~hmmr_bullet.experiments.decision.summarise_decision`; none without a boundary)."""
        return self.once(("decision", name, 0),
                             lambda: summarise_decision(self.decision, self.sweep, name, self.config.methods))

    def decision_summaries(self) -> list[dict]:
        """Every row of ``decision_summary.csv``."""
        return [r for sc in self.scenarios for r in self.decision_summary(sc.name)]

    def push_summary(self, name: str) -> list[dict]:
        """Scenario ``name``'s pushed runs per method, loop and push
        (:func:`~hmmr_bullet.experiments.perturbation.summarise`)."""
        return self.once(("pushes", name, 0),
                             lambda: summarise_pushes(self.perturbation, name, self.config.methods))

    def scenario(self, name: str) -> Scenario:
        """The scenario called ``name``."""
        return next(s for s in self.scenarios if s.name == name)

    def with_experiment(self, flag: str) -> list[Scenario]:
        """The scenarios whose ``[experiments]`` table sets ``flag``."""
        return [s for s in self.scenarios if getattr(s.experiments, flag)]

    def first_with(self, flag: str) -> str | None:
        """The name of the first scenario whose ``[experiments]`` table sets ``flag`` (None: none does)."""
        found = self.with_experiment(flag)
        return found[0].name if found else None

    def switch_values(self, name: str) -> np.ndarray:
        """The swept coordinate of every start along scenario ``name``'s ``[sweep]`` line, (G,)."""
        return self.scenario(name).sweep_starts()[0]

    def csv_files(self) -> list[str]:
        """The files of :data:`~hmmr_bullet.experiments.columns.TABLE_CSVS` this table's set
        holds: those of the experiments it ran."""
        ran = {"sweep.csv": self.sweep, "decision.csv": self.decision, "decision_summary.csv": self.decision,
               "sim.csv": self.sim, "perturbation.csv": self.perturbation, "decision_maps.csv": self.maps}
        return [name for name in TABLE_CSVS if ran.get(name, True)]

    def paper_switch_points(self, name: str) -> dict[str, float]:
        """The paper's switch points to compare scenario ``name``'s with (none if it is not the paper's V)."""
        return paper.switch_points_for(self.scenario(name))


def load_for_table(path: str, cfg: TableConfig) -> Scenario:
    """A scenario as the table runs it: with ``cfg.sweep_step`` applied to its ``[sweep]``."""
    sc = Scenario.load(path)
    if cfg.sweep_step is not None and sc.sweep is not None:
        line = dataclasses.replace(sc.sweep, step=cfg.sweep_step)
        n = line.n_points
        problem = (f"{n:.3g} start points on the line; at most {MAX_SWEEP_POINTS:,}" if n > MAX_SWEEP_POINTS
                   else line.problem() or line.sides_problem())
        if problem:  # checked here, for a message that names the table's step rather than the file's
            raise DataError(f"sweep step {cfg.sweep_step}: {sc.source} [sweep] {problem}")
        sc = sc.replace(sweep=line)
    return sc


def load_scenarios(cfg: TableConfig) -> tuple[list[Path], list[Scenario], list[str]]:
    """The table's scenario files, loaded and validated before any work, and notes on the
    shipped ones left out (recorded data whose optional extra is not installed)."""
    notes, paths, scenarios = [], [], []
    notes.extend(n for n in map(shadowing_note, cfg.scenarios) if n)
    for p in [find_scenario(n) for n in cfg.scenarios] if cfg.scenarios else shipped_scenarios():
        try:
            sc = load_for_table(str(p), cfg)
        except MissingExtraError as e:
            if cfg.scenarios:  # asked for by name: an error, not a note
                raise
            notes.append(f"{p.stem} left out: {e}")
            continue
        paths.append(p)
        scenarios.append(sc)
    names = [sc.name for sc in scenarios]
    for name in sorted({n for n in names if names.count(n) > 1}):
        files = [p for p, n in zip(paths, names) if n == name]
        if len({p.resolve() for p in files}) == 1:
            raise DataError(f"scenarios: {files[0].resolve()} is given {len(files)} times (by name and by path?): "
                            "give it once")
        raise DataError(f"scenarios: each scenario once, but {name} is the [scenario] name of "
                        f"{', '.join(str(p) for p in files)}")
    if not scenarios:
        raise DataError("no scenarios to run")
    return paths, scenarios, notes


def decision_grid(sc: Scenario, n: int) -> tuple[np.ndarray, np.ndarray]:
    """An ``n`` x ``n`` grid of start points over the paths' bounding box plus 15 % of the
    scenario's extent on each side: the axes ``xs``, ``ys`` (n,) of a 2-D scenario."""
    pts = np.vstack([t.dense(500) for t in sc.types])
    pad = 0.15 * sc.extent
    lo, hi = pts.min(0) - pad, pts.max(0) + pad
    return np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n)


def run_line(sc: Scenario, model, methods, tag: dict, out: JobResult) -> None:
    """The scenario's ``[sweep]`` line for one fit: each method's switch point and types
    along it into ``out.sweep``/``out.sweep_types`` and, where the line has a boundary, its
    decision accuracy into ``out.decision`` (one batched rollout per method serves both).

    Parameters
    ----------
    sc : Scenario
        A scenario with a ``[sweep]`` table.
    model : TrajectoryModel
        The seed's fit.
    methods : sequence of str
    tag : dict
        ``scenario`` and ``seed``, put in front of every row.
    out : JobResult
        Filled in place.
    """
    values = sc.sweep_starts()[0]
    for m in methods:
        row, types = switch_point(sc, model, m)
        out.sweep.append({**tag, **row})
        out.sweep_types[m] = types
        if sc.sweep.decides:
            out.decision.append({**tag, **decision_row(sc, m, values, types, model)})


def run_job(sc: Scenario, seed: int, cfg: TableConfig) -> JobResult:
    """Everything the report needs from one scenario and seed (runs in a worker process, or
    on a Dask worker: the scenario travels with the job, so no file is needed there). A seed
    past the table's (:attr:`TableConfig.line_seeds`) fits and runs the ``[sweep]`` line only.
    The fits' :class:`~hmmr_bullet.errors.FitWarning` travel back as the result's notes, for
    the table to say once (a worker's own output would say them once per job)."""
    with fit_notes() as notes:
        out = _run_job(sc, seed, cfg)
    out.notes = [f"{sc.name}: {n}" for n in notes]
    return out


def _run_job(sc: Scenario, seed: int, cfg: TableConfig) -> JobResult:
    tag = {"scenario": sc.name, "seed": seed}
    if seed not in cfg.seeds:
        _, model = fit_scenario(sc, seed)
        out = JobResult(rows=[], fit={**tag, **model.fit_report_.as_dict()}, line_only=True)
        run_line(sc, model, cfg.methods, tag, out)
        return out
    exp = sc.experiments
    res = run_reproduce(sc, cfg.methods, seed)
    model = res.model
    out = JobResult(rows=[{**tag, "hmms": 1, **r} for r in res.rows], fit={**tag, **model.fit_report_.as_dict()},
                    first=res if seed == cfg.seeds[0] else None)
    if sc.sweep is not None:
        run_line(sc, model, cfg.methods, tag, out)
    if exp.two_hmms:
        acc = fit_acceleration_model(sc, res.demos, seed)
        for m in cfg.methods:
            rows = evaluate(sc, model, scenario_rollout(sc, model, m, acceleration_model=acc))
            out.rows.extend({**tag, "hmms": 2, **r} for r in rows)
    if exp.crossing:
        gmm = {r["start"]: r for r in res.rows if r["method"] == "gmm"}
        for n, s in enumerate(sc.starts):
            if s.name in gmm and gmm[s.name]["switched"]:
                out.crossings.append({"seed": seed, "start": s.name, "x": res.rollouts["gmm"].x[n]})
    if exp.decision_map and sc.dim == 2 and cfg.grid > 0 and seed == cfg.seeds[0]:
        xs, ys = decision_grid(sc, cfg.grid)
        pts = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)  # row-major: y outer
        paths = [t.dense() for t in sc.types]
        out.map = DecisionMap(xs, ys, {
            m: metrics.types_followed(scenario_rollout(sc, model, m, pts, record_h=False).x, paths).reshape(len(ys), -1)
            for m in cfg.methods})
    if exp.table1 and cfg.sim != "off":
        setup = scenario_setup(sc, kinematic=cfg.sim == "kinematic")
        runs = execute_all(res, setup)
        # wall time would make the CSV differ run to run
        out.sim = [{**tag, **{k: v for k, v in run.row().items() if k != "wall_time_s"}} for run in runs]
        if seed == cfg.seeds[0]:
            out.sim_runs = [r for r in runs if r.plan.intended == "any"]
            for r in out.sim_runs:
                r.wall_time_s = 0.0
    if cfg.pushes(sc):
        pushed = run_perturbation(res, scenario_setup(sc), cfg.methods, figure=seed == cfg.seeds[0])
        pushed.rows = [{**tag, **r} for r in pushed.rows]
        out.perturbation = pushed
    return out


def _cost(sc: Scenario, seed: int, cfg: TableConfig) -> float:
    """Rough relative cost of a job, to start the longest first (better packing on workers)."""
    if seed not in cfg.seeds:
        return 0.5  # the [sweep] line only
    return ((10.0 if sc.experiments.table1 and cfg.sim == "physics" else 1.0)
            + (5.0 * len(cfg.methods) if cfg.pushes(sc) else 0.0))


@dataclass(frozen=True)
class TablePlan:
    """A table's jobs before any runs: its scenarios (loaded and checked), the notes on
    shipped scenarios left out, and the (scenario index, seed) jobs, costliest first (a
    scenario with a ``[sweep]`` line also has the seeds of :attr:`TableConfig.line_seeds`
    past the table's)."""

    config: TableConfig
    scenarios: list[Scenario]
    notes: list[str]
    jobs: list[tuple[int, int]]


def plan_table(cfg: TableConfig) -> TablePlan:
    """Check ``cfg`` and load its scenarios (one-line errors before any work), and order the
    jobs to start the longest first."""
    check_config(cfg)
    _, scenarios, notes = load_scenarios(cfg)
    jobs = sorted(((i, s) for i, sc in enumerate(scenarios)
                   for s in (cfg.line_seeds if sc.sweep is not None else cfg.seeds)),
                  key=lambda j: (-_cost(scenarios[j[0]], j[1], cfg), j))
    return TablePlan(cfg, scenarios, notes, jobs)


def run_table(cfg: TableConfig, workers: int = 1, progress: bool = True, scheduler: str | None = None) -> TableResult:
    """:func:`plan_table`, then :func:`run_jobs`."""
    return run_jobs(plan_table(cfg), workers=workers, progress=progress, scheduler=scheduler)


def run_jobs(plan: TablePlan, workers: int = 1, progress: bool = True, scheduler: str | None = None,
             on_job: Callable[[Scenario, int, JobResult], object] | None = None) -> TableResult:
    """Run every job of ``plan`` and assemble the result, in job order whatever order they
    finish in.

    ``scheduler``: None runs ``workers`` local processes (1: in this process; more: forked
    from it once it has loaded the fit's libraries: close this process's own PyBullet clients
    first, as :class:`~hmmr_bullet.processes.Pool` asks of a fork); ``"local"``
    starts a Dask ``LocalCluster`` of ``workers`` processes; an address such as
    ``tcp://HOST:8786`` sends the jobs to that Dask scheduler's workers (each needs
    hmmr_bullet installed). The numbers are the same in every case. ``on_job(scenario,
    seed, result)`` is called in this process as each job's result arrives (the ``table``
    command draws the figures that need only that job meanwhile).
    """
    t0 = time.perf_counter()
    done: dict[tuple[int, int], JobResult] = {}
    results = _results(plan, workers, scheduler)
    try:
        with tqdm(total=len(plan.jobs), desc="table", unit="job", disable=None if progress else True,
                  leave=False) as bar:  # None: on a terminal only
            for key, result in results:
                done[key] = result
                if on_job is not None:
                    on_job(plan.scenarios[key[0]], key[1], result)
                bar.update()
    finally:
        results.close()  # an error here: the workers are stopped now, not when the generator is collected
    res = assemble(plan, done)
    res.wall_time_s = time.perf_counter() - t0
    return res


def _results(plan: TablePlan, workers: int, scheduler: str | None) -> Iterator[tuple[tuple[int, int], JobResult]]:
    """``(job, result)`` for every job of ``plan``, as they finish."""
    args = [(plan.scenarios[i], s, plan.config) for i, s in plan.jobs]
    if scheduler is not None:
        yield from run_on_dask(scheduler, workers, run_job, args, plan.jobs)
    elif workers <= 1:
        for key, a in zip(plan.jobs, args):
            yield key, run_job(*a)
    else:
        # fork, once this process has loaded what every job loads: the workers start with it,
        # where spawned ones would each import the fit's libraries and load the compiled loop
        load_job_libraries()
        with Pool(max(1, min(workers, len(args))), start="fork") as pool:  # no idle workers
            yield from pool.as_completed(run_job, dict(zip(plan.jobs, args)))


def load_job_libraries() -> None:
    """Load what every table job uses (the fit's libraries and their BLAS controller, both
    builds of the compiled loop) into this process, so that workers forked from it have them.
    Opens no PyBullet client and starts no thread: a fork copies nothing a job must not share."""
    load_fit_libraries()
    kernel.warm()


def assemble(plan: TablePlan, done: dict[tuple[int, int], JobResult]) -> TableResult:
    """The table's result from every job's, in job order."""
    res = TableResult(plan.config, plan.scenarios, notes=list(plan.notes))
    types: dict[str, dict[str, list]] = {}
    for key in sorted(done):  # job order, whatever order they finished in
        j, sc = done[key], plan.scenarios[key[0]]
        res.rows += j.rows
        res.sweep += j.sweep
        res.decision += j.decision
        res.sim += j.sim
        res.notes += off_command(j.sim, f"{sc.name}, seed {key[1]}: ")
        if not j.line_only:
            res.fits.append(j.fit)
        res.crossings += j.crossings
        res.notes += [n for n in j.notes if n not in res.notes]
        for m, t in j.sweep_types.items():
            types.setdefault(sc.name, {}).setdefault(m, []).append(t)
        if j.map is not None:
            res.maps[sc.name] = j.map
        if j.first is not None:
            res.first[sc.name] = j.first
        if j.perturbation is not None:
            res.perturbation += j.perturbation.rows
            res.pushes.setdefault(sc.name, j.perturbation)
        if j.sim_runs:
            res.sim_runs = j.sim_runs
            res.robot_title = f"{sc.name}, seed {key[1]}"
    res.sweep_types = {k: {m: np.stack(v) for m, v in d.items()} for k, d in types.items()}
    return res
