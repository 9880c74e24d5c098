"""Worker processes of hmmr_bullet.processes.Pool (the table's and sim's): BLAS and OpenMP
pinned to one thread for their whole life, stopped even when deaf to SIGTERM, and ended by
SIGTERM although the parent's handler was inherited."""

import json
import subprocess
import sys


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


def test_stop_stops_a_worker_that_ignores_sigterm(tmp_path):
    """A worker that cannot act on SIGTERM (blocked, or not yet past its start) is killed."""
    import time

    from hmmr_bullet.processes import Pool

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
