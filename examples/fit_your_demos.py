"""Your own recordings, end to end: CSV files -> a fitted model -> reproductions executed on
a Franka Panda in PyBullet -> a ROS JointTrajectory (JSON) for a real controller.

    python examples/fit_your_demos.py [OUT]      (default OUT: results/example_demos)

Here the "recordings" are generated (hmmr_bullet.data.recordings) as a stand-in for your own
CSV files (columns t, x, y, z and a type label): two types of a V drawn by an arm in a
vertical plane, in metres at 100 Hz, with rest at both ends and 3 mm of noise. The steps are
what ``hmmr-bullet fit --demos DIR --out model.npz`` and ``hmmr-bullet sim --model model.npz
--start X Y Z --start X Y Z --method hmmr --robot panda`` do: a request in, a result out, the
files written from the result. Each start lies a quarter of the way along one type's arm, so
the type it should follow is known.
"""

import csv
import json
import sys
from pathlib import Path

from hmmr_bullet.data.recordings import RecordingOptions, layout, recordings
from hmmr_bullet.experiments.fit import FitRequest, fit_files
from hmmr_bullet.experiments.reproduce import ModelRequest
from hmmr_bullet.experiments.sim import SimRequest, execute_sim, plan_sim
from hmmr_bullet.output.runs import write_model, write_sim_set

out = Path(sys.argv[1] if len(sys.argv) > 1 else "results/example_demos")
demo_dir = out / "demos"
demo_dir.mkdir(parents=True, exist_ok=True)
options = RecordingOptions(seed=1)
d = recordings(options)
for n, (x, label) in enumerate(zip(d.positions, d.labels)):
    with open(demo_dir / f"demo{n}.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", *d.columns, "type"])
        w.writerows([f"{k * d.dt:.3f}", *(f"{v:.5f}" for v in p), d.type_names[label]] for k, p in enumerate(x))

fit = fit_files(FitRequest(str(demo_dir), n_states=10))
model_file = write_model(fit, out / "model.npz")
starts = layout(options).along[:, -1]  # (2 types, 3): a quarter of the way along each arm
request = SimRequest(methods=("hmmr",), model=ModelRequest(str(model_file), starts=tuple(map(tuple, starts.tolist()))),
                     robot="panda")
result = execute_sim(plan_sim(request))
write_sim_set(result, out / "panda")
for row, expected in zip(result.rows, d.type_names):
    # the type a run followed is read from the model's labelled states
    print(f"{row['method']} from {row['start']} (along {expected}): followed {row['followed']}, "
          f"tracking RMS {row['rms_commanded_m']:.2e} m, {row['ik_failures']} IK failures")

msg = json.loads((out / "panda" / "trajectories" / "hmmr__start0.json").read_text())
print(f"JointTrajectory for {', '.join(msg['joint_names'])}: {len(msg['points'])} points at 100 Hz, "
      f"{msg['points'][-1]['time_from_start']['sec']} s")
