"""The Python API without the CLI: demonstrations, fit, reproduce, score.

    python examples/python_api.py
"""

import numpy as np

from hmmr_bullet import Scenario, TrajectoryModel
from hmmr_bullet.core import metrics

sc = Scenario.load("v_shape")  # a shipped scenario by name, or a path to a .toml
demos = sc.demonstrations(seed=0)  # .positions, .velocities: lists of (T, D) arrays; .labels
model = TrajectoryModel(n_states=10, random_state=0).fit(demos.positions, dt=demos.dt,
                                                         velocities=demos.velocities, labels=demos.labels)
print(f"fitted {model.n_states_} states, EM {model.fit_report_.n_iter} iterations ({model.fit_report_.stopped})")

starts = np.array([[1.6, 1.0], [2.0, 1.0], [2.4, 1.0]])  # left-biased, unbiased, right-biased
paths = [t.dense() for t in sc.types]
for method in ("gmm", "calinon", "hmmr"):
    roll = model.reproduce(starts, method=method, n_steps=sc.n_steps, tau=sc.tau)  # roll.x: (N, T, D)
    followed = [sc.type_names[k] for k in metrics.types_followed(roll.x, paths)]
    print(f"{method:8s} types followed from x = 1.6 / 2.0 / 2.4: {', '.join(followed)}; "
          f"final speeds {np.round(np.linalg.norm(roll.xdot[:, -1], axis=1), 2).tolist()}")
