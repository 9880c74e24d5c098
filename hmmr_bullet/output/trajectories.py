"""The executed motion of a ``sim`` run, for a real controller and for analysis.

* ``trajectories.npz``: every run at once, ``t`` (T,), ``q``/``qd`` (R, T, dof) joint angles
  (rad) and velocities (rad/s), ``commanded``/``achieved``/``expected`` (R, T, 3) end-effector
  paths (m, robot base frame; ``expected`` NaN where a run has none), ``method``/``start``
  (R,), ``joint_names`` (dof,), ``robot``, ``dt`` (s per point);
* ``trajectories/<method>__<start>.csv``: one run, one row per path point (its ``expected_``
  columns only where the run has an expected trajectory);
* ``trajectories/<method>__<start>.json``: one run as a ROS ``trajectory_msgs/JointTrajectory``
  (``joint_names``, ``points[].positions/velocities/time_from_start`` with ``sec``/``nanosec``
  as in ROS 2), resampled at ``rate`` Hz: positions linearly between the executed samples, so
  they stay within the joint limits the run respected, velocities likewise.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np

from ..atomic import atomic_write
from ..limits import EXPORT_RATE_HZ
from ..experiments.arm_runs import Run
from .files import write_numeric_csv

def resample(t: np.ndarray, values: np.ndarray, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """``values`` (T, n) sampled at ``t`` (T,), linearly interpolated at ``rate`` Hz from
    ``t[0]`` through ``t[-1]`` (the last sample included)."""
    n = int(math.floor((t[-1] - t[0]) * rate + 1e-9)) + 1
    ts = t[0] + np.arange(n) / rate
    if ts[-1] < t[-1] - 1e-12:
        ts = np.append(ts, t[-1])
    return ts, np.stack([np.interp(ts, t, values[:, j]) for j in range(values.shape[1])], axis=1)


def joint_trajectory(run: Run, joint_names, rate: float) -> dict:
    """One run as a ROS ``trajectory_msgs/JointTrajectory`` message (a dict), at ``rate`` Hz."""
    ts, q = resample(run.t, run.q, rate)
    _, qd = resample(run.t, run.qd, rate)
    points = []
    for k, t in enumerate(ts):
        sec = int(math.floor(t))
        points.append({"positions": [float(v) for v in q[k]], "velocities": [float(v) for v in qd[k]],
                       "time_from_start": {"sec": sec, "nanosec": int(round((t - sec) * 1e9))}})
    return {"header": {"frame_id": ""}, "joint_names": list(joint_names), "points": points}


def write_trajectories(runs: list[Run], robot, out: Path, rate: float = EXPORT_RATE_HZ) -> list[Path]:
    """Write ``trajectories.npz`` and, per run, its CSV and JointTrajectory JSON under ``out``."""
    names = list(robot.joints)
    xyz = ("x", "y", "z")
    nan = np.full_like(runs[0].commanded, np.nan)
    buf = io.BytesIO()
    np.savez(buf, t=runs[0].t, q=np.stack([r.q for r in runs]), qd=np.stack([r.qd for r in runs]),
             commanded=np.stack([r.commanded for r in runs]), achieved=np.stack([r.achieved for r in runs]),
             expected=np.stack([nan if r.expected is None else r.expected for r in runs]),
             method=np.array([r.plan.method for r in runs]), start=np.array([r.plan.start for r in runs]),
             joint_names=np.array(names), robot=np.array(robot.name), dt=np.array(runs[0].t[1] - runs[0].t[0]
                                                                                  if len(runs[0].t) > 1 else 0.0))
    written = [atomic_write(out / "trajectories.npz", buf.getvalue())]
    cols = (["t"] + [f"q_{n}" for n in names] + [f"qd_{n}" for n in names] + [f"cmd_{a}" for a in xyz]
            + [f"ee_{a}" for a in xyz])
    for run in runs:
        # a run without an expected trajectory (a model's) has no columns for it, rather than NaN ones
        values = [run.t, run.q, run.qd, run.commanded, run.achieved] + ([] if run.expected is None else [run.expected])
        written.append(write_numeric_csv(out / "trajectories" / f"{run.name}.csv",
                                         cols + ([] if run.expected is None else [f"expected_{a}" for a in xyz]),
                                         np.column_stack(values)))
        msg = joint_trajectory(run, names, rate)
        written.append(atomic_write(out / "trajectories" / f"{run.name}.json", json.dumps(msg) + "\n"))
    return written
