"""`hmmr-bullet sim`: reproduce, map to the workspace, execute on Baxter, log end-effector RMS."""

from __future__ import annotations

import time

import numpy as np

from . import metrics
from .experiments import ReproduceResult, header, run_reproduce, write_reproduce
from .workspace import WorkspaceMap

SIM_COLUMNS = ("start", "method", "intended", "followed", "rms_expected_m", "rms_commanded_m",
               "max_error_m", "ik_failures", "outside_box")


def execute_all(res: ReproduceResult, wmap: WorkspaceMap, *, gui: bool = False, kinematic: bool | None = None,
                video: str | None = None) -> tuple[list[dict], list[dict]]:
    """Execute every reproduction of ``res`` on the arm; one row per start x method.

    Returns the rows and, for the figure, each run's expected and achieved paths.
    """
    from .robot import Baxter, VideoRecorder

    sc = res.scenario
    r = sc.robot
    kin = r["kinematic"] if kinematic is None else kinematic
    dt = sc.tau * r["time_scale"]
    recorder = VideoRecorder(video, fps=10.0) if video else None
    by_key = {(row["start"], row["method"]): row for row in res.rows}
    rows, runs = [], []
    with Baxter(r["arm"], gui=gui, kinematic=kin, sim_rate=r["sim_rate"], ee_orientation=r["ee_orientation"],
                position_gain=r["position_gain"], velocity_gain=r["velocity_gain"],
                max_force=r["max_force"]) as robot:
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
    """The paper's Table 1 per method: mean over start points of the end-effector RMS."""
    out = []
    for method in dict.fromkeys(r["method"] for r in rows):
        rs = [r for r in rows if r["method"] == method]
        out.append({"method": method, "rms_expected_m": float(np.mean([r["rms_expected_m"] for r in rs])),
                    "rms_commanded_m": float(np.mean([r["rms_commanded_m"] for r in rs])),
                    "max_error_m": float(max(r["max_error_m"] for r in rs)),
                    "ik_failures": int(sum(r["ik_failures"] for r in rs)), "n": len(rs)})
    return out


SIM_TABLE = (("start", "start", ""), ("method", "method", ""), ("followed", "followed", ""),
             ("rms_expected_m", "RMS vs expected (m)", ".5f"), ("rms_commanded_m", "RMS vs commanded (m)", ".2e"),
             ("max_error_m", "max err (m)", ".4f"), ("ik_failures", "IK fail", "d"), ("outside_box", "outside", "d"),
             ("wall_time_s", "wall (s)", ".2f"))
TABLE1 = (("method", "technique", ""), ("n", "starts", "d"), ("rms_expected_m", "RMS error (m)", ".5f"),
          ("rms_commanded_m", "tracking RMS (m)", ".2e"), ("ik_failures", "IK fail", "d"))


def run_sim(args) -> int:
    """The CLI's ``sim`` command."""
    from .cli import format_table, setup
    from .plots import reproduce_figure, sim_figure
    from .results import write_csv, write_json

    t_start = time.perf_counter()
    sc, out, methods = setup(args)
    wmap = WorkspaceMap.from_scenario(sc)
    res = run_reproduce(sc, methods, seed=args.seed)
    write_reproduce(res, out)  # the reproduction this run executed, so the robot figures trace to it
    kinematic = True if args.kinematic else None
    rows, runs = execute_all(res, wmap, gui=args.gui, kinematic=kinematic, video=args.video)
    csv_path = write_csv(out / "sim.csv", rows, SIM_COLUMNS)
    summary = table1(rows)
    write_json(out / "sim.json", header(
        sc, methods, seed=res.seed, mode="kinematic" if (kinematic or sc.robot["kinematic"]) else "physics",
        workspace={"centre_m": wmap.centre, "size_m": wmap.size, "scale_m_per_unit": wmap.scale,
                   "axes": list(wmap.axes), "scenario_origin": wmap.origin},
        rows=rows, table1=summary, wall_time_s=time.perf_counter() - t_start))
    png = sim_figure(sc, runs, out / "sim.png")
    reproduce_figure(res, out / "reproduce.png")
    print(f"{sc.name}: seed {res.seed}, {sc.robot['arm']} arm, {wmap.scale:.4f} m per unit, "
          f"dt {sc.tau * sc.robot['time_scale']:.3f} s per point")
    print(format_table(rows, SIM_TABLE))
    print("\nTable 1 (end-effector RMS against the expected trajectory, mean over start points):")
    print(format_table(summary, TABLE1))
    n_out = sum(r["outside_box"] for r in rows)
    n_fail = sum(r["ik_failures"] for r in rows)
    if n_out or n_fail:
        print(f"note: {n_out} commanded points left the workspace box, {n_fail} targets were unreachable (IK)")
    if args.video:
        print(f"wrote video {args.video}")
    print(f"wrote {csv_path}, {out / 'sim.json'}, {png} ({time.perf_counter() - t_start:.1f} s)")
    return 0
