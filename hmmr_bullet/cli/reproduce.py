"""``reproduce``, ``compare``, ``sweep`` and ``fit``: read the flags into a request, run the
experiment, write its files, print its table."""

from __future__ import annotations

from pathlib import Path

from ..atomic import write_problem
from ..core.features import HELD_RTOL
from ..core.controller import max_time_step
from ..errors import OutputError
from ..experiments.fit import FitRequest, fit_files, reads
from ..experiments.reproduce import ModelRequest, run_compare, run_model, run_reproduce
from ..experiments.sweep import run_sweep
from ..output.runs import (COMPARE_FILES, MODEL_RUN_FILES, REPRODUCE_FILES, SWEEP_FILES, format_point, write_compare,
                           write_model, write_model_run, write_reproduce_set, write_sweep)
from .common import (chosen_methods, load_scenario, note_bound, note_far, note_off_states, out_dir, progress_bar,
                     replacing, scenario_or_model, seed_range, wrote)
from .terminal import MODEL_TABLE, REPRODUCE_TABLE, SUMMARY_TABLE, SWEEP_TABLE, format_table


def cmd_reproduce(args) -> int:
    """``reproduce``: fit on a scenario and reproduce from its starts (or ``--model``)."""
    sc, model = scenario_or_model(args, ("--start", "--steps", "--demos"))
    if model is not None:
        return reproduce_model(args, model)
    out = out_dir(args, sc.name)
    res = run_reproduce(sc, chosen_methods(args), seed=args.seed)
    replaced = replacing(out, REPRODUCE_FILES)
    written = write_reproduce_set(res, out)
    rep = res.model.fit_report_
    print(f"{sc.name}: seed {res.seed}, {len(res.demos.positions)} demonstrations, "
          f"{rep.n_states_kept}/{rep.n_states_fitted} states, EM {rep.n_iter} iterations "
          f"({rep.stopped}), fit {res.timings['m4_fit_s']:.2f} s")
    print(format_table(res.rows, REPRODUCE_TABLE))
    note_far(res.rows, sc)
    note_bound(res.rows, "reproduce.csv")
    replaced()
    print(f"wrote {wrote(written)}")
    return 0


def reproduce_model(args, request: ModelRequest) -> int:
    """``reproduce --model``: roll a saved model out from one start point with each method."""
    out = out_dir(args, "model")
    res = run_model(request, chosen_methods(args))
    replaced = replacing(out, MODEL_RUN_FILES)
    written = write_model_run(res, out)
    m = res.model
    axes = f" ({', '.join(res.columns)})" if res.columns else ""  # --start follows the files' column order
    print(f"{request.path}: {m.n_dim_}-D{axes}, {m.n_states_} states, dt {m.dt_:.4g} s; "
          f"start {format_point(res.starts[0])}")
    rows = res.summary()
    print(format_table([{**r, "final": format_point(r["final"])} for r in rows], MODEL_TABLE))
    note_off_states(rows)
    note_bound(rows, "the table above")
    replaced()
    print(f"wrote {wrote(written)}")
    return 0


def _over_seeds(args, command: str, run):
    """The scenario, its seeds, its output folder (locked) and ``run(scenario, methods, seeds,
    progress=...)``'s result, under a progress bar of seeds (``compare`` and ``sweep``)."""
    sc = load_scenario(args.scenario)
    seeds = seed_range(args, sc.seed)
    out = out_dir(args, sc.name)
    with progress_bar(args, len(seeds), f"{command} {sc.name}", "seed") as bar:
        res = run(sc, chosen_methods(args), seeds, progress=bar.update)
    return sc, seeds, out, res


def cmd_compare(args) -> int:
    """``compare``: reproduce over several seeds and summarise per start and method."""
    sc, seeds, out, res = _over_seeds(args, "compare", run_compare)
    replaced = replacing(out, COMPARE_FILES)
    written = write_compare(res, out)
    print(f"{sc.name}: {len(seeds)} seeds ({seeds[0]}..{seeds[-1]}), demonstrations and EM re-drawn per seed")
    print(format_table(res.summary, SUMMARY_TABLE))
    note_far(res.rows, sc)
    note_bound(res.rows, "compare.csv")
    replaced()
    print(f"wrote {wrote(written)}")
    return 0


def cmd_sweep(args) -> int:
    """``sweep``: where along the scenario's ``[sweep]`` line does the produced type change?"""
    sc, seeds, out, res = _over_seeds(args, "sweep", run_sweep)
    replaced = replacing(out, SWEEP_FILES)
    written = write_sweep(res, out)
    sw = sc.sweep
    print(f"{sc.name}: start coordinate {'xyz'[sw.axis]} swept {sw.first}..{sw.last} step {sw.step} "
          f"from '{sw.base}', {len(seeds)} seeds")
    print(format_table(res.summary, SWEEP_TABLE))
    replaced()
    print(f"wrote {wrote(written)}")
    return 0


def cmd_fit(args) -> int:
    """``fit``: fit the HMM on the user's demonstration files and save the model."""
    out = Path(args.out)
    if out.is_dir():  # before the fit, not after it
        raise OutputError(f"--out {out}: a folder; give the model's file, e.g. {out / 'model.npz'}")
    problem = write_problem(out)
    if problem:
        raise OutputError(f"{out}: cannot write ({problem})")
    request = FitRequest(args.demos, n_states=args.n_states, n_init=args.n_init, seed=args.seed, dt=args.dt,
                         columns=args.columns, velocity_window=args.velocity_window, resample=not args.no_resample,
                         topic=args.topic, robot=args.robot, arm=args.arm, urdf=args.urdf, ee_link=args.ee_link,
                         frame=args.frame, split_gap=args.split_gap)
    if reads(request, out):
        raise OutputError(f"--out {out}: a recording of --demos {args.demos}; the model would be written over it: "
                          "write it elsewhere")
    replaced = out.exists() or out.is_symlink()
    res = fit_files(request)
    path = write_model(res, args.out)
    demos, rep = res.demos, res.model.fit_report_
    unread = res.unread
    if unread:
        kinds = ".csv, .npy, .npz or a bag" if args.topic else ".csv, .npy or .npz"
        print(f"note: {len(unread)} file(s) beside the demonstrations not read (not {kinds}): "
              f"{', '.join(f.name for f in unread[:3])}{', ...' if len(unread) > 3 else ''}")
    for name in res.single_types:
        print(f"note: type '{name}' has a single demonstration; the HMM learns a type's variability from "
              f"several (give at least two per type)")
    for name in rep.held(demos.columns or [f"x{j}" for j in range(res.model.n_dim_)]):
        print(f"note: the recordings barely move along {name} (at most {HELD_RTOL:.0%} of their motion's spread): "
              f"learned as held, so it does not decide the type (docs/algorithm.md section 2)")
    print(f"{args.demos}: {len(demos.positions)} demonstrations, {len(demos.type_names)} types "
          f"({', '.join(demos.type_names)}), {sum(len(x) for x in demos.positions)} samples at dt {demos.dt:.4g} s; "
          f"{rep.n_states_kept}/{rep.n_states_fitted} states kept, EM {rep.n_iter} iterations ({rep.stopped})"
          f"{f', the best of {len(rep.restarts)} runs' if len(rep.restarts) > 1 else ''}; "
          f"reproductions integrate with that step (stable below {max_time_step():.2g} s at the default gains); "
          f"wrote {path}")
    if replaced:
        print(f"note: replaced the file that was at {path}")
    return 0
