"""``sim``: reproduce, then execute each path on a simulated arm and export the motion."""

from __future__ import annotations

import time
from pathlib import Path

from ..bagio import replaces_a_bag
from ..errors import HmmrError, OutputError, RobotError
from ..experiments.arm_runs import video_paths
from ..experiments.sim import SimRequest, SimResult, execute_sim, plan_sim
from ..processes import default_workers
from ..robot.gui import display_problem
from ..output.figure_pool import FigurePool
from ..output.bag import write_sim_bag
from ..output.runs import REPRODUCE_FILES, SIM_SET, SimSet, sim_replaced_note
from .common import (chosen_methods, note_bound, note_off_states, out_dir, progress_bar, replacing, scenario_or_model,
                     wrote)
from .terminal import SIM_TABLE, TABLE1, format_table


def sim_request(args) -> SimRequest:
    """The request of ``sim``'s flags (a one-line error for flags that cannot go together)."""
    sc, model = scenario_or_model(args, ("--start", "--steps"))
    problem = display_problem() if args.gui else None
    if problem:
        raise HmmrError(f"--gui opens the PyBullet window: {problem}: run without --gui (headless), or under xvfb-run")
    return SimRequest(chosen_methods(args), scenario=sc, model=model, seed=args.seed, robot=args.robot,
                      workspace_centre=args.workspace_centre, workspace_size=args.workspace_size, scale=args.scale,
                      time_scale=args.time_scale, plane=args.plane, kinematic=args.kinematic,
                      closed_loop=args.closed_loop, gui=args.gui, arm=args.arm,
                      video=args.video, control=args.control, pushes=None if args.push is None else tuple(args.push),
                      workers=args.workers or default_workers())


def cmd_sim(args) -> int:
    """``sim``: plan (reproduce, map into the arm's box), execute, write, report."""
    t_start = time.perf_counter()
    request = sim_request(args)
    # the output folder, locked before the fit so that a second run is refused at once (a model
    # run's default folder names the arm its file names: it is known once planned, which fits nothing)
    first = out_dir(args, request.name) if args.out or request.name else None
    if args.bag:  # locked as the folder is: another run writing the same bag is refused at once
        args.output_locks.hold_entry(args.bag, "--bag")
    bag_replaced = check_bag(args.bag, first) if args.bag and first else False
    clips = [c for c in video_paths(request.video, request.methods) if c.exists()] if request.video else []
    # the figures are drawn in one forked process, started once the flags are read: it loads
    # matplotlib while the model is fitted, then draws while the arm runs and the files are written
    with FigurePool(1 if request.workers > 1 else 0) as figures:
        plan = plan_sim(request)
        out = out_dir(args, plan.name)
        if args.bag and out != first:  # a model run's folder (model-<arm>)
            bag_replaced = check_bag(args.bag, out)
        with SimSet(out, figures) as files:
            files.draw_reproduction(plan)
            with progress_bar(args, len(plan.plans), f"sim {plan.setup.robot.name}", "run") as bar:
                res = execute_sim(plan, progress=bar.update)
            note = sim_replaced_note(out, res)
            # without an earlier sim there, the reproduce.* of this run replace a reproduce's
            replaced = (replacing(out, REPRODUCE_FILES)
                        if plan.reproduction is not None and not (out / "sim.json").exists() else lambda: None)
            written = files.write(res, args.rate)
        if args.bag:
            written.append(write_sim_bag(res.runs, plan.setup.robot, args.bag, args.rate))
    if note:
        print(f"note: {note}")
    replaced()
    for what in ([f"the bag at {args.bag}"] if bag_replaced else []) + [f"the clip {c}" for c in clips]:
        print(f"note: replaced {what}")
    print_sim(res)
    print(f"wrote {wrote(written)}, and per run trajectories/<method>__<start>.csv and .json "
          f"(JointTrajectory at {args.rate:g} Hz) ({time.perf_counter() - t_start:.1f} s)")
    check_reached(res, out)
    return 0


def check_reached(res: SimResult, out: Path) -> None:
    """A one-line :class:`RobotError` when the arm missed targets (IK failures) in any run of the
    sim result ``res``: the files, written already, show where; the exit code says the arm did
    not follow the paths."""
    missed = [(r, run) for r, run in zip(res.rows, res.runs) if r["ik_failures"]]
    if missed:
        worst, run = max(missed, key=lambda m: m[0]["ik_failures"])
        at = ", ".join(f"{v:.3g}" for v in run.plan.path[0])
        causes = ["paths that leave the arm's reach: move the box nearer the arm (--workspace-centre) or shrink the "
                  "paths in it (--scale)"]
        if run.plan.pushes:  # the arm is where a push left it, which may be out of reach
            causes.insert(0, "the pushes (--push, [[push]]): smaller or shorter ones")
        if run.plan.closed_loop is not None:  # the policy follows the arm wherever the physics leaves it
            causes.insert(0, "the closed loop following an arm that drifts: a higher [robot] sim_rate")
        raise RobotError(f"the arm could not reach {sum(r['ik_failures'] for r, _ in missed)} targets in "
                         f"{len(missed)} of {len(res.rows)} runs (e.g. {worst['method']} from {worst['start']} "
                         f"({at}): {worst['ik_failures']}); look at {'; or '.join(causes)} (the results are in {out})")


def check_bag(bag: str, out: Path) -> bool:
    """Whether ``--bag`` replaces a bag (:func:`~hmmr_bullet.bagio.replaces_a_bag`: anything else
    there is refused before the run), and a one-line error for a bag folder that would hold
    the run's own ``out`` folder (replacing the bag would remove it)."""
    try:
        where, folder = Path(bag).resolve(), out.resolve()
    except (OSError, RuntimeError) as e:  # a loop of symbolic links
        raise HmmrError(f"--bag {bag}: not a usable path ({e})") from None
    if where == folder or where in folder.parents:
        raise HmmrError(f"--bag {bag}: holds the output folder {out}; give the bag a folder of its own")
    entries = {folder / name for name in SIM_SET}
    if where in entries or entries & set(where.parents):  # the set is swapped in whole: it would go with it
        raise HmmrError(f"--bag {bag}: is or lies in one of the run's own entries in {out}; give the bag a folder "
                        f"of its own")
    try:
        return replaces_a_bag(bag)
    except OutputError as e:  # the path's own message, named as the flag's
        raise OutputError(f"--bag {e}") from None


def print_sim(res: SimResult) -> None:
    """The run's table (and a scenario run's Table 1), and what went wrong on the arm."""
    plan, setup, rows = res.plan, res.plan.setup, res.rows
    seed = f"seed {plan.seed}, " if plan.seed is not None else ""
    controls = "/".join(dict.fromkeys(pl.control for pl in plan.plans))
    pushes = plan.plans[0].pushes if plan.plans else ()
    motors = setup.mode if setup.kinematic else f"physics ({controls} control)"
    print(f"{plan.title}: {seed}{setup.robot.title}, {motors}, {setup.wmap.scale:.4f} m per unit, "
          f"dt {setup.dt:.3f} s per point" + "".join(f"; push {pu}" for pu in pushes))
    print(format_table(rows, SIM_TABLE))
    if plan.reproduction is not None:
        print("\nTable 1 (end-effector RMS against the expected trajectory of the type produced; the paper's "
              "figure is the unbiased start, per coordinate):")
        print(format_table(res.summary, TABLE1))
    n_out = sum(r["outside_box"] for r in rows)
    if n_out:  # targets the arm missed end the command with one line (check_reached)
        print(f"note: {n_out} commanded points left the workspace box")
    for n in res.notes:
        print(f"note: {n}")
    note_off_states([{"method": f"{pl.method} from {pl.start}", "off_states": d}
                     for pl, d in zip(plan.plans, plan.off_states)])
    note_bound(rows, "sim.csv")
    if res.videos:
        print(f"wrote videos {wrote(res.videos)} (one per method)")
