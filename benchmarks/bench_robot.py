"""Benchmark of the Baxter inverse kinematics (PyBullet DLS, iterated to ``ik_tol``).

Run: ``python benchmarks/bench_robot.py [n] [repeats]``.
"""

from __future__ import annotations

import sys
import time

import numpy as np


def _ellipse_path(n: int) -> np.ndarray:
    """(n, 3) m: a closed 3-D curve (figure-eight) inside the left-arm workspace box."""
    s = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    centre = np.array([0.60, 0.30, -0.05])
    return np.stack(
        [centre[0] + 0.08 * np.sin(2 * s), centre[1] + 0.20 * np.sin(s), centre[2] + 0.15 * np.cos(s)], axis=1
    )


def bench_chain(repeats: int = 3) -> dict:
    """Physics of the 21 s_shape paths (7 methods x 3 starts, seed 0) on Baxter's left arm:
    the arm's chain (what ``Arm`` steps) against the whole URDF stepped, interleaved, the
    median of ``repeats`` each; and the largest end-effector distance between the two."""
    from hmmr_bullet import Scenario
    from hmmr_bullet.experiments.reproduce import run_reproduce
    from hmmr_bullet.experiments.arm_runs import scenario_plans, scenario_setup
    from hmmr_bullet.robot import arm as arm_module

    root = __import__("pathlib").Path(__file__).resolve().parent.parent
    sc = Scenario.load(root / "scenarios" / "s_shape.toml")
    setup = scenario_setup(sc)
    paths = [setup.wmap.to_world(plan.path) for plan in scenario_plans(run_reproduce(sc))]
    cut = arm_module._split

    def run(whole: bool) -> tuple[float, np.ndarray]:
        arm_module._split = (lambda urdf, robot: None) if whole else cut
        try:
            with setup.open() as arm:
                t0 = time.perf_counter()
                achieved = []
                for path in paths:
                    arm.reset_home()
                    achieved.append(arm.execute(path, setup.dt).achieved)
                return time.perf_counter() - t0, np.array(achieved)
        finally:
            arm_module._split = cut

    times: dict[bool, list[float]] = {False: [], True: []}
    ends = {}
    for _ in range(repeats):
        for whole in (False, True):
            t, ends[whole] = run(whole)
            times[whole].append(t)
    return {"chain_s": float(np.median(times[False])), "whole_s": float(np.median(times[True])),
            "max_gap_m": float(np.abs(ends[False] - ends[True]).max())}


def bench_fk(n: int = 30_000, repeats: int = 3) -> dict:
    """Forward kinematics of ``n`` Panda joint states (a 30 s bag at 1 kHz, what ``fit --topic
    /joint_states`` reads): the chain's transforms for all samples at once
    (``robot.kinematics.arm_kinematics``) against yourdfpy's ``update_cfg`` and
    ``get_transform`` sample by sample (the baseline, on 1,000 samples, scaled to ``n``), and
    the largest distance between the two."""
    from hmmr_bullet.robot import describe
    from hmmr_bullet.robot.description import validate_urdf
    from hmmr_bullet.robot.kinematics import arm_kinematics

    desc = describe("panda")
    joints, fk = arm_kinematics(desc.urdf_file(), desc.ee_link, desc.joints)
    urdf = validate_urdf(desc.urdf_file())
    q = np.random.default_rng(0).uniform(-2.0, 2.0, (n, len(joints)))

    def one_by_one(rows):
        out = []
        for row in rows:
            urdf.update_cfg(dict(zip(joints, row.tolist())))
            out.append(urdf.get_transform(desc.ee_link, urdf.base_link)[:3, 3])
        return np.array(out)

    ours, theirs = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        x = fk(q)
        ours.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        ref = one_by_one(q[:1000])
        theirs.append((time.perf_counter() - t0) * n / 1000)
    return {"n": n, "ours_s": float(np.median(ours)), "yourdfpy_s": float(np.median(theirs)),
            "max_gap_m": float(np.abs(x[:1000] - ref).max())}


def bench_video(n_frames: int = 150, repeats: int = 3) -> dict:
    """Writing a GIF clip of ``n_frames`` real frames (Baxter along a path, TinyRenderer,
    320 x 240, with the path, the trail and a caption drawn): :class:`VideoRecorder`'s writer
    against imageio's (a palette per frame), interleaved, the median of ``repeats`` each; and
    how far the decoded clip is from the rendered frames."""
    import tempfile
    from pathlib import Path

    import imageio.v3 as iio
    from hmmr_bullet.robot import Baxter, VideoRecorder

    path = _ellipse_path(n_frames)
    with tempfile.TemporaryDirectory() as d, Baxter("left", kinematic=True) as robot:
        video = VideoRecorder(Path(d) / "ours.gif")
        video.caption = "bench: left arm, figure eight"
        video.show_path(robot, path, expected=path)
        q = robot.joint_positions()
        for target in path:
            q, _ = robot.ik(target, q0=q)
            robot.set_arm(q)
            video.capture(robot, target)
        frames = np.stack(video.frames)
        ours, theirs = [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            video.close()
            ours.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            iio.imwrite(Path(d) / "imageio.gif", frames, duration=1000.0 / video.fps, loop=0)
            theirs.append(time.perf_counter() - t0)
        decoded = iio.imread(video.path, index=None)[..., :3].astype(int)
        off = np.abs(decoded - frames).max(axis=-1)
        return {"ours_s": float(np.median(ours)), "imageio_s": float(np.median(theirs)),
                "pixels_off": float((off > 0).mean()), "max_off": int(off.max()),
                "colours": len(np.unique(frames.reshape(-1, 3), axis=0))}


def bench_ik(n: int = 200, repeats: int = 5, arm: str = "left") -> dict:
    """Measure IK solves per second for warm-started targets along a path.

    Each run resets the arm to its home pose, then solves the ``n`` path points in order, each
    warm-started from the previous answer (``Baxter.ik(target, q0=previous)``, the public API,
    including its state save/restore). Returns a dict with the median over ``repeats`` runs of
    solves/s and µs per solve, plus the residuals (m) and IK failure count of the last run;
    prints one line.
    """
    from hmmr_bullet.robot import Baxter

    if n < 1 or repeats < 1:
        raise ValueError(f"bench_ik: n and repeats must be >= 1, got n={n}, repeats={repeats}")
    path = _ellipse_path(n)
    rates = []
    residuals = np.empty(n)
    with Baxter(arm, kinematic=True) as robot:
        ik_tol = robot.ik_tol
        for _ in range(repeats):
            robot.reset_home()
            q = robot.joint_positions()
            t0 = time.perf_counter()
            for k, target in enumerate(path):
                q, residuals[k] = robot.ik(target, q0=q)
            rates.append(n / (time.perf_counter() - t0))
    rate = float(np.median(rates))
    result = {
        "n": n,
        "repeats": repeats,
        "solves_per_s": rate,
        "us_per_solve": 1e6 / rate,
        "rates": rates,
        "median_residual_m": float(np.median(residuals)),
        "max_residual_m": float(residuals.max()),
        "ik_failures": int(np.sum(residuals >= ik_tol)),
    }
    print(
        f"bench_ik: {rate:.0f} IK solves/s ({1e6 / rate:.0f} us/solve, median of {repeats} runs x {n} "
        f"warm-started targets); residual median {result['median_residual_m'] * 1e3:.5f} mm, "
        f"max {result['max_residual_m'] * 1e3:.5f} mm, failures {result['ik_failures']}"
    )
    return result


if __name__ == "__main__":
    args = [int(a) for a in sys.argv[1:3]]
    bench_ik(*args)
