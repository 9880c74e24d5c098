"""Statistics of the report: per-seed means, paired tests over seeds, Holm's adjustment, and
the per-method summaries the report's tables and verdicts are built from
(docs/algorithm.md section 7).

Runs of one seed share their demonstrations and fit, so they are not independent: methods
are compared seed by seed (n = number of seeds), never run by run.
"""

from __future__ import annotations

import numpy as np

from ..scenario import Scenario
from . import paper
from .columns import COMPARISON_KEYS
from .sweep import summarise_sweep

ALPHA = 0.05  # significance level of every test in the report
COMPARABLE_RATIO = (0.8, 1.25)  # "comparable": the median ratio within this band (and no significant difference)


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval (95 % by default) of a rate of ``k`` successes in ``n`` runs."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return float(max(0.0, centre - half)), float(min(1.0, centre + half))


def _mean_std(per_seed: dict[int, float]) -> tuple[float | None, float | None]:
    """Mean and (sample) standard deviation over seeds; (None, None) without values."""
    v = np.asarray(list(per_seed.values()), float)
    if v.size == 0:
        return None, None
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0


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
    """Per method, the success rate of each start point of ``sc`` over seeds (one-HMM runs)."""
    out = []
    for m in methods:
        row = {"method": m}
        for s in sc.starts:
            rs = [r["success"] for r in rows if r["scenario"] == sc.name and r["method"] == m
                  and r["start"] == s.name and r["hmms"] == 1]
            row[s.name] = float(np.mean(rs)) if rs else None
        out.append(row)
    return out


def median_iqr(values) -> tuple[float | None, float | None, float | None]:
    """Median and quartiles of ``values`` (None, None, None without values)."""
    v = np.asarray(list(values), float)
    if v.size == 0:
        return None, None, None
    q25, q50, q75 = np.percentile(v, [25, 50, 75])
    return float(q50), float(q25), float(q75)


def _runs(sim_rows, scenario, m, unbiased: bool):
    return [r for r in sim_rows if r["scenario"] == scenario and r["method"] == m
            and (r["intended"] == "any") == unbiased]


def table1_over_seeds(sim_rows: list[dict], scenario: str, methods, unbiased: bool = True) -> list[dict]:
    """The paper's Table 1 per method: end-effector RMS against the expected trajectory of
    the type produced, median [IQR] over seeds, from the unbiased start (``unbiased=False``:
    the biased starts, a table of their own), in both norms: Euclidean (``rms_*``) and per
    coordinate (``coord_*``). :func:`hmmr_bullet.experiments.arm_runs.table1` is one run's."""
    out = []
    for m in methods:
        rs = _runs(sim_rows, scenario, m, unbiased)
        if not rs:
            continue
        e = median_iqr(seed_means(rs, scenario, m, "rms_expected_m").values())
        c = median_iqr(seed_means(rs, scenario, m, "rms_expected_coord_m").values())
        trk = median_iqr(seed_means(rs, scenario, m, "rms_commanded_m").values())
        out.append({"method": m, "n_runs": len(rs), "rms_median": e[0], "rms_q25": e[1], "rms_q75": e[2],
                    "coord_median": c[0], "coord_q25": c[1], "coord_q75": c[2], "tracking_median": trk[0],
                    "max_error_m": max(r["max_error_m"] for r in rs),
                    "ik_failures": sum(r["ik_failures"] for r in rs),
                    "outside_box": sum(r["outside_box"] for r in rs), "paper_m": paper.TABLE1_M.get(m)})
    return out


def readings(rows: list[dict], scenario: str, methods) -> list[dict]:
    """The readings of Eq. 3 side by side on one scenario: per method, the median decision
    time from the unbiased start(s), success and switch counts over runs, and the medians
    over seeds of M2 and of the peak velocity jump (one-HMM runs)."""
    out = []
    for m in methods:
        rs = [r for r in rows if r["scenario"] == scenario and r["method"] == m and r["hmms"] == 1]
        if not rs:
            continue
        dec = [r["decision_time"] for r in rs if r["intended"] == "any" and r["decision_time"] is not None]
        n_unb = sum(r["intended"] == "any" for r in rs)
        out.append({"method": m, "n_runs": len(rs), "decision_median": float(np.median(dec)) if dec else None,
                    "decided": len(dec), "n_unbiased": n_unb, "successes": sum(r["success"] for r in rs),
                    "switches": sum(r["switched"] for r in rs),
                    "m2_median": median_iqr(seed_means(rs, scenario, m, "m2").values())[0],
                    "jump_median": median_iqr(seed_means(rs, scenario, m, "overcommit").values())[0]})
    return out


def comparable(a: dict[int, float], b: dict[int, float]) -> dict:
    """The rule for "comparable": a paired Wilcoxon test of ``b`` against ``a`` over seeds is
    not significant at ``ALPHA`` **and** the median over seeds of ``b / a`` lies within
    ``COMPARABLE_RATIO``. Returns the test, the median ratio and ``comparable`` (None when
    there are too few seeds to test)."""
    t = paired_test(a, b)
    seeds = sorted(a.keys() & b.keys())
    ratio = float(np.median([b[s] / a[s] for s in seeds])) if seeds else None
    if t["p"] is None or ratio is None:
        verdict = None
    else:
        verdict = bool(t["p"] >= ALPHA and COMPARABLE_RATIO[0] <= ratio <= COMPARABLE_RATIO[1])
    return {**t, "ratio": ratio, "comparable": verdict}


def sweep_summary(sweep_rows: list[dict], scenario: str, methods) -> list[dict]:
    """:func:`~hmmr_bullet.experiments.sweep.summarise_sweep` for one scenario, with the paper's value."""
    rows = [r for r in sweep_rows if r["scenario"] == scenario]
    return [{**r, "paper": paper.SWITCH_AT.get(r["method"])} for r in summarise_sweep(rows, methods)]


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
    # scipy.stats is slow to import: it loads here, in the one function that needs it (the
    # figures import this module for the Wilson interval, and a drawing process tests nothing)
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
