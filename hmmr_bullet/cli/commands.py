"""Every command of ``hmmr-bullet``: read the arguments, run the experiment, write the files,
print the tables. Bad input is raised as :class:`~hmmr_bullet.errors.HmmrError` and printed
by :func:`hmmr_bullet.cli.main` as one line."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..core.activation import methods as registered_methods
from ..core.model import TrajectoryModel
from ..core.rollout import max_time_step
from ..data.files import load_demonstrations
from ..errors import DataError, HmmrError, MissingExtraError
from ..experiments.reproduce import run_reproduce, summarise
from ..experiments.sweep import summarise_sweep, sweep_switch_points
from ..scenario import Scenario, shipped_scenarios
from .terminal import (MODEL_TABLE, REPRODUCE_TABLE, SIM_TABLE, SUMMARY_TABLE, SWEEP_TABLE, TABLE1,
                       format_table)


def setup(args):
    """The scenario, output directory and methods every scenario command starts from."""
    sc = Scenario.load(args.scenario)
    out = Path(args.out) if args.out else Path("results") / sc.name
    return sc, out, args.method or list(registered_methods())


def _seeds(args, sc) -> list[int]:
    first = sc.seed if args.seed is None else args.seed
    return list(range(first, first + args.seeds))


def _wrote(paths) -> str:
    return ", ".join(str(p) for p in paths)


def cmd_reproduce(args) -> int:
    """``reproduce``: fit on a scenario and reproduce from its starts (or ``--model``)."""
    from ..output.figures import reproduce_figure
    from ..output.runs import write_reproduce

    if (args.scenario is None) == (args.model is None):
        raise HmmrError("reproduce needs exactly one of a scenario or --model FILE")
    if args.model is not None:
        return _reproduce_model(args)
    if args.start is not None or args.steps is not None:
        raise HmmrError("--start and --steps go with --model; a scenario brings its own start points")
    sc, out, methods = setup(args)
    res = run_reproduce(sc, methods, seed=args.seed)
    written = write_reproduce(res, out)
    png = reproduce_figure(res, out / "reproduce.png")
    rep = res.model.fit_report_
    print(f"{sc.name}: seed {res.seed}, {len(res.demos.positions)} demonstrations, "
          f"{rep.n_states_kept}/{rep.n_states_fitted} states, EM {rep.n_iter} iterations "
          f"({rep.stopped}), fit {res.timings['m4_fit_s']:.2f} s")
    print(format_table(res.rows, REPRODUCE_TABLE))
    print(f"wrote {_wrote(written + [png])}")
    return 0


def _reproduce_model(args) -> int:
    """``reproduce --model``: roll a saved model out from one start point with each method."""
    from ..output.figures import model_figure
    from ..output.files import write_csv

    if args.seed is not None:
        raise HmmrError("--seed has no effect with --model (the model is already fitted)")
    if args.start is None:
        raise HmmrError("--model needs --start X Y [Z], the start point")
    model = TrajectoryModel.load(args.model)
    D = model.n_dim_
    if len(args.start) != D:
        raise DataError(f"--start: {len(args.start)} coordinates, but {args.model} is a {D}-D model")
    out = Path(args.out) if args.out else Path("results") / "model"
    start = np.array(args.start, dtype=float)
    xs, vs = [f"x{j}" for j in range(D)], [f"v{j}" for j in range(D)]
    rows, table = [], []
    rollouts = {}
    for method in dict.fromkeys(args.method or registered_methods()):
        roll = rollouts[method] = model.reproduce(start, method=method, n_steps=args.steps)
        x, v = roll.x[0], roll.xdot[0]  # (T, D): one start point
        for k, t in enumerate(roll.t):
            rows.append({"method": method, "step": k, "t": float(t), **dict(zip(xs, x[k])), **dict(zip(vs, v[k]))})
        table.append({"method": method, "final": _point(x[-1]), "steps": len(x),
                      "fallback_steps": int(roll.fallback_steps[0])})
    path = write_csv(out / "trajectory.csv", rows, ["method", "step", "t", *xs, *vs])
    png = model_figure(model, rollouts, out / "trajectory.png", f"{args.model}: reproductions from {_point(start)}")
    print(f"{args.model}: {D}-D, {model.n_states_} states, dt {model.dt_:.4g} s; start {_point(start)}")
    print(format_table(table, MODEL_TABLE))
    print(f"wrote {path}, {png}")
    return 0


def _point(x) -> str:
    return "(" + ", ".join(f"{c:.3f}" for c in x) + ")"


def cmd_fit(args) -> int:
    """``fit``: fit the HMM on the user's demonstration files and save the model."""
    demos = load_demonstrations(args.demos, dt=args.dt, columns=args.columns, resample=not args.no_resample)
    limit = max_time_step()  # with the default gains
    if demos.dt >= limit:
        raise DataError(f"{args.demos}: time step {demos.dt:.4g} s is too coarse to reproduce with the default "
                        f"gains (needs < {limit:.2g} s); resample finer, e.g. --dt {limit / 2:.2g}")
    # velocities from the resampled positions by the model's own Savitzky-Golay differentiator
    # (the same numbers load_demonstrations gives), so the fit report says how they were made
    model = TrajectoryModel(args.n_states, random_state=args.seed, velocity_window=args.velocity_window).fit(
        demos.positions, demos.dt, labels=demos.labels)
    path = model.save(args.out)
    rep = model.fit_report_
    print(f"{args.demos}: {len(demos.positions)} demonstrations, {len(demos.type_names)} types "
          f"({', '.join(demos.type_names)}), {sum(len(x) for x in demos.positions)} samples at dt {demos.dt:.4g} s; "
          f"{rep.n_states_kept}/{rep.n_states_fitted} states kept, EM {rep.n_iter} iterations ({rep.stopped}); "
          f"wrote {path}")
    return 0


def cmd_compare(args) -> int:
    """``compare``: reproduce over several seeds and summarise per start and method."""
    from ..output.runs import write_compare

    sc, out, methods = setup(args)
    seeds = _seeds(args, sc)
    rows, fits = [], []
    for seed in seeds:
        res = run_reproduce(sc, methods, seed=seed)
        rows.extend({**r, "seed": seed} for r in res.rows)
        fits.append({"seed": seed, **res.model.fit_report_.as_dict()})
    summary = summarise(rows)
    written = write_compare(sc, methods, seeds, rows, summary, fits, out)
    print(f"{sc.name}: {len(seeds)} seeds ({seeds[0]}..{seeds[-1]}), demonstrations and EM re-drawn per seed")
    print(format_table(summary, SUMMARY_TABLE))
    print(f"wrote {_wrote(written)}")
    return 0


def cmd_sweep(args) -> int:
    """``sweep``: where along the scenario's ``[sweep]`` line does the produced type change?"""
    from ..output.runs import write_sweep

    sc, out, methods = setup(args)
    seeds = _seeds(args, sc)
    rows = sweep_switch_points(sc, methods, seeds)
    summary = summarise_sweep(rows, methods)
    written = write_sweep(sc, methods, seeds, rows, summary, out)
    sw = sc.sweep
    print(f"{sc.name}: start coordinate {'xyz'[sw.axis]} swept {sw.first}..{sw.last} step {sw.step} "
          f"from '{sw.base}', {len(seeds)} seeds")
    print(format_table(summary, SWEEP_TABLE))
    print(f"wrote {_wrote(written)}")
    return 0


def cmd_sim(args) -> int:
    """``sim``: reproduce, then execute each path on the simulated arm."""
    from ..experiments.sim import execute_all, table1, workspace_map
    from ..output.figures import reproduce_figure, sim_figure
    from ..output.runs import write_reproduce, write_sim

    t_start = time.perf_counter()
    sc, out, methods = setup(args)
    wmap = workspace_map(sc)
    res = run_reproduce(sc, methods, seed=args.seed)
    write_reproduce(res, out)  # the reproduction this run executed, so the robot figures trace to it
    kinematic = True if args.kinematic else None
    rows, runs = execute_all(res, wmap, gui=args.gui, kinematic=kinematic, video=args.video)
    summary = table1(rows)
    mode = "kinematic" if (kinematic or sc.robot.kinematic) else "physics"
    written = write_sim(sc, methods, res.seed, mode, wmap, rows, summary, time.perf_counter() - t_start, out)
    png = sim_figure(sc, runs, out / "sim.png")
    reproduce_figure(res, out / "reproduce.png")
    print(f"{sc.name}: seed {res.seed}, {sc.robot.arm} arm, {wmap.scale:.4f} m per unit, "
          f"dt {sc.tau * sc.robot.time_scale:.3f} s per point")
    print(format_table(rows, SIM_TABLE))
    print("\nTable 1 (end-effector RMS against the expected trajectory of the type produced; the paper's figure "
          "is the unbiased start, per coordinate):")
    print(format_table(summary, TABLE1))
    n_out = sum(r["outside_box"] for r in rows)
    n_fail = sum(r["ik_failures"] for r in rows)
    if n_out or n_fail:
        print(f"note: {n_out} commanded points left the workspace box, {n_fail} targets were unreachable (IK)")
    if args.video:
        print(f"wrote video {args.video}")
    print(f"wrote {_wrote(written + [png])} ({time.perf_counter() - t_start:.1f} s)")
    return 0


def cmd_table(args) -> int:
    """``table``: every scenario x method over seeds -> REPORT.md, CSVs and figures."""
    from ..experiments.table import TableConfig, default_workers, run_table
    from ..output.report import render_verdicts
    from ..output.report_set import write_table

    methods = tuple(dict.fromkeys(args.method)) if args.method else registered_methods()
    first = 0 if args.seed is None else args.seed
    if args.seeds < 1:
        raise DataError(f"--seeds: expected at least 1, got {args.seeds}")
    if args.workers is not None and args.workers < 1:
        raise DataError(f"--workers: expected at least 1, got {args.workers}")
    if first < 0:
        raise DataError(f"--seed: expected an integer >= 0, got {first}")
    cfg = TableConfig(scenarios=tuple(dict.fromkeys(args.scenario or ())), methods=methods,
                      seeds=tuple(range(first, first + args.seeds)), grid=args.grid, sweep_step=args.sweep_step,
                      sim=args.sim)
    workers = args.workers or default_workers()
    out = Path(args.out or "results")
    res = run_table(cfg, workers=workers, progress=not args.no_progress)
    path, figures = write_table(res, out)
    print(f"{len(res.scenarios)} scenarios x {len(methods)} methods x {len(cfg.seeds)} seeds, "
          f"{workers} worker(s), {res.wall_time_s:.1f} s")
    for note in res.notes:
        print(f"note: {note}")
    for v in render_verdicts(res):
        print(f"- {v.replace('**', '')}")
    print(f"wrote {path}, CSVs and report.json beside it, {len(figures)} figures in {out / 'figures'}")
    return 0


def cmd_list(args) -> int:
    """``list``: the shipped scenarios."""
    for p in shipped_scenarios():
        try:
            sc = Scenario.load(p)
        except MissingExtraError as e:  # list the others all the same
            print(f"{p.stem:20s} unavailable: {e}")
            continue
        print(f"{p.stem:20s} {sc.dim}-D, {len(sc.types)} types, {len(sc.starts)} starts: {sc.description}")
    return 0
