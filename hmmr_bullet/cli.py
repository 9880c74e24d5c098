"""``hmmr-bullet``: the command line. Makefile targets call it.

Bad input (scenario files, arguments, data) ends with one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path
from typing import Sequence

from .errors import HmmrError

EXIT_BAD_INPUT = 2


def _methods():
    from .experiments import METHODS
    return METHODS


def format_table(rows: list[dict], columns: Sequence[tuple[str, str, str]]) -> str:
    """A plain-text table; ``columns`` are (key, header, format) triples."""
    def cell(v, fmt):
        if v is None:
            return "-"
        if isinstance(v, bool):
            return "yes" if v else "no"
        return format(v, fmt) if fmt else str(v)
    body = [[cell(r.get(k), f) for k, _, f in columns] for r in rows]
    heads = [h for _, h, _ in columns]
    widths = [max(len(h), *(len(b[i]) for b in body)) if body else len(h) for i, h in enumerate(heads)]
    line = lambda cells: "  ".join(c.rjust(w) if i > 1 else c.ljust(w) for i, (c, w) in enumerate(zip(cells, widths)))
    return "\n".join([line(heads), line(["-" * w for w in widths])] + [line(b) for b in body])


REPRODUCE_TABLE = (("start", "start", ""), ("method", "method", ""), ("intended", "intended", ""),
                   ("followed", "followed", ""), ("switched", "switched", ""), ("decision_time", "decide", "d"),
                   ("m1", "M1", ".3f"), ("m2", "M2", ".3f"), ("completion", "end err", ".3f"),
                   ("fallback_steps", "fallback", "d"), ("success", "success", ""))


def _load(name: str):
    from .scenario import Scenario, find_scenario
    return Scenario.load(find_scenario(name))


def setup(args):
    """The scenario, output directory and methods every command starts from."""
    sc = _load(args.scenario)
    out = Path(args.out) if args.out else Path("results") / sc.name
    return sc, out, args.method or list(_methods())


def _seeds(args, sc) -> list[int]:
    first = sc.seed if args.seed is None else args.seed
    return list(range(first, first + args.seeds))


def cmd_reproduce(args) -> int:
    from .experiments import run_reproduce, write_reproduce
    from .plots import reproduce_figure

    if (args.scenario is None) == (args.model is None):
        raise HmmrError("reproduce needs exactly one of a scenario or --model FILE")
    if args.model is not None:
        return _reproduce_model(args)
    if args.start is not None or args.steps is not None:
        raise HmmrError("--start and --steps go with --model; a scenario brings its own start points")
    sc, out, methods = setup(args)
    res = run_reproduce(sc, methods, seed=args.seed)
    csv_path = write_reproduce(res, out)
    png = reproduce_figure(res, out / "reproduce.png")
    rep = res.model.fit_report_
    print(f"{sc.name}: seed {res.seed}, {len(res.demos.positions)} demonstrations, "
          f"{rep.n_states_kept}/{rep.n_states_fitted} states, EM {rep.n_iter} iterations "
          f"({rep.stopped}), fit {res.timings['m4_fit_s']:.2f} s")
    print(format_table(res.rows, REPRODUCE_TABLE))
    print(f"wrote {csv_path}, {out / 'reproduce.json'}, {png}")
    return 0


MODEL_TABLE = (("method", "method", ""), ("final", "final point", ""), ("steps", "steps", "d"),
               ("fallback_steps", "fallback", "d"))


def _reproduce_model(args) -> int:
    """``reproduce --model``: roll a saved model out from one start point with each method."""
    import numpy as np

    from .errors import DataError
    from .learning import TrajectoryModel
    from .plots import model_figure
    from .results import write_csv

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
    for method in dict.fromkeys(args.method or _methods()):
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
    from .dataio import load_demonstrations
    from .errors import DataError
    from .learning import TrajectoryModel

    demos = load_demonstrations(args.demos, dt=args.dt, columns=args.columns, resample=not args.no_resample)
    limit = (2.0 / 200.0) ** 0.5  # tau^2 K^P < 2 with the default kp_max = 200 (rollout.py)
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


SUMMARY_TABLE = (("start", "start", ""), ("method", "method", ""), ("intended", "intended", ""),
                 ("success_rate", "success", ".2f"), ("switch_rate", "switched", ".2f"), ("followed", "followed", ""),
                 ("decision_median", "decide (median)", ".1f"), ("m1_mean", "M1", ".3f"), ("m2_mean", "M2", ".3f"),
                 ("completion_mean", "end err", ".3f"))


def cmd_compare(args) -> int:
    from .experiments import REPRODUCE_COLUMNS, SUMMARY_COLUMNS, header, run_reproduce, summarise
    from .results import write_csv, write_json

    sc, out, methods = setup(args)
    seeds = _seeds(args, sc)
    rows, fits = [], []
    for seed in seeds:
        res = run_reproduce(sc, methods, seed=seed)
        rows.extend({**r, "seed": seed} for r in res.rows)
        fits.append({"seed": seed, **res.model.fit_report_.as_dict()})
    summary = summarise(rows)
    write_csv(out / "compare.csv", rows, ("seed",) + REPRODUCE_COLUMNS)
    write_csv(out / "compare_summary.csv", summary, SUMMARY_COLUMNS)
    write_json(out / "compare.json", header(sc, methods, seeds=seeds, summary=summary, fits=fits))
    print(f"{sc.name}: {len(seeds)} seeds ({seeds[0]}..{seeds[-1]}), demonstrations and EM re-drawn per seed")
    print(format_table(summary, SUMMARY_TABLE))
    print(f"wrote {out / 'compare.csv'}, {out / 'compare_summary.csv'}, {out / 'compare.json'}")
    return 0


def cmd_sweep(args) -> int:
    from .experiments import SWEEP_COLUMNS, header, summarise_sweep, sweep_switch_points
    from .results import write_csv, write_json

    sc, out, methods = setup(args)
    seeds = _seeds(args, sc)
    rows = sweep_switch_points(sc, methods, seeds)
    summary = summarise_sweep(rows, methods)
    write_csv(out / "sweep.csv", rows, SWEEP_COLUMNS)
    write_json(out / "sweep.json", header(sc, methods, seeds=seeds, sweep=sc.sweep, rows=rows, summary=summary))
    sw = sc.sweep
    print(f"{sc.name}: start coordinate {'xyz'[sw['axis']]} swept {sw['from']}..{sw['to']} step {sw['step']} "
          f"from '{sw['base']}', {len(seeds)} seeds")
    print(format_table(summary, (("method", "method", ""), ("median", "switch at (median)", ".3f"),
                                 ("q25", "25 %", ".3f"), ("q75", "75 %", ".3f"),
                                 ("n_split", "seeds with a switch", "d"), ("clean", "single change", "d"))))
    print(f"wrote {out / 'sweep.csv'}, {out / 'sweep.json'}")
    return 0


def cmd_sim(args) -> int:
    from .sim import run_sim
    return run_sim(args)


def cmd_table(args) -> int:
    from .report import cmd_table as run

    return run(args)


def cmd_list(args) -> int:
    from .errors import MissingExtraError
    from .scenario import Scenario, shipped_scenarios

    for p in shipped_scenarios():
        try:
            sc = Scenario.load(p)
        except MissingExtraError as e:  # list the others all the same
            print(f"{p.stem:20s} unavailable: {e}")
            continue
        print(f"{p.stem:20s} {sc.dim}-D, {len(sc.types)} types, {len(sc.starts)} starts: {sc.description}")
    return 0


class _Parser(argparse.ArgumentParser):
    """Argument errors as one line (not the usage block) and exit code 2."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    methods = _methods()
    p = _Parser(prog="hmmr-bullet", description=(
        "Learn several kinds of trajectory from a few demonstrations (one Gaussian HMM on "
        "[position, velocity]) and reproduce the right kind from its start point with "
        "GMM-GMR, Calinon et al. 2010, HMMR (the paper) and variants; execute on a simulated Baxter."))
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)

    def common(sp, scenario_optional: bool = False):
        sp.add_argument("scenario", nargs="?" if scenario_optional else None,
                        help="scenario name (s_shape, m_shape, v_shape, ...) or path to a .toml file"
                        + (" (or --model instead)" if scenario_optional else ""))
        sp.add_argument("--method", action="append", choices=methods, metavar="METHOD",
                        help=f"reproduction method, repeatable (default: all of {', '.join(methods)})")
        sp.add_argument("--seed", type=int, default=None, help="seed for demonstrations and EM (default: the scenario's)")
        sp.add_argument("--out", default=None, help="output directory (default: results/<scenario>)")

    r = sub.add_parser("reproduce", help="fit the HMM and reproduce from each start point with each method",
                       description="Writes reproduce.csv, reproduce.json and reproduce.png. With --model FILE "
                                   "(from `hmmr-bullet fit`) instead of a scenario: reproduce from --start "
                                   "and write trajectory.csv (default directory results/model).")
    common(r, scenario_optional=True)
    r.add_argument("--model", default=None, metavar="FILE", help="a model saved by `hmmr-bullet fit` (.npz)")
    r.add_argument("--start", nargs="+", type=float, default=None, metavar="X",
                   help="with --model: the start point, one number per coordinate (X Y [Z])")
    r.add_argument("--steps", type=int, default=None, metavar="N",
                   help="with --model: number of steps (default: the median demonstration length)")
    r.set_defaults(func=cmd_reproduce)
    f = sub.add_parser("fit", help="fit the HMM on your own demonstrations (CSV/NPY/NPZ files) and save it",
                       description="Reads one demonstration per file (a file or a folder of .csv/.npy/.npz; "
                                   "see hmmr_bullet.dataio), fits the HMM and writes the model (.npz).")
    f.add_argument("--demos", required=True, metavar="PATH", help="a demonstration file or a folder of them")
    f.add_argument("--out", required=True, metavar="FILE", help="where to write the model, e.g. model.npz")
    f.add_argument("--n-states", type=int, default=10, metavar="K", help="number of HMM states (default 10)")
    f.add_argument("--seed", type=int, default=0, help="seed of the k-means initialisation and EM (default 0)")
    f.add_argument("--dt", type=float, default=None,
                   help="time step (s) to resample to (default: the median step over all files)")
    f.add_argument("--columns", default=None, metavar="x,y",
                   help="position columns by name, comma-separated (default: all but t and type)")
    f.add_argument("--velocity-window", type=int, default=0, metavar="N",
                   help="Savitzky-Golay window in samples for the velocities (default 0: about T/10)")
    f.add_argument("--no-resample", action="store_true",
                   help="use the samples as they are (their time steps must be uniform)")
    f.set_defaults(func=cmd_fit)
    c = sub.add_parser("compare", help="reproduce over several seeds and summarise rates per start and method",
                       description="Writes compare.csv (every seed), compare_summary.csv and compare.json.")
    common(c)
    c.add_argument("--seeds", type=int, default=10, help="number of seeds, starting at --seed (default 10)")
    c.set_defaults(func=cmd_compare)
    w = sub.add_parser("sweep", help="sweep start points along the scenario's [sweep] line; where does the type change?",
                       description="Writes sweep.csv (every seed and method) and sweep.json (with the summary).")
    common(w)
    w.add_argument("--seeds", type=int, default=10, help="number of seeds, starting at --seed (default 10)")
    w.set_defaults(func=cmd_sweep)
    s = sub.add_parser("sim", help="reproduce, then execute each path on the simulated Baxter arm",
                       description="Writes sim.csv, sim.json and sim.png (plus reproduce.* of the same run).")
    common(s)
    s.add_argument("--gui", action="store_true", help="open the PyBullet window (needs a display)")
    s.add_argument("--video", default=None, metavar="FILE", help="record the run to FILE.gif or FILE.mp4 (TinyRenderer)")
    s.add_argument("--kinematic", action="store_true", help="reset joints to the IK answer instead of simulating physics")
    s.set_defaults(func=cmd_sim)
    t = sub.add_parser("table", help="every scenario x method over seeds: results/REPORT.md, CSVs and figures",
                       description="Runs the paper's experiments (comparison tables, Baxter Table 1, the V "
                                   "switch point, the crossing failure, overcommitting, m-shape with two HMMs, "
                                   "decision maps) and writes REPORT.md with CSV beside it and figures/.")
    t.add_argument("--scenario", action="append", metavar="NAME",
                   help="scenario name or .toml path, repeatable (default: every shipped scenario)")
    t.add_argument("--method", action="append", choices=methods, metavar="METHOD",
                   help=f"reproduction method, repeatable (default: all of {', '.join(methods)})")
    t.add_argument("--seeds", type=int, default=10, help="number of seeds (default 10)")
    t.add_argument("--seed", type=int, default=None, help="first seed (default 0)")
    t.add_argument("--workers", type=int, default=None, help="worker processes (default: one per core)")
    t.add_argument("--grid", type=int, default=41, help="decision-map starts per axis; 0: no maps (default 41)")
    t.add_argument("--sweep-step", type=float, default=None, help="step of the [sweep] lines (default: the scenario's)")
    t.add_argument("--sim", choices=("physics", "kinematic", "off"), default="physics",
                   help="how the S-shape runs on Baxter for Table 1 (default physics)")
    t.add_argument("--out", default=None, help="output directory (default: results)")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    t.set_defaults(func=cmd_table)
    ls = sub.add_parser("list", help="list the shipped scenarios")
    ls.set_defaults(func=cmd_list)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    # hmmlearn logs tiny numerical likelihood decreases as warnings; the fit report already
    # states convergence honestly, so keep the terminal readable.
    logging.getLogger("hmmlearn").setLevel(logging.ERROR)
    try:
        return args.func(args)
    except HmmrError as e:
        print(f"hmmr-bullet: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("hmmr-bullet: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
