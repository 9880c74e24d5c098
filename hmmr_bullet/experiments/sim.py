"""Executing reproductions on the arm: map to the workspace, run on Baxter, score the
end-effector path (docs/algorithm.md section 6)."""

from __future__ import annotations

import time

import numpy as np

from ..core import metrics
from ..robot import Baxter, Camera, VideoRecorder, WorkspaceMap
from ..scenario import Scenario
from .reproduce import ReproduceResult


def workspace_map(sc: Scenario) -> WorkspaceMap:
    """The scenario's map into the ``[robot]`` workspace box."""
    r = sc.robot
    return WorkspaceMap.fit([t.dense(500) for t in sc.types], centre=r.workspace_centre, size=r.workspace_size,
                            plane=r.plane, scale=r.scale, source=sc.source)


def execute_all(res: ReproduceResult, wmap: WorkspaceMap, *, gui: bool = False, kinematic: bool | None = None,
                video: str | None = None) -> tuple[list[dict], list[dict]]:
    """Execute every reproduction of ``res`` on the arm; one row per start x method.

    Returns the rows and, for the figure, each run's expected and achieved paths.
    """
    sc = res.scenario
    r = sc.robot
    kin = r.kinematic if kinematic is None else kinematic
    dt = sc.tau * r.time_scale
    recorder = VideoRecorder(video, fps=10.0, camera=Camera(r.camera_target, r.camera_distance, r.camera_yaw,
                                                            r.camera_pitch)) if video else None
    by_key = {(row["start"], row["method"]): row for row in res.rows}
    rows, runs = [], []
    with Baxter(r.arm, gui=gui, kinematic=kin, sim_rate=r.sim_rate, ee_orientation=r.ee_orientation,
                position_gain=r.position_gain, velocity_gain=r.velocity_gain,
                max_force=r.max_force) as robot:
        for method, roll in res.rollouts.items():
            for n, start in enumerate(sc.starts):
                rep = by_key[(start.name, method)]
                target = sc.type_index(rep["intended"] if start.biased else rep["followed"])
                commanded = wmap.to_world(roll.x[n])
                expected = wmap.to_world(sc.expected(target, roll.x.shape[1]))
                robot.reset_home()  # every run starts from the same state: deterministic
                t0 = time.perf_counter()
                ex = robot.execute(commanded, dt, video=recorder)
                err = np.linalg.norm(ex.achieved - expected, axis=1)
                rows.append({
                    "start": start.name, "method": method, "intended": rep["intended"], "followed": rep["followed"],
                    "rms_expected_m": metrics.rms(ex.achieved, expected),
                    "rms_expected_coord_m": metrics.rms_per_coordinate(ex.achieved, expected),
                    "rms_commanded_m": metrics.rms(ex.achieved, commanded),
                    "max_error_m": float(err.max()), "ik_failures": ex.ik_failures,
                    "outside_box": int(wmap.outside(commanded).sum()),
                    "wall_time_s": time.perf_counter() - t0,
                })
                runs.append({"label": f"{method} / {start.name}", "expected": expected, "achieved": ex.achieved,
                             "t": np.arange(len(commanded)) * dt})
    if recorder is not None:
        recorder.close()
    return rows, runs


def table1(rows: list[dict]) -> list[dict]:
    """The paper's Table 1 for one run, per method: the end-effector RMS from the unbiased
    start(s) in both norms (Euclidean and per coordinate), and from the biased ones apart
    (they begin off the path, which the paper's figure does not include)."""
    out = []
    for method in dict.fromkeys(r["method"] for r in rows):
        rs = [r for r in rows if r["method"] == method]
        unb = [r for r in rs if r["intended"] == "any"]
        biased = [r for r in rs if r["intended"] != "any"]
        mean = lambda group, key: float(np.mean([r[key] for r in group])) if group else None  # noqa: E731
        out.append({"method": method, "n_unbiased": len(unb), "rms_unbiased_m": mean(unb, "rms_expected_m"),
                    "rms_unbiased_coord_m": mean(unb, "rms_expected_coord_m"),
                    "n_biased": len(biased), "rms_biased_m": mean(biased, "rms_expected_m"),
                    "rms_commanded_m": mean(rs, "rms_commanded_m"),
                    "max_error_m": float(max(r["max_error_m"] for r in rs)),
                    "ik_failures": int(sum(r["ik_failures"] for r in rs)),
                    "outside_box": int(sum(r["outside_box"] for r in rs))})
    return out
