"""The argument parser of ``hmmr-bullet``: every command and flag. Each command names the
module of :mod:`hmmr_bullet.cli` that runs it (``module``), imported only when it runs."""

from __future__ import annotations

import argparse
import re
import sys
from dataclasses import replace

from .._version import __version__
from ..core.activation import methods as registered_methods
from ..core.params import MODEL_PARAMS, PARAMS
from ..data.bags import MIN_SPLIT_GAP, SPLIT_GAP
from ..filekind import home
from ..limits import (BAXTER_SIDES, EXPORT_RATE_HZ, MAX_COORD, MAX_GRID, MAX_TIME_STEP, MAX_WORKERS, MIN_TIME_STEP,
                      RATE_HZ, grid_problem)
from ..errors import RobotError
from ..experiments.table_config import SEED_COUNT, SIM_MODES, SWEEP_STEP, TableConfig
from ..interval import NUMBER, Interval
from ..scenario.config import ROBOT_FIELDS as ROBOT
from ..robot.description import CONTROL_MODES, robot_names
from ..robot.push import Push
from .flags import add_param_flags, number_type, param_type

EXIT_BAD_INPUT = 2
# the flags of the table's rows that commands name otherwise: their ranges and rules are the rows'
SEED = param_type(PARAMS["random_state"])
STEPS = param_type(replace(PARAMS["n_steps"], low=2))  # as a scenario's: one step shows no type


def integer(lo: int, hi: int):
    """An argparse type: an integer in [lo, hi] (the bounds of :mod:`hmmr_bullet.limits`)."""
    return number_type(Interval("int", lo, hi))


def grid_size(text: str) -> int:
    """An argparse type: decision-map starts per axis (:func:`~hmmr_bullet.limits.grid_problem`)."""
    v = integer(0, MAX_GRID)(text)
    problem = grid_problem(v)
    if problem:
        raise argparse.ArgumentTypeError(problem)
    return v


def number(lo: float, hi: float, strict_low: bool = False):
    """An argparse type: a finite number in [lo, hi] (``(lo, hi]`` with ``strict_low``)."""
    return number_type(Interval("float", lo, hi, strict_low))


def path(text: str) -> str:
    """A path argument, a leading ``~`` read as the home folder (the shell leaves the one of
    ``--out=~/runs`` as written): an empty one (``--out ''``, ``--demos ''``) is an error,
    not the default or the current folder."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"expected a path, got {text!r}")
    return home(text)


def push(text: str) -> Push:
    """An argparse type: ``AT,FX,FY,FZ,DURATION`` (s, N, N, N, s) as a :class:`Push`, within
    the bounds of :mod:`hmmr_bullet.limits`."""
    form = f"expected AT,FX,FY,FZ,DURATION (s from the start, N in the base frame, s), got {text!r}"
    parts = [v.strip() for v in text.split(",")]
    if not all(NUMBER.fullmatch(v) for v in parts):  # spelled as every number is (not Python's "1_0")
        raise argparse.ArgumentTypeError(form)
    values = [float(v) for v in parts]
    if len(values) != 5:
        raise argparse.ArgumentTypeError(form)
    try:
        return Push(values[0], tuple(values[1:4]), values[4])
    except RobotError as e:
        raise argparse.ArgumentTypeError(f"{e} (in {text!r})") from None


class _Parser(argparse.ArgumentParser):
    """Argument errors as one line (not the usage block) and exit code 2; ``-1e-3`` and ``-1.``
    are numbers, not options (argparse's own pattern knows only ``-1`` and ``-1.5``)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")

    def parse_known_args(self, args=None, namespace=None):
        """As argparse's, and a flag that takes one value given twice is one error line, not the
        last value kept in silence (a repeatable flag, ``--method``, ``sim --start``, repeats)."""
        seen = set()
        for token in (sys.argv[1:] if args is None else args):
            if token == "--" or (self._subparsers is not None and not token.startswith("-")):
                break  # the command's own flags are its parser's to check
            action = self._flag_action(token.split("=", 1)[0]) if token.startswith("-") else None
            if action is None or action.nargs == 0 or isinstance(action, argparse._AppendAction):
                continue  # a switch given twice says the same thing twice
            if action in seen and action.option_strings:
                self.error(f"{action.option_strings[-1]} given twice: give it once")
            seen.add(action)
        return super().parse_known_args(args, namespace)

    def _flag_action(self, flag: str):
        """The action of ``flag``, or of the one flag it abbreviates (argparse takes ``--se``
        for ``--seed``), or None."""
        if flag in self._option_string_actions:
            return self._option_string_actions[flag]
        if not flag.startswith("--") or not self.allow_abbrev:
            return None
        matches = {a for name, a in self._option_string_actions.items() if name.startswith(flag)}
        return matches.pop() if len(matches) == 1 else None

    def error(self, message: str):
        """Print the argparse error as one line and exit with code 2."""
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The parser of every command and flag; method choices come from the registry at call time."""
    p = _Parser(prog="hmmr-bullet", description=(
        "Learn several kinds of trajectory from a few demonstrations (one Gaussian HMM on "
        "[position, velocity]) and reproduce the right kind from its start point with "
        "GMM-GMR, Calinon et al. 2010, HMMR (the paper) and variants; execute on a simulated Baxter."))
    p.add_argument("--version", action="version", version=f"hmmr-bullet {__version__}")
    verbose = dict(action="store_true", help="also show the libraries' log lines and warnings (hmmlearn "
                                             "convergence, numpy)")
    p.add_argument("-v", "--verbose", **verbose)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)
    methods = registered_methods()
    for add in (_reproduce, _fit, _compare, _sweep, _sim, _teach, _robots, _table, _list):
        add(sub, methods)
    for command in sub.choices.values():  # `hmmr-bullet list -v` as `hmmr-bullet -v list`
        command.add_argument("-v", "--verbose", **verbose, default=argparse.SUPPRESS)
    return p


def _method_flag(sp, methods) -> None:
    sp.add_argument("--method", action="append", choices=methods, metavar="METHOD",
                    help=f"reproduction method, repeatable (default: all of {', '.join(methods)})")


def _scenario_flags(sp, methods, scenario_optional: bool = False) -> None:
    """The arguments every scenario command takes."""
    sp.add_argument("scenario", nargs="?" if scenario_optional else None,
                    help="scenario name (s_shape, m_shape, v_shape, ...) or path to a .toml file"
                    + (" (or --model instead)" if scenario_optional else ""))
    _method_flag(sp, methods)
    sp.add_argument("--seed", type=SEED, default=None, help="seed for demonstrations and EM (default: the scenario's)")
    sp.add_argument("--out", type=path, default=None, help="output directory (default: results/<scenario>)")


def _over_seeds(sp, methods) -> None:
    """A scenario command that runs several seeds, with a progress bar."""
    _scenario_flags(sp, methods)
    sp.add_argument("--seeds", type=number_type(SEED_COUNT), default=10,
                    help="number of seeds, starting at --seed (default 10)")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar")


def _reproduce(sub, methods) -> None:
    r = sub.add_parser("reproduce", help="fit the HMM and reproduce from each start point with each method",
                       description="Writes reproduce.csv, reproduce.json and reproduce.png. With --model FILE "
                                   "(from `hmmr-bullet fit`) instead of a scenario: reproduce from --start "
                                   "and write trajectory.csv (default directory results/model).")
    _scenario_flags(r, methods, scenario_optional=True)
    r.add_argument("--model", type=path, default=None, metavar="FILE", help="a model saved by `hmmr-bullet fit` (.npz)")
    r.add_argument("--start", nargs="+", type=number(-MAX_COORD, MAX_COORD), default=None, metavar="X",
                   help="with --model: the start point, one number per coordinate, in the order of the "
                        "columns the model was fitted on (X Y [Z])")
    r.add_argument("--demos", type=path, default=None, metavar="PATH",
                   help="with --model: demonstrations to draw in trajectory.png (the files the model was fitted on)")
    r.add_argument("--steps", type=STEPS, default=None, metavar="N",
                   help="with --model: number of steps (default: the median demonstration length)")
    r.set_defaults(module="reproduce")


def _fit(sub, methods) -> None:
    f = sub.add_parser("fit", help="fit the HMM on your own demonstrations (CSV/NPY/NPZ files, ROS bags) and save it",
                       description="Reads one demonstration per file (a file, a folder of .csv/.npy/.npz, or a "
                                   "folder of type folders; with --topic, ROS 1 and ROS 2 bags too), fits the HMM "
                                   "and writes the model (.npz).")
    f.add_argument("--demos", type=path, required=True, metavar="PATH",
                   help="a demonstration file, a folder of them, or a folder with one sub-folder per type")
    f.add_argument("--out", type=path, required=True, metavar="FILE", help="where to write the model, e.g. model.npz")
    add_param_flags(f, MODEL_PARAMS, ("n_states", "n_init"))
    f.add_argument("--seed", type=SEED, default=0, help="seed of the k-means initialisation and EM (default 0)")
    f.add_argument("--dt", type=number(MIN_TIME_STEP, MAX_TIME_STEP), default=None,
                   help="time step (s) to resample to (default: the median step over all files)")
    f.add_argument("--columns", default=None, metavar="x,y",
                   help="position columns by name, comma-separated (default: all but t and type)")
    add_param_flags(f, MODEL_PARAMS, ("velocity_window",))
    f.add_argument("--no-resample", action="store_true",
                   help="use the samples as they are (their time steps must be uniform)")
    bag = f.add_argument_group("ROS bags (.bag files, ROS 2 bag folders; read with rosbags, no ROS install)")
    bag.add_argument("--topic", default=None, help="the topic to read: sensor_msgs/JointState, "
                     "geometry_msgs/PoseStamped or TransformStamped")
    bag.add_argument("--robot", choices=robot_names(), default=None,
                     help="the arm of a JointState topic (its URDF gives the end-effector positions)")
    bag.add_argument("--arm", choices=BAXTER_SIDES, default=None,
                     help="Baxter's side (with --robot baxter; default left)")
    bag.add_argument("--urdf", type=path, default=None, metavar="FILE", help="any other arm's URDF (with --ee-link)")
    bag.add_argument("--ee-link", default=None, metavar="LINK", help="the end-effector link of --urdf")
    bag.add_argument("--frame", default=None, help="the frame a pose topic must be in (checked per message)")
    bag.add_argument("--split-gap", type=number_type(SPLIT_GAP), default=None,
                     metavar="SECONDS", help=f"cut each recording at pauses of at least this long (from "
                                             f"{MIN_SPLIT_GAP:g} s: a shorter pause cannot be told from a turn)")
    f.set_defaults(module="reproduce")


def _compare(sub, methods) -> None:
    c = sub.add_parser("compare", help="reproduce over several seeds and summarise rates per start and method",
                       description="Writes compare.csv (every seed), compare_summary.csv, compare.json and compare.png.")
    _over_seeds(c, methods)
    c.set_defaults(module="reproduce")


def _sweep(sub, methods) -> None:
    w = sub.add_parser("sweep", help="sweep start points along the scenario's [sweep] line; where does the type change?",
                       description="Writes sweep.csv (every seed and method), sweep.json (with the summary) and sweep.png.")
    _over_seeds(w, methods)
    w.set_defaults(module="reproduce")


def _sim(sub, methods) -> None:
    s = sub.add_parser("sim", help="reproduce, then execute each path on a simulated arm (Baxter, Panda, iiwa)",
                       description="Writes sim.csv, sim.json, sim.png, the executed motion (trajectories.npz, "
                                   "and per run trajectories/<method>__<start>.csv and a ROS JointTrajectory "
                                   ".json) and, for a scenario, the reproduce.* of the same run. With --model FILE "
                                   "instead of a scenario: a saved model's reproductions from --start points.")
    _scenario_flags(s, methods, scenario_optional=True)
    s.add_argument("--robot", default=None, choices=robot_names(), metavar="NAME",
                   help=f"the arm: {', '.join(robot_names())} (default: the scenario's [robot] model, else baxter)")
    s.add_argument("--arm", choices=BAXTER_SIDES, default=None,
                   help="Baxter's side (default: the scenario's [robot] arm; a model's recorded side; else left)")
    s.add_argument("--model", type=path, default=None, metavar="FILE", help="a model saved by `hmmr-bullet fit` (.npz)")
    s.add_argument("--start", nargs="+", type=number(-MAX_COORD, MAX_COORD), action="append", default=None, metavar="X",
                   help="with --model: a start point (X Y [Z], in the order of the columns the model was "
                        "fitted on), repeatable")
    s.add_argument("--steps", type=STEPS, default=None, metavar="N",
                   help="with --model: steps per reproduction (default: the median demonstration length)")
    _box_flags(s)
    s.add_argument("--gui", action="store_true", help="open the PyBullet window (needs a display)")
    s.add_argument("--video", type=path, default=None, metavar="FILE", help="record the runs, one clip per method: FILE.gif -> FILE-<method>.gif (or .mp4; TinyRenderer)")
    s.add_argument("--kinematic", action="store_true", help="reset joints to the IK answer instead of simulating physics")
    s.add_argument("--closed-loop", action="store_true",
                   help="run the learned policy around the arm's measured end effector, one step per tick "
                        "(default: the [robot] loop of the scenario, else open loop: the offline path)")
    s.add_argument("--control", choices=CONTROL_MODES, default=None,
                   help="the motors: rigid position control, or impedance (torques: gravity compensated, a "
                        "Cartesian spring at the end effector, pushes move it) (default: the [robot] control of "
                        "the scenario, else impedance for --closed-loop and --push, position otherwise)")
    s.add_argument("--push", type=push, action="append", default=None, metavar="AT,FX,FY,FZ,DURATION",
                   help="push the end effector: FX,FY,FZ newtons (base frame) from AT for DURATION seconds of "
                        "each run on the robot, repeatable (replaces the scenario's [[push]] tables)")
    s.add_argument("--workers", type=integer(1, MAX_WORKERS), default=None,
                   help="processes sharing the runs (default: one per core; --gui and --video run in one)")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.set_defaults(module="sim")


def _teach(sub, methods) -> None:
    t = sub.add_parser("teach", help="kinesthetic teaching: move the compliant arm, record ROS 2 bags that fit reads",
                       description="The arm floats, gravity compensated. In the PyBullet window drag its end "
                                   "effector with the mouse (space: start/stop a recording, 1-9: type folder, q: "
                                   "quit); with --guide, headless, a hand's spring pulls it along each guide. Each "
                                   "recording is OUT/<type>/recN: a ROS 2 bag (mcap) of /joint_states with "
                                   "ee_path.csv inside, for `fit --demos OUT --topic /joint_states --robot NAME`.")
    t.add_argument("--robot", default="panda", choices=robot_names(), metavar="NAME",
                   help=f"the arm: {', '.join(robot_names())} (default panda)")
    t.add_argument("--out", type=path, required=True, metavar="DIR", help="the folder of type folders to record into")
    t.add_argument("--guide", type=path, action="append", default=None, metavar="PATH",
                   help="headless: a CSV of t,x,y,z (s, m, the arm's base frame) to guide the arm along, "
                        "repeatable, or a folder with one sub-folder of such CSVs per type")
    t.add_argument("--type", default=None, metavar="NAME", help="with --guide FILE: the type folder (default type1)")
    t.add_argument("--types", default=None, metavar="A,B,C",
                   help="the GUI's type folders, keys 1-9 (default type1..type9)")
    t.add_argument("--rate", type=number_type(RATE_HZ), default=EXPORT_RATE_HZ, metavar="HZ",
                   help=f"sample rate of the recorded /joint_states (default {EXPORT_RATE_HZ:g} Hz)")
    t.set_defaults(module="teach")


def _robot_type(key: str):
    """The argparse type of a flag that overrides the ``[robot]`` key ``key`` (of each of its
    numbers, for a vector): the key's range."""
    return number_type(ROBOT[key].interval)


def _box_flags(s) -> None:
    """``sim``'s workspace box and the rate of its exported trajectories."""
    s.add_argument("--workspace-centre", nargs=3, type=_robot_type("workspace_centre"), default=None,
                   metavar=("X", "Y", "Z"),
                   help="centre of the box (m, robot base frame) the model's units map into (default: the robot's)")
    s.add_argument("--workspace-size", nargs=3, type=_robot_type("workspace_size"), default=None,
                   metavar=("X", "Y", "Z"), help="edge lengths of that box (m) (default: the robot's)")
    s.add_argument("--scale", type=_robot_type("scale"), default=None, metavar="M",
                   help="metres per model unit (default: fill 80 %% of the box; a model recorded on an arm: 1)")
    s.add_argument("--time-scale", type=_robot_type("time_scale"), default=None, metavar="F",
                   help="seconds on the robot per second of the paths (default: the scenario's [robot] time_scale, "
                        f"else {ROBOT['time_scale'].default:g}; a model recorded on an arm: 1, real time)")
    s.add_argument("--plane", choices=ROBOT["plane"].choices, default=None,
                   help=f"the box's plane a 2-D model is drawn on (default {ROBOT['plane'].default})")
    s.add_argument("--rate", type=number_type(RATE_HZ), default=EXPORT_RATE_HZ, metavar="HZ",
                   help="sample rate of the ROS JointTrajectory exports (the per-run .json and --bag; the "
                        f"per-run .csv keeps every executed point) (default {EXPORT_RATE_HZ:g} Hz)")
    s.add_argument("--bag", type=path, default=None, metavar="DIR",
                   help="also write the runs as a ROS 2 bag (mcap) in DIR: JointTrajectory, joint_states, ee path")


def _robots(sub, methods) -> None:
    rb = sub.add_parser("robots", help="list the arms: joints, end effector, default workspace box")
    rb.set_defaults(module="info")


def _table(sub, methods) -> None:
    t = sub.add_parser("table", help="every scenario x method over seeds: results/REPORT.md, CSVs and figures",
                       description="Runs the paper's experiments (comparison tables, Baxter Table 1, the V "
                                   "switch point, the crossing failure, overcommitting, m-shape with two HMMs, "
                                   "decision maps) and writes REPORT.md with CSV beside it and figures/.")
    t.add_argument("--scenario", action="append", metavar="NAME",
                   help="scenario name or .toml path, repeatable (default: every shipped scenario)")
    _method_flag(t, methods)
    table = TableConfig()  # its defaults are the flags'
    t.add_argument("--seeds", type=number_type(SEED_COUNT), default=len(table.seeds),
                   help=f"number of seeds (default {len(table.seeds)})")
    t.add_argument("--seed", type=SEED, default=None, help=f"first seed (default {table.seeds[0]})")
    t.add_argument("--workers", type=integer(1, MAX_WORKERS), default=None,
                   help="worker processes (default: one per core; with --scheduler local: the cluster's)")
    t.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the jobs on Dask: 'local' (a LocalCluster) or a scheduler, e.g. tcp://HOST:8786 "
                        "(optional extra [cluster])")
    t.add_argument("--grid", type=grid_size, default=table.grid,
                   help=f"decision-map starts per axis; 0: no maps (default {table.grid})")
    t.add_argument("--sweep-step", type=number_type(SWEEP_STEP), default=None,
                   help="step of the [sweep] lines (default: the scenario's)")
    t.add_argument("--sweep-seeds", type=number_type(SEED_COUNT), default=None,
                   help="how many seeds the [sweep] lines (switch points, decision accuracy) run over, at least "
                        f"the table's (default {table.sweep_seeds})")
    t.add_argument("--sim", choices=SIM_MODES, default=table.sim,
                   help=f"how the S-shape runs on Baxter for Table 1 (default {table.sim}; the perturbation "
                        "section needs physics)")
    t.add_argument("--no-perturbation", action="store_true",
                   help="leave out the pushed runs on the impedance arm (REPORT section 8)")
    t.add_argument("--out", type=path, default=None, help="output directory (default: results)")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    t.set_defaults(module="table")


def _list(sub, methods) -> None:
    ls = sub.add_parser("list", help="list the shipped scenarios")
    ls.set_defaults(module="info")
