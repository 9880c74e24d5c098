"""Every command of ``hmmr-bullet``: read the arguments, run the experiment, write the files,
print the tables. Bad input is raised as :class:`~hmmr_bullet.errors.HmmrError` and printed
by :func:`hmmr_bullet.cli.main` as one line."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

from ..core.activation import methods as registered_methods
from ..core.model import TrajectoryModel
from ..core.rollout import max_time_step
from ..data.files import load_demonstrations
from ..errors import DataError, HmmrError, MissingExtraError
from ..limits import MAX_SEED
from ..experiments.reproduce import run_reproduce, summarise
from ..experiments.sweep import summarise_sweep, sweep_switch_points
from ..scenario import Scenario, shipped_scenarios
from .terminal import (MODEL_TABLE, REPRODUCE_TABLE, ROBOTS_TABLE, SIM_TABLE, SUMMARY_TABLE, SWEEP_TABLE,
                       TABLE1, format_table)


def setup(args):
    """The scenario, output directory and methods every scenario command starts from."""
    if args.scenario is None:
        raise HmmrError("a scenario name or .toml path is needed")
    sc = Scenario.load(args.scenario)
    out = Path(args.out) if args.out else Path("results") / sc.name
    return sc, out, args.method or list(registered_methods())


def _seeds(args, sc) -> list[int]:
    first = sc.seed if args.seed is None else args.seed
    if first + args.seeds - 1 > MAX_SEED:
        raise DataError(f"--seed {first} with --seeds {args.seeds}: seeds up to {MAX_SEED} (below 2^32)")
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
    if args.start is not None or args.steps is not None or args.demos is not None:
        raise HmmrError("--start, --steps and --demos go with --model; a scenario brings its own")
    sc, out, methods = setup(args)
    res = run_reproduce(sc, methods, seed=args.seed)
    written = write_reproduce(res, out)
    png = reproduce_figure(res, out / "reproduce.png")
    rep = res.model.fit_report_
    print(f"{sc.name}: seed {res.seed}, {len(res.demos.positions)} demonstrations, "
          f"{rep.n_states_kept}/{rep.n_states_fitted} states, EM {rep.n_iter} iterations "
          f"({rep.stopped}), fit {res.timings['m4_fit_s']:.2f} s")
    print(format_table(res.rows, REPRODUCE_TABLE))
    _note_far(res.rows, sc)
    print(f"wrote {_wrote(written + [png])}")
    return 0


FAR = 10.0  # a run that ends this many scenario extents from its goal is not a reproduction


def _note_far(rows: list[dict], sc) -> None:
    """Say so when a run ended far from every goal (a start far from the data): its numbers
    are finite but say nothing about the method."""
    far = [r for r in rows if r["completion"] > FAR * sc.extent]
    if far:
        print(f"note: {len(far)} run(s) ended more than {FAR:g}x the scenario's size from the goal "
              f"(e.g. {far[0]['method']} from {far[0]['start']}); is the start far from the demonstrations?")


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
    names = list(getattr(model, "columns_", None) or [f"x{j}" for j in range(D)])
    xs, vs = names, [f"v_{n}" if getattr(model, "columns_", None) else f"v{j}" for j, n in enumerate(names)]
    types = getattr(model, "type_names_", None)
    rows, table = [], []
    rollouts = {}
    for method in dict.fromkeys(args.method or registered_methods()):
        roll = rollouts[method] = model.reproduce(start, method=method, n_steps=args.steps)
        x, v = roll.x[0], roll.xdot[0]  # (T, D): one start point
        for k, t in enumerate(roll.t):
            rows.append({"method": method, "step": k, "t": float(t), **dict(zip(xs, x[k])), **dict(zip(vs, v[k]))})
        produced = None
        if model.state_types_ is not None:  # the type holding most of the GMR weights along the run
            k = int((roll.h[0] @ model.state_types_).mean(axis=0).argmax())
            produced = types[k] if types is not None else f"type {k}"
        table.append({"method": method, "type": produced, "final": _point(x[-1]), "steps": len(x),
                      "fallback_steps": int(roll.fallback_steps[0])})
    demos = None
    if args.demos is not None:
        demos = load_demonstrations(args.demos, dt=model.dt_, columns=",".join(names) if getattr(model, "columns_", None) else None)
    path = write_csv(out / "trajectory.csv", rows, ["method", "step", "t", *xs, *vs])
    png = model_figure(model, rollouts, out / "trajectory.png", f"{args.model}: reproductions from {_point(start)}",
                       demos=demos)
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
    model.columns_, model.type_names_ = demos.columns, demos.type_names  # kept in the file, for the results
    path = model.save(args.out)
    rep = model.fit_report_
    counts = np.bincount(demos.labels, minlength=len(demos.type_names))
    for name, n in zip(demos.type_names, counts):
        if n < 2:
            print(f"note: type '{name}' has a single demonstration; the HMM learns a type's variability from "
                  f"several (give at least two per type)")
    print(f"{args.demos}: {len(demos.positions)} demonstrations, {len(demos.type_names)} types "
          f"({', '.join(demos.type_names)}), {sum(len(x) for x in demos.positions)} samples at dt {demos.dt:.4g} s; "
          f"{rep.n_states_kept}/{rep.n_states_fitted} states kept, EM {rep.n_iter} iterations ({rep.stopped}); "
          f"wrote {path}")
    return 0


def _bar(total: int, desc: str, args):
    """A tqdm bar on a terminal (none in a pipe, none with --no-progress)."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="seed", leave=False,
                disable=True if getattr(args, "no_progress", False) else None)


def cmd_compare(args) -> int:
    """``compare``: reproduce over several seeds and summarise per start and method."""
    from ..output.figures import compare_figure
    from ..output.runs import write_compare

    sc, out, methods = setup(args)
    seeds = _seeds(args, sc)
    rows, fits = [], []
    with _bar(len(seeds), f"compare {sc.name}", args) as bar:
        for seed in seeds:
            res = run_reproduce(sc, methods, seed=seed)
            rows.extend({**r, "seed": seed} for r in res.rows)
            fits.append({"seed": seed, **res.model.fit_report_.as_dict()})
            bar.update()
    summary = summarise(rows)
    written = write_compare(sc, methods, seeds, rows, summary, fits, out)
    written.append(compare_figure(sc, summary, out / "compare.png"))
    print(f"{sc.name}: {len(seeds)} seeds ({seeds[0]}..{seeds[-1]}), demonstrations and EM re-drawn per seed")
    print(format_table(summary, SUMMARY_TABLE))
    _note_far(rows, sc)
    print(f"wrote {_wrote(written)}")
    return 0


def cmd_sweep(args) -> int:
    """``sweep``: where along the scenario's ``[sweep]`` line does the produced type change?"""
    from ..experiments import paper
    from ..output.figures import switch_point_figure
    from ..output.runs import write_sweep

    sc, out, methods = setup(args)
    if sc.sweep is None:
        raise HmmrError(f"{sc.source}: no [sweep] table: add one to sweep start points")
    seeds = _seeds(args, sc)
    with _bar(len(seeds), f"sweep {sc.name}", args) as bar:
        rows, types = sweep_switch_points(sc, methods, seeds, progress=bar.update)
    summary = summarise_sweep(rows, methods)
    written = write_sweep(sc, methods, seeds, rows, summary, out)
    values, _ = sc.sweep_starts()
    written.append(switch_point_figure(sc, values, types, seeds,
                                       paper.SWITCH_AT if sc.experiments.paper_switch_point else {},
                                       out / "sweep.png"))
    sw = sc.sweep
    print(f"{sc.name}: start coordinate {'xyz'[sw.axis]} swept {sw.first}..{sw.last} step {sw.step} "
          f"from '{sw.base}', {len(seeds)} seeds")
    print(format_table(summary, SWEEP_TABLE))
    print(f"wrote {_wrote(written)}")
    return 0


def _robot_config(sc, args):
    """The ``[robot]`` table of the run: the scenario's (or the defaults, for a model) with
    the command line's box, scale and plane on top."""
    import dataclasses

    from ..scenario.config import RobotConfig, build, table_defaults

    base = sc.robot if sc is not None else build(RobotConfig, table_defaults("robot"))
    changes = {k: v for k, v in (("workspace_centre", args.workspace_centre), ("workspace_size", args.workspace_size),
                                 ("scale", args.scale), ("plane", args.plane)) if v is not None}
    if args.robot is not None and sc is None:
        changes["model"] = args.robot
    for key in ("workspace_centre", "workspace_size"):  # bounded by the parser
        if key in changes:
            changes[key] = tuple(changes[key])
    return dataclasses.replace(base, **changes)


def _model_plans(args):
    """``sim --model``: the saved model's reproductions from each ``--start``, as plans."""
    from ..experiments.sim import Plan

    if args.seed is not None:
        raise HmmrError("--seed has no effect with --model (the model is already fitted)")
    if not args.start:
        raise HmmrError("--model needs at least one --start X Y [Z]")
    model = TrajectoryModel.load(args.model)
    D = model.n_dim_
    for st in args.start:
        if len(st) != D:
            raise DataError(f"--start {' '.join(f'{v:g}' for v in st)}: {len(st)} coordinates, "
                            f"but {args.model} is a {D}-D model")
    starts = np.array(args.start, dtype=float)
    plans, rollouts = [], {}
    for method in dict.fromkeys(args.method or registered_methods()):
        roll = rollouts[method] = model.reproduce(starts, method=method, n_steps=args.steps, record_h=False)
        for n in range(len(starts)):
            plans.append(Plan(f"start{n}", method, "-", "-", roll.x[n]))
    return model, starts, plans


def cmd_sim(args) -> int:
    """``sim``: reproduce, then execute each path on a simulated arm and export the motion."""
    from ..experiments.sim import robot_setup, scenario_plans
    from ..experiments.workers import default_workers
    from ..output.figure_pool import FigurePool

    t_start = time.perf_counter()
    if (args.scenario is None) == (args.model is None):
        raise HmmrError("sim needs exactly one of a scenario or --model FILE")
    if args.gui and sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                             or os.environ.get("WAYLAND_DISPLAY")):
        raise HmmrError("--gui needs a display, and DISPLAY is not set: run without --gui (headless), "
                        "or under xvfb-run")
    workers = args.workers or default_workers()
    # the figures are drawn in one forked process, started once the inputs are read: it loads
    # matplotlib while the model is fitted, then draws while the arm runs and the files are written
    figure_processes = 1 if workers > 1 else 0
    if args.model is not None:
        model, starts, plans = _model_plans(args)
        methods = list(dict.fromkeys(args.method or registered_methods()))
        config = _robot_config(None, args)
        # the box holds the state centres and the start points
        setup_ = robot_setup(config, [model.means_[:, :model.n_dim_], starts], model.dt_,
                             kinematic=True if args.kinematic else None, source=str(args.model))
        out = Path(args.out) if args.out else Path("results") / f"model-{setup_.robot.name}"
        with FigurePool(figure_processes) as figures:
            return _sim(args, figures, None, None, methods, setup_, plans, out, Path(args.model).name, workers,
                        t_start)
    if args.start is not None or args.steps is not None:
        raise HmmrError("--start and --steps go with --model; a scenario brings its own start points")
    sc, _, methods = setup(args)
    config = _robot_config(sc, args)
    setup_ = robot_setup(config, [t.dense(500) for t in sc.types], sc.tau, robot=args.robot,
                         kinematic=True if args.kinematic else None, source=sc.source)
    own = setup_.robot.name in (config.model, f"{config.model}_right")
    out = Path(args.out) if args.out else Path("results") / (sc.name if own else f"{sc.name}-{setup_.robot.name}")
    with FigurePool(figure_processes) as figures:
        res = run_reproduce(sc, methods, seed=args.seed)
        return _sim(args, figures, sc, res, methods, setup_, scenario_plans(res), out, sc.name, workers, t_start)


def _sim(args, figures, sc, res, methods, setup_, plans, out: Path, title: str, workers: int, t_start: float) -> int:
    """The rest of :func:`cmd_sim`: execute ``plans`` on the arm, draw, write and report
    (``sc``, ``res``: the scenario and its reproduction, None for a ``--model`` run)."""
    from tqdm import tqdm

    from ..experiments.sim import execute_plans, table1
    from ..output.runs import write_reproduce, write_sim
    from ..output.trajectories import write_trajectories

    seed = None if res is None else res.seed
    if res is not None:
        figures.draw("reproduce_figure", res, out / "reproduce.png")
    with tqdm(total=len(plans), desc=f"sim {setup_.robot.name}", unit="run", leave=False,
              disable=True if args.no_progress else None) as bar:
        runs = execute_plans(setup_, plans, gui=args.gui, video=args.video, progress=bar.update, title=title,
                             workers=workers)
    figures.draw("sim_figure", title, setup_.robot.title, runs, out / "sim.png")
    rows = [r.row() for r in runs]
    summary = table1(rows)
    _note_replaced(out / "sim.json", setup_.mode, setup_.robot.name, methods)
    written = []
    if res is not None:
        written += write_reproduce(res, out)  # the reproduction this run executed
    written += write_sim(sc, methods, seed, setup_, rows, summary, time.perf_counter() - t_start, out,
                         source=title)
    written += write_trajectories(runs, setup_.robot, out, args.rate)[:1]
    *repro, png = figures.paths()
    written += repro
    print(f"{title}: {'seed ' + str(seed) + ', ' if seed is not None else ''}{setup_.robot.title}, "
          f"{setup_.mode}, {setup_.wmap.scale:.4f} m per unit, dt {setup_.dt:.3f} s per point")
    print(format_table(rows, SIM_TABLE))
    if res is not None:
        print("\nTable 1 (end-effector RMS against the expected trajectory of the type produced; the paper's "
              "figure is the unbiased start, per coordinate):")
        print(format_table(summary, TABLE1))
    n_out = sum(r["outside_box"] for r in rows)
    n_fail = sum(r["ik_failures"] for r in rows)
    if n_out or n_fail:
        print(f"note: {n_out} commanded points left the workspace box, {n_fail} targets were unreachable (IK)")
    if args.video:
        from ..experiments.sim import video_paths

        print(f"wrote videos {_wrote(video_paths(args.video, (r.plan.method for r in runs)))} (one per method)")
    print(f"wrote {_wrote(written + [png])}, and per run trajectories/<method>__<start>.csv and .json "
          f"(JointTrajectory at {args.rate:g} Hz) ({time.perf_counter() - t_start:.1f} s)")
    return 0


def _note_replaced(previous: Path, mode: str, robot: str, methods) -> None:
    """Say what an existing ``sim.json`` in the output folder held when this run differs from
    it (a kinematic or partial run replacing a full physics one must not go unnoticed)."""
    import json

    try:
        old = json.loads(previous.read_text())
    except (OSError, ValueError):
        return
    was = (old.get("mode"), old.get("robot"), tuple(old.get("methods", ())))
    if was != (mode, robot, tuple(methods)):
        print(f"note: replacing the {was[0]} run of {was[1]} with {len(was[2])} method(s) in {previous.parent} "
              f"by this {mode} run with {len(methods)}")


def cmd_robots(args) -> int:
    """``robots``: the arms, their joints, end effector and default workspace box."""
    from ..robot.description import ROBOTS, robot_names

    rows = []
    for name in robot_names():
        d = ROBOTS[name]
        c, z = d.workspace_centre, d.workspace_size
        rows.append({"name": name, "title": d.title, "joints": len(d.joints), "ee": d.ee_link,
                     "box": f"centre ({c[0]:.2f}, {c[1]:.2f}, {c[2]:.2f}) size {z[0]:.2f} x {z[1]:.2f} x {z[2]:.2f}",
                     "urdf": d.urdf})
    print(format_table(rows, ROBOTS_TABLE))
    print("Baxter's right arm: [robot] arm = \"right\" (its box mirrored in y).")
    return 0


def cmd_table(args) -> int:
    """``table``: every scenario x method over seeds -> REPORT.md, CSVs and figures."""
    from ..experiments.table import TableConfig, default_workers, run_table
    from ..output.report import render_verdicts
    from ..output.figure_pool import FigurePool
    from ..output.report_set import job_with_figures, write_table

    methods = tuple(dict.fromkeys(args.method)) if args.method else registered_methods()
    first = 0 if args.seed is None else args.seed
    if first + args.seeds - 1 > MAX_SEED:
        raise DataError(f"--seed {first} with --seeds {args.seeds}: seeds up to {MAX_SEED} (below 2^32)")
    cfg = TableConfig(scenarios=tuple(dict.fromkeys(args.scenario or ())), methods=methods,
                      seeds=tuple(range(first, first + args.seeds)), grid=args.grid, sweep_step=args.sweep_step,
                      sim=args.sim)
    workers = args.workers or default_workers()
    out = Path(args.out or "results")
    res = run_table(cfg, workers=workers, progress=not args.no_progress, scheduler=args.scheduler,
                    job=job_with_figures)
    # the figures that need every seed, two at a time while the files are written (matplotlib
    # is loaded here already: the processes are ready at once)
    with FigurePool(2 if workers > 1 else 0) as pool:
        path, figures = write_table(res, out, pool=pool)
    where = f"Dask {args.scheduler}" if args.scheduler else f"{workers} worker(s)"
    print(f"{len(res.scenarios)} scenarios x {len(methods)} methods x {len(cfg.seeds)} seeds, "
          f"{where}, {res.wall_time_s:.1f} s")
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
