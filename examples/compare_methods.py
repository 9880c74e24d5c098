"""Compare the methods on a scenario over a few seeds, from Python.

    python examples/compare_methods.py [SCENARIO] [SEEDS]     (default: s_shape 3)
"""

import sys

import numpy as np

from hmmr_bullet import Scenario
from hmmr_bullet.experiments.reproduce import run_compare

name = sys.argv[1] if len(sys.argv) > 1 else "s_shape"
n_seeds = int(sys.argv[2]) if len(sys.argv) > 2 else 3
sc = Scenario.load(name)
# what `hmmr-bullet compare` runs: per seed one fit and every method; res.rows has every run,
# res.summary the rates and means per start and method over the seeds
res = run_compare(sc, ["gmm", "calinon", "hmmr", "bcf"], range(n_seeds))
by_method: dict[str, list] = {}
for r in res.summary:
    by_method.setdefault(r["method"], []).append(r)
print(f"{name}, {n_seeds} seeds: success over every start point (came to rest near the goal, no switch)")
for method, rs in by_method.items():
    rate = np.mean([r["success_rate"] for r in rs])
    print(f"  {method:8s} {rate * 100:5.1f} %   M2 {np.mean([r['m2_mean'] for r in rs]):.3f} {sc.units}")
