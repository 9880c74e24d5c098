"""Your own recordings, end to end: CSV files -> a fitted model -> reproductions executed on
a Franka Panda in PyBullet -> a ROS JointTrajectory (JSON) for a real controller.

    python examples/fit_your_demos.py [OUT]      (default OUT: results/example_demos)

Here the "recordings" are written from a scenario, as a stand-in for your own CSV files
(columns t, x, y and a type label). The steps are what ``hmmr-bullet fit --demos DIR --out
model.npz`` and ``hmmr-bullet sim --model model.npz --start 1.7 1 --start 2.3 1 --method hmmr
--robot panda`` do: a request in, a result out, the files written from the result.
"""

import csv
import json
import sys
from pathlib import Path

from hmmr_bullet import Scenario
from hmmr_bullet.experiments.fit import FitRequest, fit_files
from hmmr_bullet.experiments.reproduce import ModelRequest
from hmmr_bullet.experiments.sim import SimRequest, execute_sim, plan_sim
from hmmr_bullet.output.runs import write_model, write_sim_set

out = Path(sys.argv[1] if len(sys.argv) > 1 else "results/example_demos")
demo_dir = out / "demos"
demo_dir.mkdir(parents=True, exist_ok=True)
d = Scenario.load("v_shape").demonstrations(seed=1)
for n, (x, label) in enumerate(zip(d.positions, d.labels)):
    with open(demo_dir / f"demo{n}.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "x", "y", "type"])
        w.writerows([f"{k * d.dt:.3f}", f"{p[0]:.4f}", f"{p[1]:.4f}", d.type_names[label]] for k, p in enumerate(x))

fit = fit_files(FitRequest(str(demo_dir), n_states=10))
model_file = write_model(fit, out / "model.npz")
request = SimRequest(methods=("hmmr",), model=ModelRequest(str(model_file), starts=((1.7, 1.0), (2.3, 1.0))),
                     robot="panda")
result = execute_sim(plan_sim(request))
write_sim_set(result, out / "panda")
for row in result.rows:
    print(f"{row['method']} from {row['start']}: tracking RMS {row['rms_commanded_m']:.2e} m, "
          f"{row['ik_failures']} IK failures")

msg = json.loads((out / "panda" / "trajectories" / "hmmr__start0.json").read_text())
print(f"JointTrajectory for {', '.join(msg['joint_names'])}: {len(msg['points'])} points at 100 Hz, "
      f"{msg['points'][-1]['time_from_start']['sec']} s")
