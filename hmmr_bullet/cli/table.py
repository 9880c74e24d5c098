"""``table``: every scenario x method over seeds -> REPORT.md, CSVs and figures."""

from __future__ import annotations

from pathlib import Path

from ..experiments.table import TableConfig, TableResult, plan_table, run_jobs
from ..errors import HmmrError
from ..processes import default_workers
from ..output.figure_pool import FigurePool
from ..output.report import render_verdicts
from ..output.report_set import TABLE_FILES, JobFigures, write_table
from .common import chosen_methods, hold, replacing, seed_range


def cmd_table(args) -> int:
    """``table``: run the jobs, drawing each scenario's first-seed figures as its job ends,
    then write the set (the figures that need every seed drawn meanwhile) and print the verdicts."""
    cfg = TableConfig(scenarios=tuple(dict.fromkeys(args.scenario or ())), methods=chosen_methods(args),
                      seeds=seed_range(args, 0), grid=args.grid, sweep_step=args.sweep_step, sim=args.sim,
                      perturbation=not args.no_perturbation,
                      **({} if args.sweep_seeds is None else {"sweep_seeds": args.sweep_seeds}))
    if args.scheduler not in (None, "local") and args.workers is not None:
        raise HmmrError(f"--workers sets this machine's processes (or --scheduler local's); the workers of "
                        f"{args.scheduler or repr(args.scheduler)} are its own: leave --workers out")
    workers = args.workers or default_workers()
    out = Path(args.out or "results")
    plan = plan_table(cfg)  # every scenario read and checked before a process is started
    if args.sweep_seeds is not None and args.sweep_seeds < len(cfg.seeds):
        print(f"note: the [sweep] lines run over the table's {len(cfg.seeds)} seeds (--sweep-seeds "
              f"{args.sweep_seeds} adds none)")
    hold(args, out)
    # two drawing processes (with more than one worker): the first seeds' figures while the
    # other jobs run, then the figures that need every seed while the files are written
    with FigurePool(2 if workers > 1 else 0) as pool, JobFigures(pool, out) as early:
        res = run_jobs(plan, workers=workers, progress=not args.no_progress, scheduler=args.scheduler,
                       on_job=early.add)
        replaced = replacing(out, TABLE_FILES, index="report.json")
        path, figures = write_table(res, out, pool=pool, drawn=early.paths)
    print_table(res, args.scheduler, workers)
    replaced()
    print(f"wrote {path}, CSVs and report.json beside it, {len(figures)} figures in {out / 'figures'}")
    return 0


def print_table(res: TableResult, scheduler: str | None, workers: int) -> None:
    """The table's size, where it ran, its notes and verdicts."""
    cfg = res.config
    where = f"Dask {scheduler}" if scheduler else f"{workers} worker(s)"
    print(f"{len(res.scenarios)} scenarios x {len(cfg.methods)} methods x {len(cfg.seeds)} seeds, "
          f"{where}, {res.wall_time_s:.1f} s")
    for note in res.notes:
        print(f"note: {note}")
    for v in render_verdicts(res):
        print(f"- {v.replace('**', '')}")
