"""Your own recordings, end to end: CSV files -> a fitted model -> reproductions executed on
a Franka Panda in PyBullet -> a ROS JointTrajectory (JSON) for a real controller.

    python examples/fit_your_demos.py [OUT]      (default OUT: results/example_demos)

Here the "recordings" are written from a scenario, as a stand-in for your own CSV files
(columns t, x, y and a type label).
"""

import csv
import json
import sys
from pathlib import Path

from hmmr_bullet import Scenario
from hmmr_bullet.cli import main

out = Path(sys.argv[1] if len(sys.argv) > 1 else "results/example_demos")
demo_dir = out / "demos"
demo_dir.mkdir(parents=True, exist_ok=True)
d = Scenario.load("v_shape").demonstrations(seed=1)
for n, (x, label) in enumerate(zip(d.positions, d.labels)):
    with open(demo_dir / f"demo{n}.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "x", "y", "type"])
        w.writerows([f"{k * d.dt:.3f}", f"{p[0]:.4f}", f"{p[1]:.4f}", d.type_names[label]] for k, p in enumerate(x))

# the same as the shell commands `hmmr-bullet fit ...` and `hmmr-bullet sim --model ...`
assert main(["fit", "--demos", str(demo_dir), "--out", str(out / "model.npz"), "--n-states", "10"]) == 0
assert main(["sim", "--model", str(out / "model.npz"), "--start", "1.7", "1", "--start", "2.3", "1",
             "--method", "hmmr", "--robot", "panda", "--no-progress", "--out", str(out / "panda")]) == 0

msg = json.loads((out / "panda" / "trajectories" / "hmmr__start0.json").read_text())
print(f"JointTrajectory for {', '.join(msg['joint_names'])}: {len(msg['points'])} points at 100 Hz, "
      f"{msg['points'][-1]['time_from_start']['sec']} s")
