"""`make bench`: speed figures, each the median of several runs, with ratios against a
baseline measured in the same run on the same fitted parameters. BLAS threads are pinned
to one (threadpoolctl) for the whole run.

Targets (2-core machine): fit <= 1 s for v_shape; one start <= 2 us per step with the
compiled loop (>= 25x the numpy reference loop, >= 500x gmr's GMM.predict used as a
rollout); >= 5 M start-steps/s for a batch of 10,000 starts (S, K = 12) on every core;
IK >= 1,000 solves/s; `make sim SCENARIO=s_shape` <= 4 s.
"""

from __future__ import annotations

import argparse
import logging
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_info, threadpool_limits

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
logging.getLogger("hmmlearn").setLevel(logging.ERROR)

import machine  # noqa: E402  (benchmarks/machine.py, beside this script)
from hmmr_bullet import METHODS, Scenario  # noqa: E402
from hmmr_bullet.experiments.reproduce import fit_scenario  # noqa: E402


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def line(name: str, value: str, target: str = "", ok: bool | None = None) -> None:
    flag = "" if ok is None else ("  ok" if ok else "  MISSED")
    print(f"{name:58s} {value:>22s}  {target}{flag}")


def bench_registered_rule(model, start: np.ndarray, starts: np.ndarray, T: int, reps: int) -> None:
    """``calinon`` registered again as a user's rule, with a twin of the same body compiled on its
    own: the loop calls it by its address instead of a branch of its dispatch."""
    from hmmr_bullet.core import blocks
    from hmmr_bullet.core.activation import RULES, Calinon, register

    class CalinonAgain(Calinon):
        name = "calinon_by_address"
        step = Calinon.step
        kernel_step = staticmethod(blocks.compiled(Calinon.kernel_step.py_func))

    print(f"\n# a registered rule (calinon again, its twin called by address), s_shape, {T} steps")
    register(CalinonAgain)
    try:
        t0 = time.perf_counter()
        model.reproduce(start, method=CalinonAgain.name, n_steps=2)
        line("first rollout: compiles the twin alone", f"{time.perf_counter() - t0:.2f} s")
        per = {m: median_time(lambda: model.reproduce(start, method=m, n_steps=T), reps * 4) / T
               for m in ("calinon", CalinonAgain.name)}
        line("one start, by address", f"{per[CalinonAgain.name] * 1e6:.2f} us/step",
             f"shipped calinon {per['calinon'] * 1e6:.2f} us ({per[CalinonAgain.name] / per['calinon']:.2f}x)")
        rate = {m: len(starts) * T / median_time(lambda: model.reproduce(starts, method=m, n_steps=T,
                                                                         record_h=False), reps)
                for m in ("calinon", CalinonAgain.name)}
        line("batch, 1 thread, by address", f"{rate[CalinonAgain.name] / 1e6:.2f} M start-steps/s",
             f"shipped calinon {rate['calinon'] / 1e6:.2f} M/s ({rate['calinon'] / rate[CalinonAgain.name]:.2f}x)")
    finally:
        del RULES[CalinonAgain.name]


def gmr_rollout(gmm, x0: np.ndarray, n_steps: int, tau: float) -> np.ndarray:
    """The baseline: a GMM-GMR rollout that calls gmr's GMM.predict every step."""
    D = x0.shape[1]
    x = x0.copy()
    idx = np.arange(D)
    for _ in range(n_steps):
        x = x + tau * gmm.predict(idx, x)
    return x


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="fewer repeats, smaller batch (for a smoke run)")
    args = ap.parse_args()
    reps = 2 if args.quick else args.repeats
    batch = 1000 if args.quick else 10_000
    import hmmlearn.hmm, scipy.linalg, sklearn.cluster  # noqa: E401,F401 -- the fit's pools, loaded lazily elsewhere

    blas = ", ".join(f"{i['internal_api']}:{i['num_threads']}" for i in threadpool_info())
    print(f"# {machine.describe()}")
    print(f"hmmr_bullet benchmarks: median of {reps} runs; BLAS/OpenMP pinned to 1 thread (was {blas})")
    with threadpool_limits(limits=1):
        scen = {n: Scenario.load(ROOT / "scenarios" / f"{n}.toml") for n in ("v_shape", "m_shape", "s_shape")}
        print("\n# learning (M4)")
        for name, sc in scen.items():
            t = median_time(lambda: fit_scenario(sc, 0), reps)
            target = "<= 1 s" if name == "v_shape" else ""
            line(f"fit {name} (K={sc.model.n_states}, {sc.demonstration.per_type * len(sc.types)} demos)",
                 f"{t:.3f} s", target, t <= 1.0 if name == "v_shape" else None)

        # the same fits with hmmlearn's own GaussianHMM in its default "log" form, the
        # baseline of our E-step (hmmr_bullet.core.em.gaussian_hmm)
        from hmmlearn.hmm import GaussianHMM

        from hmmr_bullet.core import em

        ours_hmm = em.gaussian_hmm
        for name, sc in scen.items():
            t = median_time(lambda: fit_scenario(sc, 0), reps)
            em.gaussian_hmm = lambda **kw: GaussianHMM(**{**kw, "implementation": "log"})
            try:
                t_stock = median_time(lambda: fit_scenario(sc, 0), reps)
            finally:
                em.gaussian_hmm = ours_hmm
            line(f"  fit {name}: stock hmmlearn GaussianHMM (same run)", f"{t_stock:.3f} s ({t_stock / t:.1f}x)")

        sc = scen["s_shape"]
        _, model = fit_scenario(sc, 0)
        T = sc.n_steps
        start = np.array([s.point for s in sc.starts[:1]])
        print(f"\n# reproduction (M5), s_shape, K={model.n_states_}, {T} steps")
        per_step, per_step_np = {}, {}
        for method in METHODS:
            t = median_time(lambda: model.reproduce(start, method=method, n_steps=T), reps * 4) / T
            t_np = median_time(lambda: model.reproduce(start, method=method, n_steps=T, engine="numpy"), reps) / T
            per_step[method], per_step_np[method] = t, t_np
            line(f"one start, {method}: compiled", f"{t * 1e6:.2f} us/step", "<= 2 us", t <= 2e-6)
            line("  numpy reference loop (same run)", f"{t_np * 1e6:.1f} us/step ({t_np / t:.0f}x)", ">= 25x",
                 t_np / t >= 25)

        # one control tick of the closed loop (model.policy, core/policy.py), fed its own output
        print(f"\n# policy.step, s_shape (K={model.n_states_}, {model.n_dim_}-D): one call")
        for method in METHODS:
            calls = {}
            for engine in ("compiled", "numpy"):
                policy = model.policy(method, tau=sc.tau, engine=engine).reset(start[0])
                state = {"x": start[0].copy()}

                def tick():
                    for _ in range(50):
                        state["x"], _ = policy.step(state["x"])

                calls[engine] = median_time(tick, reps) / 50
            t, t_np = calls["compiled"], calls["numpy"]
            line(f"policy.step, {method}: compiled", f"{t * 1e6:.1f} us", "<= 5 us", t <= 5e-6)
            line("  numpy step (same run)", f"{t_np * 1e6:.0f} us ({t_np / t:.1f}x)")

        # the thread pin every fit enters: a fresh threadpool_limits against the cached
        # controller (hmmr_bullet.core.threads), measured in this run
        from hmmr_bullet.core.threads import one_blas_thread

        def fresh():
            with threadpool_limits(limits=1, user_api="blas"):
                pass

        def cached():
            with one_blas_thread():
                pass

        t_fresh, t_cached = median_time(fresh, reps * 20), median_time(cached, reps * 20)
        line("BLAS pin per call: fresh threadpool_limits", f"{t_fresh * 1e3:.2f} ms")
        line("BLAS pin per call: cached controller", f"{t_cached * 1e6:.0f} us", f"{t_fresh / t_cached:.0f}x less")

        from gmr import GMM
        gmm = GMM(n_components=model.n_states_, priors=model.weights_, means=model.means_,
                  covariances=model.covars_)
        t_gmr = median_time(lambda: gmr_rollout(gmm, start, T, sc.tau), reps) / T
        line("baseline: gmr GMM.predict as a rollout, one start", f"{t_gmr * 1e6:.1f} us/step")
        for method in ("gmm", "hmmr"):
            ratio = t_gmr / per_step[method]
            line(f"  ratio gmr / ours ({method} rule, same parameters)", f"{ratio:.0f}x", ">= 500x", ratio >= 500)

        rng = np.random.default_rng(0)
        starts = rng.normal(0.0, 0.2, (batch, sc.dim)) + model.means_[:, :sc.dim].mean(0)
        threads = os.cpu_count() or 1
        print(f"\n# batch of {batch:,} starts, s_shape, K={model.n_states_}, {T} steps")
        for method in METHODS:
            rate = {}
            for label, kw in (("numpy", dict(engine="numpy")), ("1 thread", {}), (f"{threads} threads",
                                                                                  dict(threads=threads))):
                t = median_time(lambda: model.reproduce(starts, method=method, n_steps=T, record_h=False, **kw),
                                max(2, reps // 2) if label == "numpy" else reps)
                rate[label] = batch * T / t
            best = rate[f"{threads} threads"]
            line(f"batch, {method}: compiled, {threads} threads", f"{best / 1e6:.2f} M start-steps/s", ">= 5 M/s",
                 best >= 5e6)
            line("  compiled, 1 thread / numpy reference (same run)",
                 f"{rate['1 thread'] / 1e6:.2f} / {rate['numpy'] / 1e6:.2f} M/s")

        bench_registered_rule(model, start, starts, T, reps)

        from hmmr_bullet.core import metrics
        a, b = rng.normal(size=(100, 3)), rng.normal(size=(100, 3))
        t_c = median_time(lambda: metrics.dtw_rms(a, b), reps * 20)
        t_n = median_time(lambda: metrics.dtw_rms_reference(a, b), reps)
        line("DTW (M2) 100 x 100: compiled", f"{t_c * 1e6:.0f} us", f"numpy {t_n * 1e3:.2f} ms ({t_n / t_c:.0f}x)")

        # the compiled loop's first call: compiling into an empty cache, then loading it
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, NUMBA_CACHE_DIR=cache)
            code = ("import time; t = time.perf_counter(); import numba; t_numba = time.perf_counter() - t; "
                    "from hmmr_bullet.core import kernel; print(kernel.warm(), t_numba)")
            first, later = ([float(v) for v in subprocess.run([sys.executable, "-c", code], env=env, check=True,
                                                              capture_output=True, text=True, cwd=ROOT).stdout.split()]
                            for _ in range(2))
        line("compiled loop, first call after install (compiles, once)", f"{first[0]:.1f} s")
        line("  every later process: load it from the cache", f"{later[0]:.2f} s (+ import numba {later[1]:.2f} s)")

        try:
            sys.path.insert(0, str(ROOT / "benchmarks"))
            from bench_robot import bench_ik
        except ImportError:
            bench_ik = None
        if bench_ik is not None:
            print("\n# robot")
            r = bench_ik(repeats=reps)
            line("IK solves per second (warm-started, along a path)", f"{r['solves_per_s']:.0f} /s", ">= 1,000",
                 r["solves_per_s"] >= 1000)
            from bench_robot import bench_chain

            r = bench_chain(repeats=max(1, reps // 2))
            line("physics, 21 s_shape runs on Baxter: the arm's chain", f"{r['chain_s']:.2f} s")
            line("  the whole URDF stepped (same run)", f"{r['whole_s']:.2f} s ({r['whole_s'] / r['chain_s']:.1f}x)",
                 f"end effector {r['max_gap_m'] * 1e6:.1f} um apart at most")
            from bench_robot import bench_fk

            r = bench_fk(repeats=reps)
            line(f"forward kinematics of {r['n']:,} Panda joint states (fit --topic)", f"{r['ours_s'] * 1e3:.0f} ms",
                 f"yourdfpy one by one {r['yourdfpy_s']:.1f} s ({r['yourdfpy_s'] / r['ours_s']:.0f}x), "
                 f"{r['max_gap_m']:.1g} m apart")
            from bench_robot import bench_video

            r = bench_video(repeats=reps)
            line("a GIF clip of 150 frames (320 x 240): our writer", f"{r['ours_s']:.2f} s",
                 f"imageio {r['imageio_s']:.2f} s ({r['imageio_s'] / r['ours_s']:.1f}x)")
            line("  decoded against the rendered frames", f"{100 * r['pixels_off']:.3f} % off",
                 f"by {r['max_off']} levels at most; {r['colours']} colours in the clip")

    if not args.quick:
        print("\n# make sim SCENARIO=s_shape, all methods, physics (wall, median of runs interleaved by arm)")
        # "serial": the same run in one process (runs and figures one after another)
        walls: dict[str, list[float]] = {"baxter": [], "serial": [], "impedance": [], "closed": [], "panda": [],
                                         "iiwa": []}
        flags = {"baxter": "", "serial": "--workers 1", "impedance": "--control impedance", "closed": "--closed-loop",
                 "panda": "--robot panda", "iiwa": "--robot iiwa"}
        with tempfile.TemporaryDirectory() as out:
            for _ in range(max(1, reps // 2)):
                for robot in walls:
                    cmd = ["make", "-s", "-C", str(ROOT), "sim", "SCENARIO=s_shape",
                           f"ARGS={flags[robot]} --no-progress --out {out}/{robot}"]
                    t0 = time.perf_counter()
                    subprocess.run(cmd, check=True, capture_output=True)
                    walls[robot].append(time.perf_counter() - t0)
        base = statistics.median(walls["baxter"])
        line("make sim SCENARIO=s_shape (baxter)", f"{base:.1f} s", "<= 4 s", base <= 4)
        serial = statistics.median(walls["serial"])
        line("  --workers 1 (one process, same run)", f"{serial:.1f} s ({serial / base:.2f}x)")
        impedance = statistics.median(walls["impedance"])
        line("  --control impedance (torque control, same run)", f"{impedance:.1f} s ({impedance / base:.2f}x)")
        closed = statistics.median(walls["closed"])
        line("  --closed-loop (the policy on the impedance arm)", f"{closed:.1f} s ({closed / impedance:.2f}x "
             "open loop on it)", "<= 1.5x", closed <= 1.5 * impedance)
        for robot in ("panda", "iiwa"):
            t = statistics.median(walls[robot])
            line(f"  --robot {robot}", f"{t:.1f} s ({t / base:.2f}x baxter)", "<= 1.5x", t <= 1.5 * base)


if __name__ == "__main__":
    main()
