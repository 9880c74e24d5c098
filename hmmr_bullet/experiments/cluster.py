"""Running the table's jobs on a Dask distributed cluster (optional extra ``[cluster]``).

The jobs are the same (scenario, seed) jobs as with local processes; each carries its
scenario (so workers need hmmr_bullet installed, not the scenario files) and returns a
:class:`~hmmr_bullet.experiments.table.JobResult`. Workers pin BLAS to one thread when they
start (a worker plugin), as the local pool's (:class:`hmmr_bullet.processes.Pool`) do.
"""

from __future__ import annotations

import logging
from typing import Iterator

from ..core.threads import pin_process
from ..errors import MissingExtraError, OutputError
from ..processes import QUIET_LOGGER


#: how long to keep trying to reach a scheduler (Dask retries a refused connection until then)
CONNECT_TIMEOUT = "5s"


def _distributed():
    """The ``distributed`` package, imported here only: it is an optional extra, and a table
    run without ``--scheduler`` does not load it."""
    try:
        import distributed
        import distributed.diagnostics.plugin
    except ImportError:
        raise MissingExtraError("--scheduler needs the optional extra: pip install 'hmmr-bullet[cluster]' "
                                "(dask[distributed])") from None
    return distributed


def _pin_blas_plugin(distributed):
    class PinBlas(distributed.diagnostics.plugin.WorkerPlugin):
        """One BLAS thread in every worker process, as in local workers (two workers on two
        cores: multithreaded BLAS only slows small-matrix EM down)."""

        name = "hmmr-bullet-pin-blas"

        def setup(self, worker):
            pin_process()
            logging.getLogger(QUIET_LOGGER).setLevel(logging.ERROR)

    return PinBlas()


def run_on_dask(scheduler: str, workers: int, job, args: list[tuple], keys: list) -> Iterator[tuple]:
    """Run ``job(*a)`` for every ``a`` in ``args`` on a Dask cluster and yield
    ``(key, result)`` as jobs finish. ``scheduler``: ``"local"`` (a ``LocalCluster`` of
    ``workers`` single-threaded processes, closed at the end) or a scheduler address."""
    distributed = _distributed()
    root = logging.getLogger()
    if root.getEffectiveLevel() > logging.INFO:  # distributed's own chatter only with -v
        logging.getLogger("distributed").setLevel(logging.ERROR)

    cluster = None
    try:
        if scheduler == "local":
            cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                               dashboard_address=None, silence_logs=logging.ERROR)
            client = distributed.Client(cluster)
        else:
            client = distributed.Client(scheduler, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as e:  # ValueError: not an address ("foo": no port)
        reason = (str(e).splitlines() or [type(e).__name__])[0]
        raise OutputError(f"--scheduler {scheduler}: cannot reach the Dask scheduler ({reason})") from None
    try:
        client.register_plugin(_pin_blas_plugin(distributed))
        futures = [client.submit(job, *a, key=f"hmmr-job-{i}-{a[1]}-{a[0].name}", pure=False)
                   for i, a in enumerate(args)]
        index = {f.key: k for f, k in zip(futures, keys)}
        try:
            for f in distributed.as_completed(futures):
                yield index[f.key], f.result()
        except BaseException:
            client.cancel(futures)
            raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
