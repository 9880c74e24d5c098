"""The table's jobs on a Dask cluster give the same files as the process pool."""

from __future__ import annotations

import logging

import pytest

from hmmr_bullet.experiments.table import run_table
from hmmr_bullet.output.report_set import write_table

pytestmark = pytest.mark.slow


def test_a_dask_cluster_gives_the_process_pools_numbers(worker_tables, worker_table, same_table_files, tmp_path):
    """The jobs run in a Dask worker process (pickled there and back) and give the 2-process
    pool's files byte for byte. One worker: a second would only finish the jobs in another
    order, which the pool's test covers (the assembly is shared)."""
    import distributed  # the [cluster] extra: `make` installs it, so a broken install fails here

    _, pool_out = worker_tables[2]
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=logging.ERROR) as cluster:
        res = run_table(worker_table, workers=1, progress=False, scheduler=cluster.scheduler_address)
    same_table_files(write_table(res, tmp_path, figures=False)[0].parent, pool_out)


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:9", "foo"])  # a port that refuses; no address at all
def test_an_unreachable_scheduler_is_one_line(capsys, monkeypatch, tmp_path, address):
    from hmmr_bullet.cli import main
    from hmmr_bullet.experiments import cluster

    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT", "0.5s")  # the port refuses at once; no need to retry for 5 s

    argv = ["table", "--scenario", "v_shape", "--seeds", "1", "--grid", "0", "--sim", "off", "--scheduler", address,
            "--no-progress", "--out", str(tmp_path)]
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2 and f"--scheduler {address}: cannot reach the Dask scheduler" in err and err.count("\n") == 1
    # a remote scheduler's workers are its own: --workers would do nothing
    assert main([*argv, "--workers", "2"]) == 2
    assert "--workers sets this machine's processes" in capsys.readouterr().err
