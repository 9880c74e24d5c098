"""`make bench-table`: wall time of `make table` with its defaults (target <= 30 s on a 2-core
machine), and the speed-up of worker processes on a reduced table (2 seeds), the median of 3
runs with 1 worker against 3 with every core, measured in the same run.

With ``--per-job``: the cost of each (scenario, seed) job of the default table, measured one
job at a time in this process (BLAS pinned, as in a worker), and what a 100-seed study of
every scenario costs, estimated for N workers (the few figures drawn at the end not included).

Run: ``python benchmarks/bench_table.py [--skip-full] [--per-job]``.
"""

from __future__ import annotations

import argparse
import logging
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
logging.getLogger("hmmlearn").setLevel(logging.ERROR)

import machine  # noqa: E402  (benchmarks/machine.py, beside this script)
from hmmr_bullet.experiments.table import TableConfig, default_workers, run_table  # noqa: E402


def per_job() -> None:
    """Seconds per job, one job at a time: a scenario's first seed (its decision map), a later
    one, and for a scenario with a ``[sweep]`` a seed past the table's (its line only). Jobs
    return data only; their figures are drawn by the parent's figure pool."""
    from hmmr_bullet.core.threads import pin_process
    from hmmr_bullet.experiments.table import plan_table, run_job  # what `table` sends a worker

    pin_process()
    cfg = TableConfig()
    plan = plan_table(cfg)
    scenarios, line = plan.scenarios, cfg.line_seeds[-1]
    run_job(scenarios[0], cfg.seeds[1], cfg)  # imports and the compiled loop, untimed
    cost = {}  # (scenario name, "first" | "later" | "line") -> s
    print("# cost per job, one at a time (s)")
    for sc in scenarios:
        kinds = [("first", cfg.seeds[0]), ("later", cfg.seeds[1])]
        if sc.sweep is not None and line not in cfg.seeds:
            kinds.append(("line", line))
        for kind, seed in kinds:
            t0 = time.perf_counter()
            run_job(sc, seed, cfg)
            cost[sc.name, kind] = time.perf_counter() - t0
        print(f"{sc.name:24s} " + "   ".join(f"{k} seed {cost[sc.name, k]:5.2f}" for k, _ in kinds))

    def kind(seed: int) -> str:
        return "first" if seed == cfg.seeds[0] else "later" if seed in cfg.seeds else "line"

    table = sum(cost[scenarios[i].name, kind(seed)] for i, seed in plan.jobs)
    lines = sum(kind(seed) == "line" for _, seed in plan.jobs)
    first = [cost[sc.name, "first"] for sc in scenarios]
    later = [cost[sc.name, "later"] for sc in scenarios]
    study = sum(first) + 99 * sum(later)  # 100 seeds: the lines run over the table's own seeds
    longest = max(cost.values())
    print(f"the default table's {len(plan.jobs)} jobs ({lines} of them a [sweep] line only): {table:.0f} CPU-s")
    print(f"100 seeds x {len(scenarios)} scenarios: {study:.0f} CPU-s; on N workers about "
          + ", ".join(f"{n}: {max(study / n, longest):.0f} s" for n in (2, 16, 64)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--skip-full", action="store_true", help="only the reduced table")
    ap.add_argument("--per-job", action="store_true", help="the cost of each job, and of a 100-seed study")
    args = ap.parse_args()
    print(f"# {machine.describe()}")
    if args.per_job:
        per_job()
        return
    workers = default_workers()
    small = TableConfig(seeds=(0, 1))
    print(f"# table speed, {workers} core(s)")
    times = {}
    for w in (1, workers):
        runs = []
        for _ in range(3):
            t0 = time.perf_counter()
            run_table(small, workers=w, progress=False)
            runs.append(time.perf_counter() - t0)
        times[w] = statistics.median(runs)
        print(f"reduced table (2 seeds, every scenario), {w} worker(s): median {times[w]:.1f} s "
              f"(runs {', '.join(f'{r:.1f}' for r in runs)})")
    if workers > 1:
        print(f"  speed-up of {workers} workers against 1 (same run): {times[1] / times[workers]:.2f}x")
    if not args.skip_full:
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            subprocess.run(["make", "-s", "-C", str(ROOT), "table", f"ARGS=--out {out} --no-progress"], check=True,
                           capture_output=True)
            t = time.perf_counter() - t0
        print(f"make table (defaults: 10 seeds, every scenario, physics on S, 41 x 41 maps, figures): {t:.0f} s "
              f"[target <= 30 s: {'ok' if t <= 30 else 'MISSED'}]")


if __name__ == "__main__":
    main()
