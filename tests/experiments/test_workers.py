"""Worker processes: BLAS and OpenMP pinned to one thread for their whole life."""

import json
import subprocess
import sys


def test_a_worker_has_every_thread_pool_at_one_thread_including_the_fits():
    # in a fresh interpreter (nothing of the fit loaded yet: the package imports it lazily),
    # set up as the pools set up a worker, then load what a fit loads and look at the pools
    code = """
import json, logging, os
from hmmr_bullet.experiments.workers import init_worker
init_worker(logging.ERROR, os.getppid())
import hmmlearn.hmm, sklearn.cluster, scipy.linalg, scipy.signal
from threadpoolctl import threadpool_info
print(json.dumps([(p["internal_api"], p["num_threads"]) for p in threadpool_info()]))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    pools = json.loads(out.stdout)
    assert {"openblas", "openmp"} <= {api for api, _ in pools}, pools  # numpy's and scipy's BLAS, sklearn's OpenMP
    assert all(n == 1 for _, n in pools), pools
