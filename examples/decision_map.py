"""Which type does each method reproduce from each start point? A decision map, drawn.

    python examples/decision_map.py [OUT.png]     (default: results/example_decision_map.png)
"""

import sys
from pathlib import Path

import numpy as np

from hmmr_bullet import Scenario
from hmmr_bullet.core import metrics
from hmmr_bullet.experiments.reproduce import fit_scenario, scenario_rollout
from hmmr_bullet.experiments.table import decision_grid
from hmmr_bullet.output.figures import decision_map_figure

out = Path(sys.argv[1] if len(sys.argv) > 1 else "results/example_decision_map.png")
sc = Scenario.load("v_shape")
demos, model = fit_scenario(sc, seed=0)
xs, ys = decision_grid(sc, 25)  # 25 x 25 starts over the paths' bounding box
starts = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
paths = [t.dense() for t in sc.types]
types = {m: metrics.types_followed(scenario_rollout(sc, model, m, starts, record_h=False).x, paths).reshape(25, 25)
         for m in ("gmm", "calinon", "hmmr")}
for m, t in types.items():
    print(f"{m:8s} left type from {np.mean(t == 0) * 100:.0f} % of the grid")
print(f"wrote {decision_map_figure(sc, demos, xs, ys, types, out)}")
