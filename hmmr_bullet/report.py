"""``hmmr-bullet table``: every scenario x method over seeds -> ``REPORT.md``, CSVs, figures.

One job per (scenario, seed) fits the model once and reuses it for every method, the
``[sweep]`` line, the two-HMM variant, the decision map and the robot. Jobs run in worker
processes; each depends only on its scenario file and seed, and results are assembled in
job order, so the numbers do not depend on the number of workers.
"""

from __future__ import annotations

import logging
import math
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import metrics
from .errors import DataError, MissingExtraError
from .experiments import (METHODS, evaluate, fit_acceleration_model, mean_demo_speed,
                          reproduce, run_reproduce, summarise_sweep, switch_point)
from .results import atomic_write, provenance, write_csv, write_json
from .scenario import Scenario, find_scenario, shipped_scenarios

# The paper's numbers we compare with (Table 1; section 4.3).
PAPER_TABLE1_M = {"calinon": 0.01371, "hmmr": 0.01368}
PAPER_SWITCH_AT = {"hmmr": 1.94, "calinon": 1.62}
PAPER_SWEEP_SCENARIO = "v_shape"


@dataclass(frozen=True)
class TableConfig:
    """What ``make table`` runs. ``scenarios``: names or paths (default: every shipped one)."""

    scenarios: tuple[str, ...] = ()
    methods: tuple[str, ...] = METHODS
    seeds: tuple[int, ...] = tuple(range(10))
    grid: int = 41  # decision-map starts per axis (0: no maps)
    sweep_step: float | None = None  # overrides the scenario's [sweep] step
    sim: str = "physics"  # "physics", "kinematic" or "off"
    sim_scenario: str = "s_shape"  # the paper's Table 1 is for S
    crossing_scenario: str = "s_shape"  # the paper's Fig. 3 and 5
    two_hmm_scenario: str = "m_shape"  # the paper's section 4.2


@dataclass
class TableResult:
    config: TableConfig
    scenarios: list[Scenario]
    rows: list[dict]  # every run: scenario, seed, hmms, start, method + REPRODUCE_COLUMNS
    sweep: list[dict]  # scenario, seed, method, switch_at, ...
    sweep_types: dict[str, dict[str, np.ndarray]]  # scenario -> method -> (n_seeds, G) type index
    sim: list[dict]
    maps: dict[str, dict]  # scenario -> {"xs", "ys", "types": {method: (G, G)}}
    first: dict[str, object]  # scenario -> ReproduceResult of the first seed (figures)
    crossings: list[dict]  # gmm runs that switched on the crossing scenario: seed, start, x
    fits: list[dict]
    wall_time_s: float = 0.0
    figures: dict[str, Path] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)  # scenarios left out, and why


MAX_SWEEP_POINTS = 100_000


def check_config(cfg: TableConfig) -> None:
    """One-line :class:`DataError` for settings that cannot make a table."""
    from .scenario import METHODS as KNOWN

    if not cfg.seeds or any(isinstance(s, bool) or not isinstance(s, int) or s < 0 for s in cfg.seeds):
        raise DataError(f"seeds: expected one or more integers >= 0, got {list(cfg.seeds)}")
    if len(set(cfg.seeds)) != len(cfg.seeds):
        raise DataError(f"seeds: repeated seeds {list(cfg.seeds)}")
    if not cfg.methods or any(m not in KNOWN for m in cfg.methods) or len(set(cfg.methods)) != len(cfg.methods):
        raise DataError(f"methods: expected distinct methods from {', '.join(KNOWN)}, got {list(cfg.methods)}")
    if cfg.grid < 0 or cfg.grid == 1:
        raise DataError(f"grid: expected 0 (no decision maps) or at least 2 starts per axis, got {cfg.grid}")
    if cfg.sweep_step is not None and not (math.isfinite(cfg.sweep_step) and cfg.sweep_step > 0):
        raise DataError(f"sweep step: expected a number > 0, got {cfg.sweep_step}")
    if cfg.sim not in ("physics", "kinematic", "off"):
        raise DataError(f"sim: expected physics, kinematic or off, got {cfg.sim!r}")


def _load(path: str, cfg: TableConfig) -> Scenario:
    sc = Scenario.load(path)
    if cfg.sweep_step is not None and sc.sweep is not None:
        sc.sweep = {**sc.sweep, "step": cfg.sweep_step}
        n = (sc.sweep["to"] - sc.sweep["from"]) / cfg.sweep_step
        if n > MAX_SWEEP_POINTS:
            raise DataError(f"sweep step {cfg.sweep_step}: {n:.3g} start points on the [sweep] line of "
                            f"{sc.source}; at most {MAX_SWEEP_POINTS:,}")
    return sc


def load_scenarios(cfg: TableConfig) -> tuple[list[Path], list[Scenario], list[str]]:
    """The table's scenario files, loaded and validated before any work, and notes on the
    shipped ones left out (recorded data whose optional extra is not installed)."""
    notes, paths, scenarios = [], [], []
    for p in [find_scenario(n) for n in cfg.scenarios] if cfg.scenarios else shipped_scenarios():
        try:
            sc = _load(str(p), cfg)
        except MissingExtraError as e:
            if cfg.scenarios:  # asked for by name: an error, not a note
                raise
            notes.append(f"{p.stem} left out: {e}")
            continue
        paths.append(p)
        scenarios.append(sc)
    names = [sc.name for sc in scenarios]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise DataError(f"scenarios: each scenario once, but {', '.join(repeated)} is given more than once "
                        f"(check [scenario] name in {', '.join(str(p) for p in paths)})")
    if not scenarios:
        raise DataError("no scenarios to run")
    return paths, scenarios, notes


def decision_grid(sc: Scenario, n: int) -> tuple[np.ndarray, np.ndarray]:
    """An ``n`` x ``n`` grid of start points over the paths' bounding box plus 15 % of the
    scenario's extent on each side: the axes ``xs``, ``ys`` (n,) of a 2-D scenario."""
    pts = np.vstack([t.dense(500) for t in sc.types])
    pad = 0.15 * sc.extent
    lo, hi = pts.min(0) - pad, pts.max(0) + pad
    return np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n)


def run_job(path: str, seed: int, cfg: TableConfig) -> dict:
    """Everything the report needs from one scenario and seed (runs in a worker process)."""
    sc = _load(path, cfg)
    res = run_reproduce(sc, cfg.methods, seed)
    model, tag = res.model, {"scenario": sc.name, "seed": seed}
    out: dict = {"rows": [{**tag, "hmms": 1, **r} for r in res.rows],
                 "fit": {**tag, **model.fit_report_.as_dict()}, "sweep": [], "sweep_types": {}, "sim": [],
                 "map": None, "crossings": [], "first": res if seed == cfg.seeds[0] else None}
    if sc.sweep is not None:
        for m in cfg.methods:
            row, types = switch_point(sc, model, m)
            out["sweep"].append({**tag, **row})
            out["sweep_types"][m] = types
    if sc.name == cfg.two_hmm_scenario:
        acc = fit_acceleration_model(sc, res.demos, seed)
        speed = mean_demo_speed(sc)
        for m in cfg.methods:
            rows = evaluate(sc, model, reproduce(sc, model, m, acceleration_model=acc), speed)
            out["rows"].extend({**tag, "hmms": 2, **r} for r in rows)
    if sc.name == cfg.crossing_scenario:
        gmm = {r["start"]: r for r in res.rows if r["method"] == "gmm"}
        for n, s in enumerate(sc.starts):
            if s.name in gmm and gmm[s.name]["switched"]:
                out["crossings"].append({"seed": seed, "start": s.name, "x": res.rollouts["gmm"].x[n]})
    if sc.dim == 2 and cfg.grid > 0 and seed == cfg.seeds[0]:
        xs, ys = decision_grid(sc, cfg.grid)
        pts = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)  # row-major: y outer
        paths = [t.dense() for t in sc.types]
        out["map"] = {"xs": xs, "ys": ys, "types": {
            m: metrics.types_followed(reproduce(sc, model, m, pts, record_h=False).x, paths).reshape(len(ys), -1)
            for m in cfg.methods}}
    if sc.name == cfg.sim_scenario and cfg.sim != "off":
        from .sim import execute_all
        from .workspace import WorkspaceMap

        rows, _ = execute_all(res, WorkspaceMap.from_scenario(sc), kinematic=cfg.sim == "kinematic")
        # wall time would make the CSV differ run to run
        out["sim"] = [{**tag, **{k: v for k, v in r.items() if k != "wall_time_s"}} for r in rows]
    return out


def _quiet_worker(level: int) -> None:
    """A spawned worker logs hmmlearn as its parent does (the CLI hides its convergence chatter)."""
    logging.getLogger("hmmlearn").setLevel(level)


def _cost(sc: Scenario, cfg: TableConfig) -> float:
    """Rough relative cost of a job, to start the longest first (better packing on workers)."""
    return 10.0 if sc.name == cfg.sim_scenario and cfg.sim == "physics" else 1.0


def run_table(cfg: TableConfig, workers: int = 1, progress: bool = True) -> TableResult:
    """Run every job (``workers`` processes; 1 runs in this process) and assemble the result."""
    from tqdm import tqdm

    check_config(cfg)
    t0 = time.perf_counter()
    paths, scenarios, notes = load_scenarios(cfg)
    jobs = sorted(((i, s) for i in range(len(paths)) for s in cfg.seeds),
                  key=lambda j: (-_cost(scenarios[j[0]], cfg), j))
    done: dict[tuple[int, int], dict] = {}
    with tqdm(total=len(jobs), desc="table", unit="job", disable=not progress, leave=False) as bar:
        if workers <= 1:
            for i, s in jobs:
                done[(i, s)] = run_job(str(paths[i]), s, cfg)
                bar.update()
        else:
            # spawn: a fresh interpreter per worker (no forked PyBullet or BLAS thread state)
            pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                       initializer=_quiet_worker,
                                       initargs=(logging.getLogger("hmmlearn").getEffectiveLevel(),))
            try:
                futures = {pool.submit(run_job, str(paths[i]), s, cfg): (i, s) for i, s in jobs}
                for f in as_completed(futures):
                    done[futures[f]] = f.result()
                    bar.update()
            finally:
                # on an error (or Ctrl-C) do not run the queued jobs before reporting it
                pool.shutdown(wait=True, cancel_futures=True)
    res = TableResult(cfg, scenarios, [], [], {}, [], {}, {}, [], [], notes=notes)
    for key in sorted(done):  # job order, whatever order they finished in
        j, sc = done[key], scenarios[key[0]]
        res.rows += j["rows"]
        res.sweep += j["sweep"]
        res.sim += j["sim"]
        res.fits.append(j["fit"])
        res.crossings += j["crossings"]
        for m, types in j["sweep_types"].items():
            res.sweep_types.setdefault(sc.name, {}).setdefault(m, []).append(types)
        if j["map"] is not None:
            res.maps[sc.name] = j["map"]
        if j["first"] is not None:
            res.first[sc.name] = j["first"]
    res.sweep_types = {k: {m: np.stack(v) for m, v in d.items()} for k, d in res.sweep_types.items()}
    res.wall_time_s = time.perf_counter() - t0
    return res


# ------------------------------------------------------------------------- aggregation
def _mean_std(per_seed: dict[int, float]) -> tuple[float | None, float | None]:
    """Mean and (sample) standard deviation over seeds; (None, None) without values."""
    v = np.asarray(list(per_seed.values()), float)
    if v.size == 0:
        return None, None
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0


COMPARISON_KEYS = ("m1", "m2", "m3", "decision_time", "completion", "overcommit")
COMPARISON_COLUMNS = (("scenario", "hmms", "method", "n_runs", "success_rate", "switch_rate", "decided_rate")
                      + tuple(f"{k}_{s}" for k in COMPARISON_KEYS for s in ("mean", "std")))


def comparison(rows: list[dict], scenario: str, methods, hmms: int = 1) -> list[dict]:
    """Per method: success and switch rates over all runs, and mean +- std over seeds of
    the per-seed mean over start points of M1, M2, M3, decision time, completion, overcommit."""
    out = []
    for m in methods:
        rs = [r for r in rows if r["scenario"] == scenario and r["method"] == m and r["hmms"] == hmms]
        if not rs:
            continue
        row = {"scenario": scenario, "hmms": hmms, "method": m, "n_runs": len(rs),
               "success_rate": float(np.mean([r["success"] for r in rs])),
               "switch_rate": float(np.mean([r["switched"] for r in rs])),
               "decided_rate": float(np.mean([r["decision_time"] is not None for r in rs]))}
        for k in COMPARISON_KEYS:
            row[f"{k}_mean"], row[f"{k}_std"] = _mean_std(seed_means(rs, scenario, m, k, hmms))
        out.append(row)
    return out


def success_by_start(rows: list[dict], sc: Scenario, methods) -> list[dict]:
    out = []
    for m in methods:
        row = {"method": m}
        for s in sc.starts:
            rs = [r["success"] for r in rows if r["scenario"] == sc.name and r["method"] == m
                  and r["start"] == s.name and r["hmms"] == 1]
            row[s.name] = float(np.mean(rs)) if rs else None
        out.append(row)
    return out


def table1_over_seeds(sim_rows: list[dict], scenario: str, methods) -> list[dict]:
    """Baxter end-effector RMS per method: mean +- std over seeds of the mean over starts
    (:func:`hmmr_bullet.sim.table1` is the same for one run)."""
    out = []
    for m in methods:
        rs = [r for r in sim_rows if r["scenario"] == scenario and r["method"] == m]
        if not rs:
            continue
        rms = _mean_std(seed_means(rs, scenario, m, "rms_expected_m"))
        trk = _mean_std(seed_means(rs, scenario, m, "rms_commanded_m"))
        out.append({"method": m, "n_runs": len(rs), "rms_mean": rms[0], "rms_std": rms[1],
                    "tracking_mean": trk[0], "max_error_m": max(r["max_error_m"] for r in rs),
                    "ik_failures": sum(r["ik_failures"] for r in rs), "paper_m": PAPER_TABLE1_M.get(m)})
    return out


def sweep_summary(sweep_rows: list[dict], scenario: str, methods) -> list[dict]:
    """:func:`~hmmr_bullet.experiments.summarise_sweep` for one scenario, with the paper's value."""
    rows = [r for r in sweep_rows if r["scenario"] == scenario]
    return [{**r, "paper": PAPER_SWITCH_AT.get(r["method"])} for r in summarise_sweep(rows, methods)]


def seed_means(rows: list[dict], scenario: str, method: str, key: str, hmms: int = 1) -> dict[int, float]:
    """Per seed, the mean over start points of ``key`` for one scenario, method and variant
    (runs without a value, e.g. a decision never reached, are left out; so is a seed with none).

    Runs of one seed share their demonstrations and fit, so they are not independent:
    paired tests below compare methods seed by seed (n = number of seeds), not run by run.
    """
    by: dict[int, list[float]] = {}
    for r in rows:
        if (r.get("scenario") == scenario and r["method"] == method and r.get("hmms", 1) == hmms
                and r[key] is not None):
            by.setdefault(r["seed"], []).append(float(r[key]))
    return {s: float(np.mean(v)) for s, v in sorted(by.items())}


def paired_test(a: dict[int, float], b: dict[int, float], alternative: str = "two-sided") -> dict:
    """Wilcoxon signed-rank test of ``b - a`` over the seeds both have (p = None below 6 seeds,
    where no p-value under 0.05 is possible; 1 when every difference is zero)."""
    from scipy.stats import wilcoxon

    seeds = sorted(a.keys() & b.keys())
    d = np.array([b[s] - a[s] for s in seeds])
    p = None if len(d) < 6 else float(wilcoxon(d, alternative=alternative).pvalue) if np.any(d != 0) else 1.0
    return {"n": len(d), "median_diff": float(np.median(d)) if len(d) else None,
            "n_positive": int((d > 0).sum()), "p": p}


def holm(pvalues: list[float | None]) -> list[float | None]:
    """Holm-Bonferroni adjusted p-values (None stays None)."""
    idx = [i for i, p in enumerate(pvalues) if p is not None]
    order = sorted(idx, key=lambda i: pvalues[i])
    out: list[float | None] = list(pvalues)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(order) - rank) * pvalues[i]))
        out[i] = running
    return out


def two_hmm_comparison(rows: list[dict], scenario: str, methods) -> list[dict]:
    """One HMM against two (position/velocity + velocity/acceleration): rates over runs, and
    M1 paired by seed (Wilcoxon, Holm-adjusted over the methods)."""
    out = []
    for m in methods:
        one, two = seed_means(rows, scenario, m, "m1", 1), seed_means(rows, scenario, m, "m1", 2)
        if not (one.keys() & two.keys()):
            continue
        rate = lambda key, h: float(np.mean([r[key] for r in rows if r["scenario"] == scenario  # noqa: E731
                                             and r["method"] == m and r["hmms"] == h]))
        t = paired_test(one, two)
        out.append({"method": m, "n_seeds": t["n"], "success_1": rate("success", 1), "success_2": rate("success", 2),
                    "switch_1": rate("switched", 1), "switch_2": rate("switched", 2),
                    "m1_1": float(np.mean(list(one.values()))), "m1_2": float(np.mean(list(two.values()))),
                    "m1_diff_median": t["median_diff"], "p_wilcoxon": t["p"]})
    for r, p in zip(out, holm([r["p_wilcoxon"] for r in out])):
        r["p_holm"] = p
    return out


# ------------------------------------------------------------------------- writing
def write_table(res: TableResult, out: Path, figures: bool = True) -> Path:
    """Write REPORT.md, the CSVs, report.json and (unless ``figures=False``) the figures
    under ``out``; returns the path of REPORT.md."""
    from .report_md import render_report

    cfg, methods = res.config, res.config.methods
    out = Path(out)
    fig_dir = out / "figures"
    run_cols = ("scenario", "seed", "hmms", "start", "method", "intended", "followed", "switched", "n_switches",
                "decision_time", "m1", "m2", "m3", "completion", "fallback_steps", "overcommit", "success")
    write_csv(out / "runs.csv", res.rows, run_cols)
    comp = [c for sc in res.scenarios for h in (1, 2) for c in comparison(res.rows, sc.name, methods, h)]
    write_csv(out / "comparison.csv", comp, COMPARISON_COLUMNS)
    if res.sweep:
        write_csv(out / "sweep.csv", res.sweep, ("scenario", "seed", "method", "switch_at", "n_changes",
                                                 "low_type", "high_type"))
    if res.sim:
        write_csv(out / "sim.csv", res.sim, ("scenario", "seed", "start", "method", "intended", "followed",
                                             "rms_expected_m", "rms_commanded_m", "max_error_m", "ik_failures",
                                             "outside_box"))
    if res.maps:
        map_rows = [{"scenario": name, "method": m, "x": float(mp["xs"][i]), "y": float(mp["ys"][j]),
                     "type": next(s for s in res.scenarios if s.name == name).types[int(t[j, i])].name}
                    for name, mp in res.maps.items() for m, t in mp["types"].items()
                    for j in range(len(mp["ys"])) for i in range(len(mp["xs"]))]
        write_csv(out / "decision_maps.csv", map_rows, ("scenario", "method", "x", "y", "type"))
    res.figures = make_figures(res, fig_dir) if figures else {}
    text = render_report(res, out)
    path = out / "REPORT.md"
    atomic_write(path, text)
    write_json(out / "report.json", {"scenarios": [s.source for s in res.scenarios], **provenance(),
                                     "config": {k: list(v) if isinstance(v, tuple) else v
                                                for k, v in cfg.__dict__.items()},
                                     "fits": res.fits, "comparison": comp, "wall_time_s": res.wall_time_s})
    return path


def make_figures(res: TableResult, fig_dir: Path) -> dict[str, Path]:
    """Every figure of the report, in the paper's style; returns name -> path."""
    from . import plots

    cfg = res.config
    figs: dict[str, Path] = {}
    for sc in res.scenarios:
        if sc.name in res.first:
            figs[f"{sc.name}_reproduce"] = plots.reproduce_figure(res.first[sc.name],
                                                                  fig_dir / f"{sc.name}_reproduce.png")
        if sc.name in res.maps:
            mp = res.maps[sc.name]
            figs[f"{sc.name}_decision_map"] = plots.decision_map_figure(
                sc, res.first[sc.name].demos, mp["xs"], mp["ys"], mp["types"], fig_dir / f"{sc.name}_decision_map.png")
        if sc.name in res.sweep_types:
            values, _ = sc.sweep_starts()
            figs[f"{sc.name}_switch_point"] = plots.switch_point_figure(
                sc, values, res.sweep_types[sc.name], list(cfg.seeds),
                PAPER_SWITCH_AT if sc.name == PAPER_SWEEP_SCENARIO else {},
                fig_dir / f"{sc.name}_switch_point.png")
    cross = next((s for s in res.scenarios if s.name == cfg.crossing_scenario), None)
    if cross is not None and res.crossings:
        c = res.crossings[0]
        figs["crossing_failure"] = plots.crossing_figure(cross, c["x"], f"gmm, seed {c['seed']}, start {c['start']}",
                                                         fig_dir / "crossing_failure.png")
    if cross is not None and cross.name in res.first and "hmmr" in res.first[cross.name].rollouts:
        first = res.first[cross.name]
        n = next((i for i, s in enumerate(cross.starts) if not s.biased), 0)
        figs["overcommit"] = plots.overcommit_figure(cross, first.rollouts, n, mean_demo_speed(cross),
                                                     fig_dir / "overcommit.png")
    return figs


def default_workers() -> int:
    """One worker per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def cmd_table(args) -> int:
    """The CLI's ``table`` command."""
    from .report_md import render_verdicts

    methods = tuple(dict.fromkeys(args.method)) if args.method else METHODS
    first = 0 if args.seed is None else args.seed
    if args.seeds < 1:
        raise DataError(f"--seeds: expected at least 1, got {args.seeds}")
    if args.workers is not None and args.workers < 1:
        raise DataError(f"--workers: expected at least 1, got {args.workers}")
    if first < 0:
        raise DataError(f"--seed: expected an integer >= 0, got {first}")
    cfg = TableConfig(scenarios=tuple(dict.fromkeys(args.scenario or ())), methods=methods,
                      seeds=tuple(range(first, first + args.seeds)), grid=args.grid, sweep_step=args.sweep_step,
                      sim=args.sim)
    workers = args.workers or default_workers()
    out = Path(args.out or "results")
    res = run_table(cfg, workers=workers, progress=not args.no_progress)
    path = write_table(res, out)
    print(f"{len(res.scenarios)} scenarios x {len(methods)} methods x {len(cfg.seeds)} seeds, "
          f"{workers} worker(s), {res.wall_time_s:.1f} s")
    for note in res.notes:
        print(f"note: {note}")
    for v in render_verdicts(res):
        print(f"- {v.replace('**', '')}")
    print(f"wrote {path}, CSVs and report.json beside it, {len(res.figures)} figures in {out / 'figures'}")
    return 0
