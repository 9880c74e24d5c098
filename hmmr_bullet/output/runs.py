"""The result files of the single-scenario commands (``reproduce``, ``compare``, ``sweep``,
``sim``, ``reproduce --model``, ``fit``), each written from the command's result: CSV rows in
the column order of :mod:`hmmr_bullet.experiments.columns`, a JSON with the provenance and
the figure, each written atomically. Figures are drawn in ``figures`` (a
:class:`~hmmr_bullet.output.figure_pool.FigurePool`) when one is given, else here and now."""

from __future__ import annotations

from pathlib import Path

from ..experiments.columns import COMPARE_COLUMNS, REPRODUCE_COLUMNS, SIM_COLUMNS, SUMMARY_COLUMNS, SWEEP_COLUMNS
from ..experiments.fit import FitResult
from ..experiments.reproduce import CompareResult, ModelResult, ReproduceResult
from ..experiments.sim import SimPlan, SimResult
from ..limits import EXPORT_RATE_HZ, TRAJECTORY_COLUMNS, VELOCITY_PREFIX
from ..experiments.sweep import SweepResult
from . import figure_pool
from .files import header, provenance, read_index, staged, swap_in, write_csv, write_json
from .trajectories import write_trajectories


def format_point(x) -> str:
    """A point as ``(x, y[, z])`` with three decimals (messages, figure titles)."""
    return "(" + ", ".join(f"{c:.3f}" for c in x) + ")"


#: the files of each command's set, its results JSON first (the run it describes)
REPRODUCE_FILES = ("reproduce.json", "reproduce.csv", "reproduce.png")
COMPARE_FILES = ("compare.json", "compare.csv", "compare_summary.csv", "compare.png")
SWEEP_FILES = ("sweep.json", "sweep.csv", "sweep.png")
MODEL_RUN_FILES = ("trajectory.json", "trajectory.csv", "trajectory.png")


def write_reproduce(res: ReproduceResult, out: Path) -> list[Path]:
    """``reproduce.csv`` and ``reproduce.json`` of one fit's reproductions."""
    return [write_csv(out / "reproduce.csv", res.rows, REPRODUCE_COLUMNS),
            write_json(out / "reproduce.json", header(res.scenario, res.rollouts, seed=res.seed, rows=res.rows,
                                                      fit=res.model.fit_report_.as_dict(), timings=res.timings))]


def write_reproduce_set(res: ReproduceResult, out: Path) -> list[Path]:
    """:func:`write_reproduce`, then ``reproduce.png``."""
    return write_reproduce(res, out) + [figure_pool.draw("reproduce_figure", res, out / "reproduce.png")]


def write_compare(res: CompareResult, out: Path) -> list[Path]:
    """``compare.csv`` (every seed), ``compare_summary.csv``, ``compare.json`` and ``compare.png``."""
    sc = res.scenario
    return [write_csv(out / "compare.csv", res.rows, COMPARE_COLUMNS),
            write_csv(out / "compare_summary.csv", res.summary, SUMMARY_COLUMNS),
            write_json(out / "compare.json", header(sc, res.methods, seeds=list(res.seeds), summary=res.summary,
                                                    fits=res.fits)),
            figure_pool.draw("compare_figure", sc, res.summary, out / "compare.png")]


def write_sweep(res: SweepResult, out: Path) -> list[Path]:
    """``sweep.csv`` (every seed and method), ``sweep.json`` (with the summary) and ``sweep.png``."""
    sc, sw = res.scenario, res.scenario.sweep
    line = {"base": sw.base, "axis": sw.axis, "from": sw.first, "to": sw.last, "step": sw.step}
    return [write_csv(out / "sweep.csv", res.rows, SWEEP_COLUMNS),
            write_json(out / "sweep.json", header(sc, res.methods, seeds=list(res.seeds), sweep=line, rows=res.rows,
                                                  summary=res.summary)),
            figure_pool.draw("switch_point_figure", sc, res.values, res.types, list(res.seeds), res.paper,
                             out / "sweep.png")]


def write_model_run(res: ModelResult, out: Path) -> list[Path]:
    """``trajectory.csv`` (every step of every method's run from the first start, positions and
    velocities under the model's own column names), ``trajectory.json`` (the model file, the
    methods, the start and the steps) and ``trajectory.png``."""
    D, columns = res.model.n_dim_, res.columns
    xs = columns or [f"x{j}" for j in range(D)]
    vs = [f"{VELOCITY_PREFIX}{n}" for n in xs] if columns else [f"v{j}" for j in range(D)]
    rows = []
    for method, roll in res.rollouts.items():
        x, v = roll.x[0], roll.xdot[0]  # (T, D): the first start point
        for k, t in enumerate(roll.t):
            rows.append({"method": method, "step": k, "t": float(t), **dict(zip(xs, x[k])), **dict(zip(vs, v[k]))})
    title = f"{Path(res.request.path).name}: reproductions from {format_point(res.starts[0])}"
    steps = next(iter(res.rollouts.values())).x.shape[1]
    meta = {"model_file": str(res.request.path), "methods": list(res.rollouts), "starts": res.starts.tolist(),
            "n_steps": steps, **provenance()}
    return [write_csv(out / "trajectory.csv", rows, [*TRAJECTORY_COLUMNS, *xs, *vs]),
            write_json(out / "trajectory.json", meta),
            figure_pool.draw("model_figure", res.model, res.rollouts, out / "trajectory.png", title, res.demos)]


def write_model(res: FitResult, path: str | Path) -> Path:
    """The fitted model, as ``hmmr-bullet reproduce --model`` and ``sim --model`` read it."""
    return res.model.save(path)


def _run_words(mode, robot, methods, source, seed) -> str:
    """``"the kinematic run of v_shape.toml (seed 0) on baxter with gmm, hmmr"``."""
    of = f" of {source}" + (f" (seed {seed})" if seed is not None else "") if source else ""
    return f"the {mode} run{of} on {robot} with {', '.join(map(str, methods))}"


def sim_replaced_note(out: Path, res: SimResult) -> str | None:
    """What an existing set in ``out`` held, when this run differs from it (a kinematic or
    partial run replacing a full physics one must not go unnoticed), and what of it goes
    without a successor (a model run has no ``reproduce.*``); read before
    :meth:`SimSet.write` replaces it."""
    previous, setup, methods = out / "sim.json", res.plan.setup, res.plan.request.methods
    notes = []
    old = read_index(previous)
    sc = None if res.plan.reproduction is None else res.plan.reproduction.scenario
    now = (setup.mode, setup.robot.name, tuple(methods), sc.source if sc is not None else res.plan.title, res.plan.seed)
    if old is not None:
        listed = old.get("methods")
        was = (old.get("mode"), old.get("robot"), tuple(listed) if isinstance(listed, list) else (),
               old.get("scenario_file") or old.get("model_file"), old.get("seed"))
        if was != now:
            notes.append(f"replacing {_run_words(*was)} in {previous.parent} by this {_run_words(*now)[4:]}")
    elif any((out / n).exists() or (out / n).is_symlink() for n in SIM_SET if not n.startswith("reproduce.")):
        notes.append(f"replaced the files in {out} that sim writes; they were no run's of this version (no "
                     f"readable {previous.name} beside them)")
    gone = [n for n in SIM_SET if n.startswith("reproduce.") and (out / n).exists()]
    if res.plan.reproduction is None and gone:
        notes.append(f"removed {', '.join(gone)} from {out}: they are not this run's (an earlier sim or reproduce "
                     f"wrote them; a model run has none)")
    return "; ".join(notes) or None


def write_sim(res: SimResult, out: Path) -> list[Path]:
    """``sim.csv`` (one executed run per start and method) and ``sim.json``."""
    plan, setup, wmap = res.plan, res.plan.setup, res.plan.setup.wmap
    methods = plan.request.methods
    sc = None if plan.reproduction is None else plan.reproduction.scenario
    head = header(sc, methods) if sc is not None else {"model_file": plan.title, "methods": list(methods),
                                                       **provenance()}
    meta = {**head, "seed": plan.seed, "robot": setup.robot.name, "mode": setup.mode, "dt_s": setup.dt,
            "physics_rate_hz": None if setup.kinematic else setup.config.sim_rate,
            "workspace": {"centre_m": wmap.centre, "size_m": wmap.size, "scale_m_per_unit": wmap.scale,
                          "axes": list(wmap.axes), "scenario_origin": wmap.origin},
            "pushes": [{"at_s": u.at, "force_n": list(u.force), "duration_s": u.duration}
                       for u in (plan.plans[0].pushes if plan.plans else ())],
            "rows": res.rows, "table1": res.summary, "wall_time_s": res.wall_time_s}
    return [write_csv(out / "sim.csv", res.rows, SIM_COLUMNS), write_json(out / "sim.json", meta)]


#: the entries of a sim run's set, its index (sim.csv) first (:func:`~hmmr_bullet.output.files.swap_in`)
SIM_SET = ("sim.csv", "sim.json", "sim.png", "reproduce.csv", "reproduce.json", "reproduce.png", "trajectories.npz",
           "trajectories")


class SimSet:
    """The files of one sim run, written into a temporary folder inside ``out`` and swapped in
    whole (:data:`SIM_SET`, ``sim.csv`` last) once every one, figures included, is written:
    an interrupted or failed run leaves the last complete set, never a new figure beside old
    numbers. Figures are drawn in ``figures`` (default: here, when asked for).

    Use as a context manager around the run: :meth:`draw_reproduction` can start
    ``reproduce.png`` while the arm runs, :meth:`write` writes the rest and swaps the set in.
    Left on an error, or before :meth:`write`, it stops the pool before the folder is removed
    (a figure still drawing would write into it again)."""

    def __init__(self, out: Path, figures: figure_pool.FigurePool | None = None):
        self.out = Path(out)
        self.figures = figures or figure_pool.FigurePool(0)
        self._stage = staged(self.out, "sim")
        self._tmp: Path | None = None
        self._figures: list[str] = []  # the names of the figures this set drew
        self._written = False

    def __enter__(self) -> "SimSet":
        self._tmp = self._stage.__enter__()
        return self

    def __exit__(self, kind, value, tb) -> None:
        try:
            if kind is not None or (self._figures and not self._written):
                self.figures.abort()  # a figure still drawing would write into the removed folder
        finally:
            self._stage.__exit__(kind, value, tb)

    def _draw(self, figure: str, *args) -> None:
        self._figures.append(args[-1])
        self.figures.draw(figure, *args[:-1], self._tmp / args[-1])

    def draw_reproduction(self, plan: SimPlan) -> None:
        """Start drawing ``reproduce.png`` of a scenario's run (a model run has none)."""
        if plan.reproduction is not None and "reproduce.png" not in self._figures:
            self._draw("reproduce_figure", plan.reproduction, "reproduce.png")

    def write(self, res: SimResult, rate: float = EXPORT_RATE_HZ) -> list[Path]:
        """``sim.png`` (drawn while the rest is written), a scenario run's ``reproduce.*``,
        ``sim.csv``/``.json`` and the executed motion
        (:func:`~hmmr_bullet.output.trajectories.write_trajectories`, joint trajectories at
        ``rate`` Hz); then the set is swapped in, whole (an entry of the old set this run
        does not write goes too). Returns the paths in ``out``, the figures last, the per-run
        trajectory files left out."""
        plan, tmp = res.plan, self._tmp
        self.draw_reproduction(plan)
        name = plan.title if plan.reproduction is None else f"{plan.title}, seed {plan.reproduction.seed}"
        self._draw("sim_figure", name, plan.setup.robot.title, res.runs, "sim.png")
        written = [] if plan.reproduction is None else write_reproduce(plan.reproduction, tmp)
        written += write_sim(res, tmp)
        written += write_trajectories(res.runs, plan.setup.robot, tmp, rate)[:1]
        self.figures.paths()  # every figure written (a figure's error is raised here) before the swap
        self._written = True
        # replaced whole: a model run (no reproduce.*) must not leave an older scenario run's
        # reproduce.* beside its sim.csv (sim_replaced_note says so)
        swap_in(tmp, self.out, SIM_SET)
        return [self.out / p.relative_to(tmp) for p in written] + [self.out / name for name in self._figures]


def write_sim_set(res: SimResult, out: Path, rate: float = EXPORT_RATE_HZ,
                  figures: figure_pool.FigurePool | None = None) -> list[Path]:
    """Every file of a sim run, in one call: :meth:`SimSet.write` of a fresh :class:`SimSet`."""
    with SimSet(out, figures) as files:
        return files.write(res, rate)
