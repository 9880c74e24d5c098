"""The bounds of every input, in one place, and the memory budget they derive from.

A single run may allocate at most :data:`MEMORY_BUDGET` bytes for its largest array; every
size a user can set (steps, start points, states, demonstrations, harmonics, sweep points,
grid, resampling, physics steps) is bounded so that no allocation it causes can exceed it,
and the few products of several sizes (a rollout: starts x steps x states) are checked
against the budget *before* allocating (:func:`check_allocation`). Numbers are bounded too:
coordinates, time steps, variances and gains, so that nothing overflows float64 on the way.
"""

from __future__ import annotations

import unicodedata

from .errors import DataError, shown
from .interval import Interval, pretty

MEMORY_BUDGET = 2 * 1024**3  # bytes: the largest single allocation one run may ask for

# steps of a demonstration or a reproduction: the DTW (M2) of two T-step paths holds three
# T x T float64 matrices, so T <= sqrt(budget / 24) ~ 9,400; 5,000 leaves room (600 MB)
MAX_STEPS = 5_000
MAX_STATES = 500  # HMM states
MAX_DEMOS_PER_TYPE = 1_000
MAX_HARMONICS = 1_000  # `smooth` noise: a (T, M) matrix per demonstration
MAX_STARTS = 1_000_000  # start points in one rollout (also bounded by the budget with T and K)
MAX_SWEEP_POINTS = 100_000
MAX_GRID = 1_000  # decision-map starts per axis (grid^2 starts)
MAX_SEEDS = 10_000
MAX_SEED = 2**32 - 1  # numpy and scikit-learn take seeds below 2^32
MAX_WORKERS = 256
MAX_SAMPLES = 10_000_000  # samples of one demonstration file
MIN_SAMPLES = 5  # samples per demonstration: below this no velocity estimate is meaningful
MAX_COORD = 1e6  # |coordinate| of any path point, start point or demonstration sample (user units)
MAX_WORLD = 10.0  # m: |coordinate| of a workspace box centre, and its size
MIN_SCALE = 1e-6  # m per scenario unit
MIN_TIME_STEP, MAX_TIME_STEP = 1e-6, 1.0  # s
# s: |time stamp| of a demonstration sample. Its time counts from the first sample, so Unix
# time (1.7e9 s, what recorders stamp) reads; Unix time in nanoseconds (1.7e18) is refused
MAX_TIME_STAMP = 1e10
MAX_VARIANCE = 1e6  # demonstration noise (units^2)
MAX_SIM_RATE = 10_000.0  # Hz, physics steps per second
MAX_TIME_SCALE = 100.0  # robot time per scenario time
MAX_ROBOT_STEPS = 5_000_000  # physics steps of one executed path
MAX_RATE_HZ = 10_000.0  # resampling of exported joint trajectories
MIN_RATE_HZ = 1.0  # a slower export would keep the ends of a run and lose its path
# a sample rate: of the exported joint trajectories (sim --rate), of recorded joint states (teach --rate)
RATE_HZ = Interval("float", MIN_RATE_HZ, MAX_RATE_HZ)
EXPORT_RATE_HZ = 100.0  # those rates' default: the rate ROS trajectory controllers commonly run at
# pushes on the end effector (sim --push, [[push]]): a hand shoving an arm is tens of newtons;
# 1 kN is beyond every shipped arm's payload; a push's end is bounded by its run's length
MAX_PUSH_FORCE = 1_000.0  # N, magnitude of one push's force
MAX_PUSH_DURATION = 60.0  # s
MAX_PUSH_TIME = 1e6  # s from the start of a run (the run's own length is checked when it runs)
MAX_PUSHES = 100  # per run
MAX_NAME_LENGTH = 100
MIN_QUATERNION_NORM = 1e-9  # an orientation's quaternion shorter than this has no direction
MIN_CAMERA_DISTANCE = 0.1  # m: the video camera's near plane (it sees nothing nearer)
BAXTER_SIDES = ("left", "right")  # Baxter's two arms ([robot] arm, --arm)
MAX_SCENARIO_BYTES = 1_000_000  # a scenario file is a page of text
# tables and arrays inside one another in a scenario file (the shipped ones nest 6 deep);
# deeper would only reach Python's recursion limit in the parser or in copying the file
MAX_NESTING = 32
MAX_GAP_STEPS = 10  # a gap in a recording's time stamps, in its median steps, that resampling may bridge
MIN_GAP_S = 0.1  # s: a shorter gap is bridged whatever the rate (a dropout of a few frames at 1 kHz)
MAX_CSV_BYTES = 500_000_000  # one demonstration CSV (use .npy/.npz for longer recordings)


def _mb(n_bytes: float) -> str:
    return f"{n_bytes / 1e6:,.0f} MB"


def bounds_table() -> str:
    """The README's table of these bounds (Markdown), written from the constants above: the
    README holds what this returns (a test compares them)."""
    n, bar = pretty, "&#124;"
    rows = [
        ("steps of a demonstration or a reproduction (`n_steps`, `--steps`)",
         f"{n(MAX_STEPS, 'int')} (the DTW of M2 holds three T x T matrices: {_mb(3 * MAX_STEPS**2 * 8)})"),
        ("start points in one rollout",
         f"{n(MAX_STARTS, 'int')}, and steps x starts x (2D + K) x 8 bytes within the budget"),
        ("demonstrations per type / `smooth` harmonics", f"{n(MAX_DEMOS_PER_TYPE, 'int')} / {n(MAX_HARMONICS, 'int')}"),
        ("samples of one demonstration file (also after resampling) / CSV size",
         f"{n(MAX_SAMPLES, 'int')} / {_mb(MAX_CSV_BYTES)}"),
        ("`[sweep]` start points / decision-map grid / seeds",
         f"{n(MAX_SWEEP_POINTS, 'int')} / {n(MAX_GRID, 'int')} per axis / {n(MAX_SEEDS, 'int')} "
         f"(seed values below 2^{(MAX_SEED + 1).bit_length() - 1})"),
        ("coordinates (paths, starts, demonstrations) / workspace box",
         f"{bar}x{bar} <= {n(MAX_COORD)} units / {bar}x{bar} <= {n(MAX_WORLD)} m, scale >= {n(MIN_SCALE)} m per unit"),
        ("time step (`[scenario] tau`, `fit --dt`, `reproduce(tau=)`, `policy.step(dt=)`)",
         f"{n(MIN_TIME_STEP)} to {n(MAX_TIME_STEP)} s (and tau^2 K^P < 2: the integration's stability)"),
        ("time stamps of a demonstration (counted from its first sample, so Unix time reads)",
         f"{bar}t{bar} <= {n(MAX_TIME_STAMP)} s"),
        ("variance / physics rate / time scale / exported-trajectory rate",
         f"{n(MAX_VARIANCE)} / {n(MAX_SIM_RATE)} Hz / {n(MAX_TIME_SCALE)} / {n(MAX_RATE_HZ)} Hz"),
        ("names that become file names (scenario, types, starts)",
         f"letters, digits, `_ . -`, no leading dot or dash, {MAX_NAME_LENGTH} characters"),
        ("scenario file / tables and arrays nested in it", f"{_mb(MAX_SCENARIO_BYTES)} / {MAX_NESTING} deep"),
        ("pushes of one run / force / duration",
         f"{MAX_PUSHES} / {n(MAX_PUSH_FORCE)} N / {n(MAX_PUSH_DURATION)} s"),
        ("physics steps of one executed path or teaching guide / `--workers`",
         f"{n(MAX_ROBOT_STEPS, 'int')} / {MAX_WORKERS}"),
    ]
    return "\n".join(["| what | at most |", "|---|---|", *(f"| {what} | {most} |" for what, most in rows)])


def grid_problem(grid: int) -> str | None:
    """What is wrong with ``grid`` decision-map starts per axis, or None: 0 (no maps) or 2 to
    :data:`MAX_GRID` (one start per axis is a point, not a map)."""
    if grid < 0 or grid == 1 or grid > MAX_GRID:
        return f"expected 0 (no decision maps) or 2 to {MAX_GRID} starts per axis, got {grid!r}"
    return None


def check_allocation(shape: tuple[int, ...], what: str, itemsize: int = 8) -> None:
    """A one-line :class:`DataError` if an array of ``shape`` would exceed the budget."""
    n = 1
    for s in shape:
        n *= int(s)
    if n * itemsize > MEMORY_BUDGET:
        dims = " x ".join(f"{int(s):,}" for s in shape)
        raise DataError(f"{what}: {dims} values need {n * itemsize / 1024**3:.1f} GiB, more than the "
                        f"{MEMORY_BUDGET / 1024**3:g} GiB one run may use; ask for fewer")


#: the columns of a model run's ``trajectory.csv`` besides the coordinates, and the prefix of a
#: coordinate's velocity there (``v_x`` for ``x``): names the coordinates may not take
TRAJECTORY_COLUMNS = ("method", "step", "t")
VELOCITY_PREFIX = "v_"


def name_problem(name: str) -> str | None:
    """What is wrong with ``name`` as a name the results show (a coordinate, a type), to follow
    it in a message, or None: empty, longer than :data:`MAX_NAME_LENGTH`, or holding a control
    character or a line or paragraph separator (a line break or a terminal's escape would
    garble the terminal and the CSVs)."""
    if not name.strip():
        return "is empty"
    if len(name) > MAX_NAME_LENGTH:
        return f"is longer than {MAX_NAME_LENGTH} characters"
    bad = next((c for c in name if unicodedata.category(c) in ("Cc", "Cs", "Zl", "Zp")), None)
    return f"holds the control character {bad!r}" if bad else None


def position_names_problem(names) -> str | None:
    """What is wrong with ``names`` as the coordinates' names (None: nothing): each a name
    (:func:`name_problem`) that appears once, and none is a :data:`TRAJECTORY_COLUMNS` name,
    ``type``, or another's velocity column."""
    names = list(names)
    for n in names:
        problem = name_problem(n)
        if problem:
            return f"the name {shown(n)} {problem}"
    seen = set()
    for n in names:
        if n in seen:
            return f"the name '{n}' appears twice"
        seen.add(n)
    for n in names:
        if n in (*TRAJECTORY_COLUMNS, "type"):
            return f"'{n}' names a column of the results, not a coordinate"
        if n.startswith(VELOCITY_PREFIX) and n[len(VELOCITY_PREFIX):] in seen:
            return (f"'{n}' would be the velocity column of '{n[len(VELOCITY_PREFIX):]}' (velocities are estimated: "
                    "pick the position columns with --columns)")
    return None
