"""Process pools: ours (:class:`hmmr_bullet.processes.Pool`, workers set up by its
``setup_child``: fork for ``sim``, ``table`` and the figures) against joblib's loky
and multiprocessing backends, on what the tests require of a pool.

1. startup + dispatch: a fresh pool of 2 workers running 200 tiny jobs (with ``--dask``: a
   Dask ``LocalCluster`` too, directly and as joblib's backend);
2. a worker ready to work: 2 workers that each load what a job needs (a table job: the fit's
   libraries and the compiled loop, then its thread pools are read; a sim job: a PyBullet arm);
3. results byte-identical for 1 and 2 workers, in submission order;
4. BLAS and OpenMP at one thread in a worker that loaded the fit's libraries;
5. workers gone after SIGKILL of the parent, and after SIGTERM with the CLI's handler (which
   turns it into a KeyboardInterrupt). SIGTERM without a handler ends the parent as SIGKILL
   does (no Python code runs), so it is not repeated.

Times are medians of ``--repeats`` runs, the variants interleaved in each run; ratios are
against our pool for the same use, measured in the same run. 2a is the slow part (each
spawned worker imports the fit's libraries), hence its own, smaller number of runs.

Run: ``python benchmarks/bench_pools.py [--repeats 5] [--heavy-repeats 3] [--dask] [--skip-death]``.
"""

from __future__ import annotations

import argparse
import logging
import multiprocessing
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
logging.getLogger("hmmlearn").setLevel(logging.ERROR)
# joblib's multiprocessing backend forks a parent that has threads (loky's, numba's): it warns
warnings.filterwarnings("ignore", message=".*fork.*")
# numpy and the package are imported where they are used: a spawned worker re-imports this
# module as its __main__, and should pay for what its job loads, not for this script's imports

WORKERS = 2
TINY_JOBS = 200


# ---------------------------------------------------------------------------- jobs (top level: picklable)
def tiny(i: int) -> float:
    return float(i) ** 0.5


def thread_pools() -> list[tuple[str, int]]:
    """(library API, threads) of every thread pool loaded in this process."""
    from threadpoolctl import threadpool_info

    return sorted({(p["internal_api"], p["num_threads"]) for p in threadpool_info()})


def fit_libs() -> None:
    """The fit's libraries (each brings its thread pools: OpenBLAS, scikit-learn's OpenMP)."""
    import hmmlearn.hmm  # noqa: F401
    import scipy.linalg  # noqa: F401
    import sklearn.cluster  # noqa: F401


def table_libs() -> None:
    """What a table job loads before it fits: the fit's libraries and the compiled loop (what
    ``table`` loads before it forks its workers)."""
    from hmmr_bullet.experiments.table import load_job_libraries

    load_job_libraries()


_arm = None


def sim_arm() -> None:
    """What a sim worker does once: open its own headless Baxter."""
    global _arm
    if _arm is None:
        from hmmr_bullet.robot import Arm, describe

        _arm = Arm(describe("baxter"))


def ready(payload: str) -> tuple[int, list]:
    """A worker's first job: load ``payload`` and hold the worker a moment (each of the two
    jobs lands on its own worker); returns its pid and, after the fit's libraries, its thread pools."""
    {"table": table_libs, "fit": fit_libs, "sim": sim_arm}[payload]()
    time.sleep(0.2)
    return os.getpid(), thread_pools() if payload != "sim" else []


def seeded(seed: int):
    """A seeded job whose floats go through BLAS; the later seeds finish first."""
    import numpy as np

    time.sleep(0.02 * (8 - seed % 8))
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(60, 60))
    return np.linalg.solve(a @ a.T + np.eye(60), rng.normal(size=60))


def light_init(parent: int | None) -> None:
    """setup_child without its imports (SIGTERM to default, a thread that watches the
    parent): the cost of the mechanism alone."""
    import threading

    def watch():
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if parent is not None:  # None: forkserver, whose workers are the fork server's children
        threading.Thread(target=watch, daemon=True).start()


def busy(marks: str) -> None:
    """A long job that says it is running (a file named by its pid in ``marks``)."""
    Path(marks, str(os.getpid())).touch()
    time.sleep(60)


# ---------------------------------------------------------------------------- pools
def ours(method: str, fn, args, pin: bool = False) -> list:
    """Our pool: submit everything, collect as they finish, return in submission order.
    ``pin``: workers set up as the table's and sim's are (BLAS pinned, which loads the fit's
    libraries); without it, as the figures' are. ``"forkserver"``, which the Pool refuses
    (its workers cannot watch their parent), runs on a bare ``ProcessPoolExecutor``."""
    if method != "forkserver":
        from hmmr_bullet.processes import Pool

        with Pool(WORKERS, start=method, pin_blas=pin, log_level=logging.ERROR) as pool:
            return pool.map(fn, args)
    pool = ProcessPoolExecutor(WORKERS, mp_context=multiprocessing.get_context(method), initializer=light_init,
                               initargs=(None,))
    try:
        futures = {pool.submit(fn, a): n for n, a in enumerate(args)}
        out = [None] * len(futures)
        for f in as_completed(futures):
            out[futures[f]] = f.result()
    finally:
        pool.shutdown(wait=False, cancel_futures=True)
    return out


def kill_loky() -> None:
    """Stop joblib's reusable loky executor, so that the next call starts fresh workers."""
    from joblib.externals.loky import reusable_executor

    if reusable_executor._executor is not None:
        reusable_executor._executor.shutdown(wait=True, kill_workers=True)


def joblib_run(backend: str, fn, args, init=None, fresh: bool = True, **kw) -> list:
    """``joblib.Parallel`` (``fresh``: on new loky workers); ``init``: (initializer, initargs)."""
    from joblib import Parallel, delayed

    if fresh and backend == "loky":
        kill_loky()
    if init is not None:
        kw.update(initializer=init[0], initargs=init[1])
    return Parallel(n_jobs=WORKERS, backend=backend, **kw)(delayed(fn)(a) for a in args)


def dask_run(fn, args, via_joblib: bool = False) -> list:
    """A Dask ``LocalCluster`` of ``WORKERS`` single-threaded processes, started and closed
    here (``via_joblib``: through joblib's dask backend)."""
    import distributed
    from joblib import Parallel, delayed, parallel_config

    with distributed.LocalCluster(n_workers=WORKERS, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=logging.ERROR) as cluster, distributed.Client(cluster) as client:
        if via_joblib:
            with parallel_config(backend="dask"):
                return Parallel(n_jobs=WORKERS)(delayed(fn)(a) for a in args)
        return client.gather(client.map(fn, list(args), pure=False))


def heavy_init() -> tuple:
    """The Pool's worker set-up with BLAS pinned (table's and sim's), as an initializer."""
    from hmmr_bullet.processes import setup_child

    return setup_child, (os.getpid(), logging.ERROR, True)


def row(name: str, value: str, ratio: str = "", note: str = "") -> None:
    print(f"  {name:50s} {value:>10s} {ratio:>8s}  {note}")


# ---------------------------------------------------------------------------- 1, 2, 4: times, thread pools
def bench_times(repeats: int, heavy_repeats: int, dask: bool) -> None:
    from joblib import parallel_config

    table_libs()  # what forked workers inherit: table loads it before it forks (sim has it too)
    sim_arm()
    global _arm
    _arm.close()  # sim closes its arm before it forks
    _arm = None
    init = heavy_init()

    sections = [
        (f"1. a fresh pool of {WORKERS} workers, {TINY_JOBS} tiny jobs (ratio: against ours fork)", repeats, {
            "ours fork (sim, figures)": lambda: ours("fork", tiny, range(TINY_JOBS)),
            "ours spawn": lambda: ours("spawn", tiny, range(TINY_JOBS)),
            "ProcessPoolExecutor forkserver": lambda: ours("forkserver", tiny, range(TINY_JOBS)),
            "joblib loky, fresh workers": lambda: joblib_run("loky", tiny, range(TINY_JOBS)),
            "joblib loky, reused workers (a second call)":
                lambda: joblib_run("loky", tiny, range(TINY_JOBS), fresh=False),
            "joblib multiprocessing (fork)": lambda: joblib_run("multiprocessing", tiny, range(TINY_JOBS)),
            **({"Dask LocalCluster (client.map)": lambda: dask_run(tiny, range(TINY_JOBS)),
                "joblib dask backend on a LocalCluster": lambda: dask_run(tiny, range(TINY_JOBS), True)}
               if dask else {}),
        }),
        (f"2a. {WORKERS} workers ready for a table job: fit libraries, compiled loop (ratio: against ours spawn)",
         heavy_repeats, {
             "ours spawn + setup_child": lambda: ours("spawn", ready, ["table"] * WORKERS, pin=True),
             "ours fork + setup_child (table)": lambda: ours("fork", ready, ["table"] * WORKERS, pin=True),
             "joblib loky + setup_child": lambda: joblib_run("loky", ready, ["table"] * WORKERS, init),
         }),
        (f"2b. {WORKERS} workers ready for a sim job: a headless Baxter (ratio: against ours fork)", repeats, {
            "ours fork + setup_child (sim)": lambda: ours("fork", ready, ["sim"] * WORKERS, pin=True),
            "ours spawn, initializer without the fit's imports": lambda: ours("spawn", ready, ["sim"] * WORKERS),
            "joblib loky, no initializer": lambda: joblib_run("loky", ready, ["sim"] * WORKERS),
        }),
    ]
    joblib_run("loky", tiny, range(4))  # loky's first use imports its modules in this process: untimed
    pools: dict[str, list] = {}
    for title, runs_of, fns in sections:
        times: dict[str, list[float]] = {}
        for _ in range(runs_of):
            for name, fn in fns.items():
                t0 = time.perf_counter()
                out = fn()
                times.setdefault(name, []).append(time.perf_counter() - t0)
                if title.startswith("2a"):
                    pools[name] = sorted(set().union(*(set(p) for _, p in out)))
        kill_loky()
        print(f"\n{title}")
        base = statistics.median(next(iter(times.values())))
        for name, ts in times.items():
            t = statistics.median(ts)
            row(name, f"{t * 1000:.0f} ms", f"{t / base:.2f}x", f"runs {min(ts) * 1000:.0f}-{max(ts) * 1000:.0f} ms")
    print("\n4. thread pools of a worker once the fit's libraries are loaded (API: threads)")

    def loky_inner():
        with parallel_config(backend="loky", inner_max_num_threads=1):
            return joblib_run("loky", ready, ["fit"] * WORKERS)

    for name, fn in {"joblib loky, defaults": lambda: joblib_run("loky", ready, ["fit"] * WORKERS),
                     "joblib loky, inner_max_num_threads=1": loky_inner}.items():
        pools[name] = sorted(set().union(*(set(p) for _, p in fn())))
    kill_loky()
    for name, p in pools.items():
        row(name, "", "", ", ".join(f"{a}: {n}" for a, n in p))
    from joblib.externals.loky import cpu_count

    print(f"  (loky's default is cpu_count() // n_jobs = {cpu_count()} // {WORKERS} threads: one here only "
          "because this machine has 2 cores)")


# ---------------------------------------------------------------------------- 3: results
def bench_results() -> None:
    seeds = list(range(8))

    def raw(arrays):  # each array's bytes, in order (a pickle of the list would also record shared dtypes)
        return [(a.dtype.str, a.shape, a.tobytes()) for a in arrays]

    one = raw([seeded(s) for s in seeds])
    print("\n3. 8 seeded BLAS jobs (the later ones finish first) on 2 workers against 1 in this process")
    for name, fn in {"ours spawn": lambda: ours("spawn", seeded, seeds),
                     "ours fork": lambda: ours("fork", seeded, seeds),
                     "joblib loky (return_as='list', the default)": lambda: joblib_run("loky", seeded, seeds),
                     "joblib multiprocessing": lambda: joblib_run("multiprocessing", seeded, seeds),
                     "joblib loky, return_as='generator_unordered'":
                         lambda: list(joblib_run("loky", seeded, seeds, return_as="generator_unordered"))}.items():
        out = raw(fn())
        verdict = ("byte-identical" if out == one else
                   "same arrays, completion order" if sorted(out) == sorted(one) else "DIFFERENT")
        row(name, "", "", verdict)
    kill_loky()


# ---------------------------------------------------------------------------- 5: parent death
PARENT = r"""
import logging, os, signal, sys
sys.path.insert(0, {here!r})
from bench_pools import busy, fit_libs, heavy_init, joblib_run, ours

if __name__ == "__main__":  # spawned workers import this file again
    variant, cli, marks = sys.argv[1], sys.argv[2] == "cli", sys.argv[3]
    if cli:
        def _term(*a):
            raise KeyboardInterrupt
        signal.signal(signal.SIGTERM, _term)
    if "fork" in variant or "multiprocessing" in variant:
        fit_libs()  # a forking parent (sim's, the figures') has loaded them: its workers inherit them
    try:
        if variant.startswith("ours"):
            ours(variant.split()[1], busy, [marks] * 4, pin=True)
        else:
            joblib_run(variant.split()[1], busy, [marks] * 4, heavy_init() if "setup_child" in variant else None)
    except KeyboardInterrupt:
        sys.exit(130)
"""


def _descendants(pid: int) -> set[int]:
    kids: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                status = (entry / "status").read_text()
            except OSError:
                continue
            ppid = next(int(ln.split()[1]) for ln in status.splitlines() if ln.startswith("PPid:"))
            kids.setdefault(ppid, []).append(int(entry.name))
    out, todo = set(), [pid]
    while todo:
        for c in kids.get(todo.pop(), []):
            if c not in out:
                out.add(c)
                todo.append(c)
    return out


def _alive(pid: int) -> bool:
    try:
        return "zombie" not in Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False


def bench_death(wait: float = 3.0) -> None:
    """Every variant x signal at once: start the parents, wait until each has two busy
    workers, signal them all, then watch what is left for ``wait`` seconds."""
    variants = ["ours spawn", "ours fork", "joblib loky", "joblib loky + setup_child", "joblib multiprocessing"]
    signals = [("SIGKILL", signal.SIGKILL, "none"), ("SIGTERM, CLI handler", signal.SIGTERM, "cli")]
    print(f"\n5. a parent with 2 busy workers is signalled: its descendants (workers and helpers) "
          f"still alive after {wait:.0f} s")
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp, "parent.py")
        script.write_text(PARENT.format(here=str(Path(__file__).resolve().parent)))
        cases = []
        for v in variants:
            for label, sig, handler in signals:
                marks = Path(tmp, str(len(cases)))
                marks.mkdir()
                proc = subprocess.Popen([sys.executable, str(script), v, handler, str(marks)],
                                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                cases.append({"name": v, "signal": label, "sig": sig, "proc": proc, "marks": marks})
        end = time.time() + 120
        while time.time() < end and not all(len(list(c["marks"].iterdir())) >= 2 for c in cases):
            time.sleep(0.1)
        for c in cases:
            c["tree"] = _descendants(c["proc"].pid)
            c["busy"] = len(list(c["marks"].iterdir()))
            os.kill(c["proc"].pid, c["sig"])
        t0 = time.time()
        while time.time() - t0 < wait:
            for c in cases:
                if "gone" not in c and not any(_alive(p) for p in c["tree"]) and c["proc"].poll() is not None:
                    c["gone"] = time.time() - t0
            time.sleep(0.1)
        for c in cases:
            left = {p for p in c["tree"] if _alive(p)}
            parent = "" if c["proc"].poll() is not None else ", the parent has not exited"
            status = f"all gone in {c['gone']:.1f} s" if "gone" in c else f"{len(left)} of {len(c['tree'])} LEFT"
            row(f"{c['name']}, {c['signal']}", "", "", f"{status}{parent} ({c['busy']} workers were busy)")
            for p in left | ({c["proc"].pid} if c["proc"].poll() is None else set()):
                try:
                    os.kill(p, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            c["proc"].wait()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--heavy-repeats", type=int, default=3,
                    help="runs of 2a, whose spawned workers each import the fit's libraries")
    ap.add_argument("--dask", action="store_true", help="add a Dask LocalCluster to 1 (seconds a run)")
    ap.add_argument("--skip-death", action="store_true", help="leave out the parent-death checks (5)")
    args = ap.parse_args()
    import joblib

    t0 = time.perf_counter()
    print(f"process pools: {WORKERS} workers, {len(os.sched_getaffinity(0))} cores, joblib {joblib.__version__}; "
          f"medians of {args.repeats} runs ({args.heavy_repeats} for 2a)")
    bench_times(args.repeats, args.heavy_repeats, args.dask)
    bench_results()
    if not args.skip_death:
        bench_death()
    print(f"\n({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
