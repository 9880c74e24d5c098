"""hmmr_bullet.processes.Pool, the one pool of table's jobs, sim's runs and the figures: results
in submission order (or with their keys), workers set up as asked, dying with their parent,
and stopped at once on an error, an interruption or stop()."""

from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import time

import pytest

from hmmr_bullet.processes import Pool


def _late_first(i: int) -> tuple[int, int]:
    """``(i, pid)``, the lower ``i`` the later: the first submitted finish last."""
    time.sleep(0.05 * (6 - i))
    return i * i, os.getpid()


def _fails(i: int) -> int:
    if i == 1:
        raise ValueError(f"job {i} failed")
    time.sleep(30)
    return i


def _mark(path: str) -> None:
    with open(path, "a") as f:
        f.write(f"{os.getpid()}\n")


def _gone(procs, timeout: float = 10.0) -> bool:
    end = time.time() + timeout
    while time.time() < end:
        if not any(p.is_alive() for p in procs):
            return True
        time.sleep(0.05)
    return False


def test_map_returns_in_submission_order_from_other_processes():
    ticks = []
    with Pool(2, start="fork", pin_blas=False) as pool:
        out = pool.map(_late_first, range(6), progress=lambda: ticks.append(1))
    assert [v for v, _ in out] == [i * i for i in range(6)]
    assert os.getpid() not in {pid for _, pid in out}
    assert len(ticks) == 6


def test_as_completed_yields_every_key_with_its_result_as_jobs_finish():
    jobs = {f"job{i}": (i,) for i in range(6)}
    with Pool(2, start="fork", pin_blas=False) as pool:
        got = list(pool.as_completed(_late_first, jobs))
    assert sorted(k for k, _ in got) == sorted(jobs)
    assert {k: v for k, (v, _) in got} == {f"job{i}": i * i for i in range(6)}
    assert got[0][0] != "job0"  # the first submitted sleeps longest: not the first to finish


# a bound method of a logger pickles by the logger's name: a spawned worker calls its own
_hmmlearn_level = logging.getLogger("hmmlearn").getEffectiveLevel


def test_spawned_workers_run_jobs_and_take_the_log_level():
    assert _hmmlearn_level() != logging.CRITICAL
    with Pool(1, start="spawn", pin_blas=False, log_level=logging.CRITICAL) as pool:
        assert pool.submit(os.getpid).result() != os.getpid()
        assert pool.submit(_hmmlearn_level).result() == logging.CRITICAL


def test_forked_workers_take_the_log_level_pin_blas_then_run_init(tmp_path):
    from threadpoolctl import threadpool_info

    marks = tmp_path / "init"
    with Pool(1, start="fork", log_level=logging.CRITICAL, init=_mark, initargs=(str(marks),)) as pool:
        assert pool.submit(_hmmlearn_level).result() == logging.CRITICAL
        pools = pool.submit(threadpool_info).result()
        pid = pool.submit(os.getpid).result()
    assert pools and all(p["num_threads"] == 1 for p in pools), pools
    assert marks.read_text().split() == [str(pid)]  # init ran once, in the worker


def test_an_error_in_a_job_stops_the_workers_and_is_raised():
    with pytest.raises(ValueError, match="job 1 failed"):
        with Pool(2, start="fork", pin_blas=False) as pool:
            pool.submit(int)  # the workers exist from here on
            procs = pool.processes
            pool.map(_fails, range(4))
    assert procs and _gone(procs, timeout=5)


def test_an_interruption_in_the_block_stops_the_workers_at_once():
    with pytest.raises(KeyboardInterrupt):
        with Pool(2, start="fork", pin_blas=False) as pool:
            pool.submit(time.sleep, 30)
            procs = pool.processes
            raise KeyboardInterrupt
    assert procs and _gone(procs, timeout=5)
    assert pool.processes == []


def test_closing_as_completed_early_stops_the_workers():
    """What run_jobs does on an error of its own: the generator is closed, the workers stop."""
    pool = Pool(2, start="fork", pin_blas=False)
    results = pool.as_completed(time.sleep, {"quick": (0,), **{k: (30,) for k in range(4)}})
    assert next(results) == ("quick", None)
    procs = pool.processes
    assert procs and all(p.is_alive() for p in procs)
    results.close()
    assert _gone(procs, timeout=5)


def test_stop_twice_and_after_shutdown_is_safe():
    pool = Pool(1, start="fork", pin_blas=False)
    pool.submit(time.sleep, 30)
    procs = pool.processes
    pool.stop()
    pool.stop()
    assert procs and not any(p.is_alive() for p in procs)
    done = Pool(1, start="fork", pin_blas=False)
    assert done.submit(abs, -3).result() == 3
    done.shutdown()
    done.stop()
    done.stop()


@pytest.mark.parametrize("start", ["fork", "spawn"])
def test_a_worker_dies_with_its_killed_parent(start, survives_its_parent):
    """kill -9 of the pool's owner: its busy worker notices within a second and exits."""
    code = ("import time\n"
            "from hmmr_bullet.processes import Pool\n"
            f"pool = Pool(1, start={start!r}, pin_blas=False)\n"
            "pool.submit(time.sleep, 60)\n"
            "print(*(p.pid for p in pool.processes), flush=True)\n"
            "time.sleep(60)\n")
    assert not survives_its_parent(code, timeout=15), "the worker outlived its parent"


@pytest.mark.parametrize("start", ["forkserver", "thread", None])
def test_only_fork_or_spawn_start_a_pool(start):
    with pytest.raises(ValueError, match="start: expected one of fork, spawn"):
        Pool(1, start=start)


@pytest.mark.parametrize("workers", [0, -1, True, 1.5])
def test_a_pool_has_at_least_one_worker(workers):
    with pytest.raises(ValueError, match="workers: expected an integer >= 1"):
        Pool(workers, start="fork")


# --- a worker's set-up (setup_child): BLAS pinned for life, stopped even when deaf to SIGTERM ---

def test_a_worker_has_every_thread_pool_at_one_thread_including_the_fits():
    # in a fresh interpreter (nothing of the fit loaded yet: the package imports it lazily),
    # set up as the pools set up a worker, then load what a fit loads and look at the pools
    code = """
import json, logging, os
from hmmr_bullet.processes import setup_child
setup_child(os.getppid(), logging.ERROR, pin_blas=True)
import hmmlearn.hmm, sklearn.cluster, scipy.linalg, scipy.signal
from threadpoolctl import threadpool_info
print(json.dumps([(p["internal_api"], p["num_threads"]) for p in threadpool_info()]))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    pools = json.loads(out.stdout)
    assert {"openblas", "openmp"} <= {api for api, _ in pools}, pools  # numpy's and scipy's BLAS, sklearn's OpenMP
    assert all(n == 1 for _, n in pools), pools


def _deaf_to_sigterm(ready: str):
    import pathlib
    import signal

    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    pathlib.Path(ready).touch()


def test_stop_stops_a_worker_that_ignores_sigterm(tmp_path, monkeypatch):
    """A worker that cannot act on SIGTERM (blocked, or not yet past its start) is killed
    once its grace is over (shortened here: the worker ignores it either way)."""
    import time

    from hmmr_bullet import processes
    from hmmr_bullet.processes import Pool

    monkeypatch.setattr(processes, "STOP_GRACE", 0.2)
    ready = tmp_path / "deaf"
    pool = Pool(1, start="fork", init=_deaf_to_sigterm, initargs=(str(ready),), pin_blas=False)
    pool.submit(time.sleep, 60)
    end = time.time() + 20
    while not ready.exists() and time.time() < end:  # SIGTERM is ignored from here on
        time.sleep(0.02)
    procs = pool.processes
    assert ready.exists() and procs and all(p.is_alive() for p in procs)
    pool.stop()
    assert not any(p.is_alive() for p in procs)
    assert all(p.exitcode == -9 for p in procs)  # killed, not terminated


def test_setup_child_lets_sigterm_end_a_forked_worker():
    """setup_child puts SIGTERM back to its default: a forked worker must not inherit the
    CLI's handler, which turns SIGTERM into a KeyboardInterrupt."""
    import signal

    code = """
import logging, os, signal, sys, time
signal.signal(signal.SIGTERM, lambda *a: None)  # what the parent had
from hmmr_bullet.processes import setup_child
setup_child(os.getppid(), logging.ERROR, pin_blas=False)
print("ready", flush=True)
time.sleep(60)
"""
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=10) == -signal.SIGTERM


def test_a_sigterm_before_a_worker_is_set_up_ends_it_and_runs_none_of_the_parents_code():
    # a forked child inherits the CLI's handler (SIGTERM -> KeyboardInterrupt): a SIGTERM that
    # arrived before its set-up would raise in the copy of the parent's stack, and the parent's
    # code would go on in the child. Started inside interrupts_blocked, the child holds the
    # signal until die_with, which ends it.
    code = """
import os, signal, sys
from hmmr_bullet.processes import die_with, interrupts_blocked

def cli_handler(signum, frame):
    raise KeyboardInterrupt

signal.signal(signal.SIGTERM, cli_handler)

def child():  # as a pool's worker: it never returns into the parent's stack
    try:
        os.kill(os.getpid(), signal.SIGTERM)  # before the set-up
        die_with(os.getppid())
        os._exit(0)
    except KeyboardInterrupt:
        os._exit(3)  # the parent's code would run on from here

for guarded in (True, False):
    if guarded:
        with interrupts_blocked():
            pid = os.fork()
            if pid == 0:
                child()
    else:
        pid = os.fork()
        if pid == 0:
            child()
    _, status = os.waitpid(pid, 0)
    print(os.WTERMSIG(status) if os.WIFSIGNALED(status) else os.WEXITSTATUS(status))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.split() == [str(int(signal.SIGTERM)), "3"]  # guarded: killed by SIGTERM; unguarded: raised


# --- no thread in the owner: a pool forked beside another forks a one-thread process ---

def test_a_pool_forked_while_another_works_forks_a_process_of_one_thread():
    # the figures' pool draws while sim's runs are forked: at each fork the owner must have no
    # other thread (a fork copies the locks they hold; Python >= 3.12 warns of it)
    code = """
import os, threading, warnings
warnings.simplefilter("always")
seen = []
def count():
    with open("/proc/self/status") as f:
        seen.append(int(next(l for l in f if l.startswith("Threads:")).split()[1]))
os.register_at_fork(after_in_parent=count)
from tqdm import tqdm
from hmmr_bullet.processes import Pool
with warnings.catch_warnings(record=True) as caught, Pool(1, start="fork", pin_blas=False) as figures:
    figures.submit(int)
    first = figures.submit(abs, -2)
    with tqdm(total=3, disable=True) as bar, Pool(2, start="fork", pin_blas=False) as runs:  # as sim runs
        out = runs.map(abs, [-1, -3, -5], progress=bar.update)
    assert first.result() == 2 and out == [1, 3, 5]
print(seen, threading.active_count(), sum("multi-threaded" in str(w.message) for w in caught))
"""
    # OpenBLAS's own worker thread is told to stop at a fork, but the kernel may still list it
    # for a moment while it exits: the test counts our threads, so BLAS runs on the one thread
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env)
    assert out.returncode == 0, out.stderr
    seen, threads, warned = out.stdout.rsplit(" ", 2)
    assert json.loads(seen) == [1, 1, 1]  # three forks, each from a process of one thread
    assert int(threads) == 1 and int(warned) == 0


def _wait_for(path: str) -> str:
    end = time.time() + 30
    while time.time() < end:
        if os.path.exists(path):
            return "saw it"
        time.sleep(0.01)
    return "timed out"


def test_a_job_sent_to_a_busy_worker_does_not_wait_for_it(tmp_path):
    """The worker takes its jobs off the pipe as they come: a large one is sent at once."""
    flag = tmp_path / "flag"
    with Pool(1, start="fork", pin_blas=False) as pool:
        busy = pool.submit(_wait_for, str(flag))  # busy until the flag exists
        big = pool.submit(len, b"x" * 20_000_000)  # far more than a pipe holds
        flag.touch()  # reached only once the large job is sent
        assert busy.result() == "saw it" and big.result() == 20_000_000


def _stamp(path: str) -> None:
    with open(path, "a") as f:
        f.write("x")


def test_waiting_on_one_pool_serves_the_others(tmp_path):
    """The figures' results are taken while sim's runs are waited for: nobody waits on them."""
    marks = tmp_path / "marks"
    with Pool(1, start="fork", pin_blas=False) as figures:
        drawn = [figures.submit(_stamp, str(marks)) for _ in range(6)]
        with Pool(1, start="fork", pin_blas=False) as runs:
            runs.map(time.sleep, [0.2] * 5)
            assert all(f.done() for f in drawn)  # done() only looks: they were served meanwhile
    assert marks.read_text() == "x" * 6


def _exits(code: int) -> None:
    os._exit(code)


def test_a_worker_that_dies_breaks_the_pool_with_its_exit_code():
    from concurrent.futures.process import BrokenProcessPool

    with pytest.raises(BrokenProcessPool, match="exit code 7"):
        with Pool(2, start="fork", pin_blas=False) as pool:
            pool.map(_exits, [7, 7])


def test_an_error_in_a_job_carries_the_workers_traceback():
    with Pool(1, start="fork", pin_blas=False) as pool:
        f = pool.submit(_fails, 1)
        with pytest.raises(ValueError, match="job 1 failed") as e:
            f.result()
    assert "_fails" in str(e.value.__cause__) and "raise ValueError" in str(e.value.__cause__)
