"""Fixtures and helpers every test module may use (test modules never import each other).

Nothing here imports :mod:`hmmr_bullet.experiments` or :mod:`hmmr_bullet.output` at import
time: the core and robot tests run without the layers above them.
"""

import contextlib
import logging
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"

# hmmlearn logs numerically tiny likelihood decreases; the fit report covers convergence.
logging.getLogger("hmmlearn").setLevel(logging.ERROR)


def pytest_collection_modifyitems(items):
    # `make test` runs on every core (pytest-xdist, --dist loadgroup), which hands out the tests
    # one by one: the users of a fixture computed once per session or module go to one worker,
    # so that it is built once, not once per worker (the session's tables; a module's fits,
    # runs and holder processes)
    for item in items:
        names = set(getattr(item, "fixturenames", ()))
        if {"small_run", "table_figures"} & names:
            item.add_marker(pytest.mark.xdist_group("small_run"))
        elif "worker_tables" in names:
            item.add_marker(pytest.mark.xdist_group("worker_tables"))
        elif "pushed_table" in names:
            item.add_marker(pytest.mark.xdist_group("pushed_table"))
        elif item.get_closest_marker("xdist_group") is None and _uses_a_module_fixture(item):
            item.add_marker(pytest.mark.xdist_group(f"module:{item.module.__name__}"))


def _uses_a_module_fixture(item) -> bool:
    """Whether ``item`` asks for a module-scoped fixture (the definition it gets: the last)."""
    defs = getattr(getattr(item, "_fixtureinfo", None), "name2fixturedefs", {})
    return any(d[-1].scope == "module" for d in defs.values() if d)


@pytest.fixture(scope="session")
def scenario_dir() -> Path:
    return SCENARIOS


#: the small table's [sweep] lines run over this many seeds: its 2 seeds and 2 line-only jobs
LINE_SEEDS = 4


@pytest.fixture(scope="session")
def small_table():
    """The :class:`~hmmr_bullet.experiments.table.TableConfig` every table test shares (the
    ``small_run`` fixture): the paper's three scenarios, four methods (gmm for the crossing,
    calinon and hmmr for the verdicts)."""
    from hmmr_bullet.experiments.table import TableConfig

    return TableConfig(scenarios=("v_shape", "s_shape", "m_shape"), methods=("gmm", "calinon", "hmmr", "bcf"),
                       seeds=(0, 1), grid=7, sweep_step=0.25, sim="kinematic", sweep_seeds=LINE_SEEDS)


@pytest.fixture(scope="session")
def fitted(tmp_path_factory):
    """``fitted(scenario, seed=None)`` -> ``(Scenario, Demonstrations, TrajectoryModel)``, each
    (scenario, seed) fitted once per session. Tests must not modify what they get (copy it).

    Under pytest-xdist the workers share the fits: the first to need one fits it and pickles
    it into the session's common folder (a pickled model reproduces exactly what it did,
    tests/core/test_model.py); the others wait on its lock and load it."""
    import fcntl
    import os
    import pickle

    from hmmr_bullet import Scenario
    from hmmr_bullet.experiments.reproduce import fit_scenario

    cache = {}
    shared = tmp_path_factory.getbasetemp().parent / "fitted" if os.environ.get("PYTEST_XDIST_WORKER") else None

    def fit_shared(sc, name: str, seed: int | None):
        shared.mkdir(exist_ok=True)
        path = shared / f"{name}-{seed}.pkl"
        with open(shared / f"{name}-{seed}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if not path.exists():
                tmp = path.with_suffix(f".{os.getpid()}.tmp")
                tmp.write_bytes(pickle.dumps(fit_scenario(sc, seed)))
                tmp.replace(path)
            return pickle.loads(path.read_bytes())

    scenarios = {}

    def fit(name: str, seed: int | None = None):
        if name not in scenarios:
            scenarios[name] = Scenario.load(SCENARIOS / f"{name}.toml")
        sc = scenarios[name]
        seed = sc.seed if seed is None else seed  # as fit_scenario reads None: one fit, not two
        if (name, seed) not in cache:
            cache[name, seed] = (sc, *(fit_scenario(sc, seed) if shared is None else fit_shared(sc, name, seed)))
        return cache[name, seed]

    return fit


@pytest.fixture
def run_row():
    """``run_row(seed, start, method="hmmr", hmms=1, **columns)``: one hand-made row of
    ``runs.csv`` (every metric 1.0, a success without a switch), for the statistics and the
    report's verdicts."""

    def row(seed, start, method="hmmr", hmms=1, **kw):
        base = {"scenario": "sc", "seed": seed, "hmms": hmms, "start": start, "method": method, "success": True,
                "switched": False, "m1": 1.0, "m2": 1.0, "m3": 1.0, "decision_time": 3, "completion": 0.1,
                "overcommit": 0.2}
        return {**base, **kw}

    return row


@contextlib.contextmanager
def capturing_figures():
    """Keep every figure that :mod:`hmmr_bullet.output.figures` writes in this process, as
    ``{file name: matplotlib Figure}``, so a test can read the drawn axes (the writer closes
    the figure, which leaves its axes, lines and legends intact). Figures drawn in another
    process (a forked figure pool) are not seen: run the commands with one worker."""
    from hmmr_bullet.output import figure_layout, figures, push_figures

    drawn = {}
    save = figure_layout.save_figure  # the one function every figure is written through

    def keep(fig, path):
        written = save(fig, path)
        drawn[Path(written).name] = fig
        return written

    with pytest.MonkeyPatch.context() as mp:
        for drawing in (figures, push_figures):  # the modules of the figure functions
            mp.setattr(drawing, "save_figure", keep)
        yield drawn


@pytest.fixture
def fresh_python():
    """``fresh_python(code, timeout=300)``: ``python -c code`` in a fresh interpreter (nothing
    imported yet); its stdout, once it exited 0 (else the test fails with its stderr)."""

    def run(code: str, timeout: float = 300) -> str:
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout)
        assert out.returncode == 0, out.stderr
        return out.stdout

    return run


@contextlib.contextmanager
def spawning():
    """``with spawning() as start``: ``start(code, arg, ready, cwd=None)`` runs ``python -c code
    arg`` in another process and returns it (a Popen) once it has printed the line ``ready``;
    the processes still running are killed when the block ends."""
    procs = []

    def start(code: str, arg, ready: str, cwd=None) -> subprocess.Popen:
        p = subprocess.Popen([sys.executable, "-c", code, str(arg)], stdout=subprocess.PIPE, text=True, cwd=cwd)
        procs.append(p)
        assert p.stdout.readline() == ready + "\n"
        return p

    try:
        yield start
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
            p.wait(timeout=10)


@pytest.fixture
def spawned():
    """:func:`spawning`'s ``start`` for one test: its processes are killed at the test's end."""
    with spawning() as start:
        yield start


@pytest.fixture(scope="session")
def spawner():
    """:func:`spawning` itself, for a fixture of wider scope than a test's to start processes
    that live as long as it does."""
    return spawning


@pytest.fixture
def drawn_figures():
    """The figures written during the test (:func:`capturing_figures`), by file name."""
    with capturing_figures() as drawn:
        yield drawn


@pytest.fixture
def uncompilable_rule():
    """A registered rule (calinon's numpy step) whose compiled twin reads a field the loop
    does not pass; its name, unregistered after the test."""
    from hmmr_bullet.core import blocks
    from hmmr_bullet.core.activation import RULES, Calinon, register

    class Uncompilable(Calinon):
        name = "uncompilable_test"

        def step(self, h, log_h, log_n, belief=None):
            return super().step(h, log_h, log_n)

        @staticmethod
        @blocks.compiled
        def kernel_step(a, ln, h, log_h, log_alpha, star_prev, star, m, R, w):
            a[0, 0] = R.no_such_field

    register(Uncompilable)
    yield Uncompilable.name
    del RULES[Uncompilable.name]


@pytest.fixture(scope="session")
def _table_run(tmp_path_factory, small_table):
    from hmmr_bullet.experiments.table import run_table
    from hmmr_bullet.output.report_set import write_table

    res = run_table(small_table, workers=1, progress=False)
    with capturing_figures() as figs:
        out = write_table(res, tmp_path_factory.mktemp("table"))[0].parent
    return (res, out), figs


@pytest.fixture(scope="session")
def small_run(_table_run):
    """The small table (``small_table``) run in this process and written with its figures,
    computed once per session: ``(TableResult, output folder)``."""
    return _table_run[0]


@pytest.fixture(scope="session")
def table_figures(_table_run):
    """The figures of ``small_run``, ``{file name: Figure}``."""
    return _table_run[1]


@pytest.fixture(scope="session")
def worker_table():
    """A table of three jobs whose results hold every kind of thing a job sends back but the
    second HMM's rows (runs, a line-only job, a decision map, a crossing, kinematic runs on
    the arm, the first seed's rollouts), for the tests that run the same jobs in other
    processes: the two HMMs give rows as the others do, at the cost of m_shape's fits."""
    from hmmr_bullet.experiments.table import TableConfig

    return TableConfig(scenarios=("v_shape", "s_shape"), methods=("gmm", "hmmr"), seeds=(0,), grid=3,
                       sweep_step=0.25, sim="kinematic", sweep_seeds=2)


@pytest.fixture(scope="session")
def worker_tables(tmp_path_factory, worker_table):
    """``worker_table`` run in this process and in a pool of 2 worker processes, written
    without figures, computed once per session: ``{workers: (TableResult, output folder)}``."""
    from hmmr_bullet.experiments.table import run_table
    from hmmr_bullet.output.report_set import write_table

    out = {}
    for workers in (1, 2):
        res = run_table(worker_table, workers=workers, progress=False)
        out[workers] = (res, write_table(res, tmp_path_factory.mktemp(f"table{workers}"), figures=False)[0].parent)
    return out


@pytest.fixture(scope="session")
def same_table_files():
    """``same(one, two)``: asserts that two written tables hold the same files (figures
    included), byte for byte, and the same report.json but for its wall times."""
    import json

    def same(one: Path, two: Path) -> None:
        names = sorted(str(p.relative_to(one)) for p in one.rglob("*") if p.is_file())
        assert names == sorted(str(p.relative_to(two)) for p in two.rglob("*") if p.is_file())
        for name in set(names) - {"report.json"}:
            assert (one / name).read_bytes() == (two / name).read_bytes(), name
        reports = [json.loads((d / "report.json").read_text()) for d in (one, two)]
        for r in reports:
            del r["wall_time_s"]
            for f in r["fits"]:
                del f["fit_time"]
        assert reports[0] == reports[1] and reports[0]["fits"]

    return same


@pytest.fixture(scope="session")
def pushed_table(tmp_path_factory):
    """A table that pushes the arm (the perturbation section): v_shape, calinon and hmmr, seeds
    0-1, physics, written with its figures; computed once per session:
    ``(TableResult, output folder, {file name: Figure})``."""
    from hmmr_bullet.experiments.table import TableConfig, run_table
    from hmmr_bullet.output.report_set import write_table

    cfg = TableConfig(scenarios=("v_shape",), methods=("calinon", "hmmr"), seeds=(0, 1), grid=0, sweep_step=0.25,
                      sweep_seeds=2)
    res = run_table(cfg, workers=1, progress=False)
    out = tmp_path_factory.mktemp("pushed")
    with capturing_figures() as figs:
        write_table(res, out)
    return res, out, figs


@pytest.fixture
def fifo(tmp_path):
    """``fifo(name)``: a named pipe at ``tmp_path / name``. Reading one waits for a writer, so
    a thread opens each for writing as soon as a reader does, and closes it: code that reads
    a pipe it should have refused gets an empty file and fails the test, never hangs it."""
    import os
    import threading
    import time

    made, stop = [], threading.Event()

    def unblock():
        while not stop.is_set():
            for path in list(made):
                try:
                    os.close(os.open(path, os.O_WRONLY | os.O_NONBLOCK))  # ENXIO until a reader opens it
                except OSError:
                    pass
            time.sleep(0.02)

    threading.Thread(target=unblock, daemon=True).start()

    def make(name: str):
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        os.mkfifo(path)
        made.append(path)
        return path

    yield make
    stop.set()


@pytest.fixture
def unwritable(tmp_path, monkeypatch):
    """The test runs in ``tmp_path``, which holds ``afile`` (a file, where a path may want a
    folder), ``gone`` (a link to nothing) and ``shut``, a folder the process may not write
    into: ``os.access`` says so, as it says to a user without the permission (the tests may
    run as root, who may write anywhere)."""
    import os

    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").touch()
    (tmp_path / "gone").symlink_to(tmp_path / "nowhere")
    (tmp_path / "shut").mkdir()
    shut, access = os.path.realpath(tmp_path / "shut"), os.access

    def fake(path, mode, *args, **kwargs):
        if mode & os.W_OK and os.path.realpath(path) == shut:
            return False
        return access(path, mode, *args, **kwargs)

    monkeypatch.setattr(os, "access", fake)
    return tmp_path


@pytest.fixture
def survives_its_parent(tmp_path):
    """``survives_its_parent(code, timeout)``: run ``code`` in a fresh interpreter (it prints the
    pid of the child process it started, then waits), kill it with SIGKILL, and say whether the
    child is still alive ``timeout`` seconds later (then it is killed)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    def run(code: str, timeout: float) -> bool:
        parent = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, cwd=tmp_path)
        child = int(parent.stdout.readline())
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait(timeout=10)
        end = time.time() + timeout
        while time.time() < end:
            try:
                os.kill(child, 0)
            except ProcessLookupError:
                return False
            time.sleep(0.1)
        os.kill(child, signal.SIGKILL)
        return True

    return run


class RosBags:
    """Writers of ROS 1 and ROS 2 bags for the tests (rosbags, no ROS), and a Panda's recordings:
    :attr:`panda_types`, a folder of type folders (``left``, ``right``) holding 3 ROS 2 bags each
    (mcap and sqlite3) of ``/joint_states``, the arm's joints in a shuffled order with two finger
    joints, moving from home to a goal per type at :attr:`RATE` Hz."""

    RATE = 50.0  # Hz

    def __init__(self, root: Path):
        import numpy as np
        from rosbags.typesys import Stores, get_typestore

        from hmmr_bullet.robot import describe

        self.ros2, self.ros1 = get_typestore(Stores.ROS2_HUMBLE), get_typestore(Stores.ROS1_NOETIC)
        self.panda = describe("panda")
        self.home = np.asarray(self.panda.home, dtype=float)
        self.left = self.home + [0.4, 0.2, 0, -0.2, 0, 0.2, 0]
        self.right = self.home + [-0.4, 0.2, 0, -0.2, 0, 0.2, 0]
        self._root = root
        self._types = None

    def header(self, store, t: float, frame: str = ""):
        stamp = store.types["builtin_interfaces/msg/Time"](sec=int(t), nanosec=int(round((t % 1) * 1e9)))
        H = store.types["std_msgs/msg/Header"]
        return H(seq=0, stamp=stamp, frame_id=frame) if store is self.ros1 else H(stamp=stamp, frame_id=frame)

    def write(self, path, topic, msgtype, messages, ros1=False, mcap=True):
        """``messages``: (time s, message) pairs, written with the receive time 1 ms after the stamp."""
        from rosbags.rosbag1 import Writer as Writer1
        from rosbags.rosbag2 import StoragePlugin, Writer

        store = self.ros1 if ros1 else self.ros2
        storage = StoragePlugin.MCAP if mcap else StoragePlugin.SQLITE3
        with (Writer1(path) if ros1 else Writer(path, version=9, storage_plugin=storage)) as w:
            conn = w.add_connection(topic, msgtype, typestore=store)
            for t, msg in messages:
                data = store.serialize_ros1(msg, msgtype) if ros1 else store.serialize_cdr(msg, msgtype)
                w.write(conn, int(round((t + 1e-3) * 1e9)), data)
        return path

    def joint_path(self, q0, q1, seconds=1.5, rest=0.3):
        """Times (T,) and joint angles (T, 7) from q0 to q1 with rest at both ends, at RATE."""
        import numpy as np

        t = np.arange(int(seconds * self.RATE)) / self.RATE
        s = np.clip((t - rest) / (seconds - 2 * rest), 0, 1)
        s = s * s * (3 - 2 * s)
        return t, np.asarray(q0)[None] + s[:, None] * (np.asarray(q1) - np.asarray(q0))[None]

    def joint_states(self, t, q, names=None, ros1=False):
        """JointState messages (ROS 2, or ROS 1), stamped from 1000 s, the Panda's joints shuffled
        with two finger joints (or ``names`` for q's columns, in order)."""
        import numpy as np

        store = self.ros1 if ros1 else self.ros2
        JS = store.types["sensor_msgs/msg/JointState"]
        if names is None:
            names = list(self.panda.joints) + ["panda_finger_joint1", "panda_finger_joint2"]
            q = np.hstack([q, np.full((len(q), 2), 0.02)])
        order = np.random.default_rng(0).permutation(len(names))
        return [(1000.0 + tk, JS(header=self.header(store, 1000.0 + tk), name=[names[i] for i in order],
                                 position=np.asarray(qk, float)[order], velocity=np.array([], float),
                                 effort=np.array([], float))) for tk, qk in zip(t, q)]

    @property
    def panda_types(self) -> Path:
        if self._types is None:
            import numpy as np

            root = self._root / "panda_types"
            rng = np.random.default_rng(1)
            for kind, goal in (("left", self.left), ("right", self.right)):
                (root / kind).mkdir(parents=True)
                for n in range(3):
                    t, q = self.joint_path(self.home, goal + rng.normal(0, 0.01, 7))
                    self.write(root / kind / f"rec{n}", "/joint_states", "sensor_msgs/msg/JointState",
                               self.joint_states(t, q), mcap=n % 2 == 0)
            self._types = root
        return self._types


@pytest.fixture(scope="session")
def ros_bags(tmp_path_factory) -> RosBags:
    """Bag writers and a Panda's recorded demonstrations (:class:`RosBags`), built once."""
    return RosBags(tmp_path_factory.mktemp("ros_bags"))
