"""The text of ``REPORT.md``: tables, and plain statements of where we agree with the paper.

Every statement is computed from the numbers by a stated rule, so a new run with other
results says other things; nothing here is written by hand for one outcome.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .report import (PAPER_SWEEP_SCENARIO, PAPER_SWITCH_AT, PAPER_TABLE1_M, TableResult, comparison, success_by_start, sweep_summary,
                     table1, two_hmm_comparison)


def _pm(mean, std, fmt=".3f") -> str:
    if mean is None:
        return "–"
    return f"{mean:{fmt}} ± {std:{fmt}}"


def _f(v, fmt=".3f") -> str:
    return "–" if v is None else format(v, fmt)


def _pct(v) -> str:
    return "–" if v is None else f"{100 * v:.0f} %"


def md_table(head: list[str], rows: list[list[str]]) -> str:
    align = ["---"] + ["--:"] * (len(head) - 1)
    lines = ["| " + " | ".join(head) + " |", "| " + " | ".join(align) + " |"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _img(res: TableResult, key: str, out: Path, alt: str) -> str:
    p = res.figures.get(key)
    return f"![{alt}]({os.path.relpath(p, out)})" if p else ""


# ------------------------------------------------------------------------- verdicts
def verdict_table1(t1: list[dict]) -> str:
    by = {r["method"]: r for r in t1}
    if not {"calinon", "hmmr"} <= by.keys():
        return "Table 1: not run (needs the calinon and hmmr methods and the robot)."
    c, h = by["calinon"], by["hmmr"]
    spread = max(c["rms_std"], h["rms_std"])
    comparable = abs(c["rms_mean"] - h["rms_mean"]) <= spread
    level = np.mean([c["rms_mean"] / PAPER_TABLE1_M["calinon"], h["rms_mean"] / PAPER_TABLE1_M["hmmr"]])
    return (f"**Table 1 (Baxter, S):** the paper has Calinon et al. and HMMR comparable (0.01371 vs 0.01368 m). "
            f"Ours: calinon {c['rms_mean']:.4f} ± {c['rms_std']:.4f} m, hmmr {h['rms_mean']:.4f} ± "
            f"{h['rms_std']:.4f} m, "
            + ("comparable within the spread over seeds: **agrees**. " if comparable else
               f"{h['rms_mean'] / c['rms_mean']:.2f}x apart, more than the spread over seeds: **differs**. ")
            + f"Our errors are {level:.1f}x the paper's on average "
              "(our same-step RMS includes the reproduction's lag behind the expected timing).")


def verdict_switch(summary: list[dict]) -> str:
    by = {r["method"]: r for r in summary}
    parts = []
    for m, paper in PAPER_SWITCH_AT.items():
        r = by.get(m)
        if r is None or r["median"] is None:
            parts.append(f"{m}: no seed split the line into two types (paper {paper})")
            continue
        inside = r["q25"] <= paper <= r["q75"]
        parts.append(f"{m} median {r['median']:.3f} (IQR {r['q25']:.3f}–{r['q75']:.3f}, {r['n_split']}/"
                     f"{r['n_seeds']} seeds split) against the paper's {paper}: "
                     + ("inside our IQR, **agrees**" if inside else "outside our IQR, **differs**"))
    text = "**V switch point:** " + "; ".join(parts) + "."
    if all(by.get(m) and by[m]["median"] is not None for m in PAPER_SWITCH_AT):
        h, c = by["hmmr"], by["calinon"]
        widest = max(h["q75"] - h["q25"], c["q75"] - c["q25"])
        paper_gap = PAPER_SWITCH_AT["hmmr"] - PAPER_SWITCH_AT["calinon"]
        text += (f" The paper's hmmr − calinon gap is {paper_gap:.2f}; ours is {h['median'] - c['median']:+.3f}, "
                 f"and the spread over seeds (IQR up to {widest:.3f}) is "
                 + ("wider than the paper's gap: one run per method, as in the paper, cannot separate them."
                    if widest > abs(paper_gap) else "narrower than the paper's gap."))
    return text


def verdict_crossing(comp: list[dict], scenario: str) -> str:
    by = {r["method"]: r for r in comp}
    if "gmm" not in by:
        return "Crossing: not run (needs gmm)."
    hmm = {m: r["switch_rate"] for m, r in by.items() if m != "gmm"}
    agrees = all(by["gmm"]["switch_rate"] > v for v in hmm.values())
    others = ", ".join(f"{m} {_pct(v)}" for m, v in hmm.items())
    return (f"**Crossing (Fig. 3, {scenario}):** the paper shows GMM-GMR changing type after the crossing and the "
            f"HMM methods keeping it. Ours: gmm switches in {_pct(by['gmm']['switch_rate'])} of runs; {others}: "
            + ("**agrees**." if agrees else "**differs** (an HMM method switches at least as often as gmm)."))


def verdict_overcommit(comp: list[dict], rows: list[dict], scenario: str) -> str:
    by = {r["method"]: r for r in comp}
    if not {"calinon", "hmmr"} <= by.keys():
        return "Overcommitting: not run (needs calinon and hmmr)."
    from scipy.stats import wilcoxon

    h, c = by["hmmr"], by["calinon"]
    pair = lambda m: {(r["seed"], r["start"]): r["overcommit"] for r in rows  # noqa: E731
                      if r["scenario"] == scenario and r["method"] == m and r["hmms"] == 1}
    ph, pc = pair("hmmr"), pair("calinon")
    keys = sorted(ph.keys() & pc.keys())
    d = np.array([ph[k] - pc[k] for k in keys])
    p = float(wilcoxon(d, alternative="greater").pvalue) if len(d) >= 6 and np.any(d != 0) else None
    more = p is not None and p < 0.05
    return (f"**Overcommitting (Fig. 5, {scenario}):** the paper reports sudden velocity jumps for HMMR. Ours: peak "
            f"velocity jump / mean demo speed hmmr {_pm(h['overcommit_mean'], h['overcommit_std'], '.2f')}, calinon "
            f"{_pm(c['overcommit_mean'], c['overcommit_std'], '.2f')}; hmmr's is larger in {int((d > 0).sum())} of "
            f"{len(d)} paired runs (one-sided Wilcoxon p = {_f(p, '.3g')}); M3 (jerk) hmmr "
            f"{_pm(h['m3_mean'], h['m3_std'], '.3g')}, calinon {_pm(c['m3_mean'], c['m3_std'], '.3g')}: "
            + ("hmmr jumps more: **agrees**." if more else "not significantly larger: **does not confirm**."))


def verdict_m(comp: list[dict], two: list[dict], scenario: str) -> str:
    by = {r["method"]: r for r in comp}
    text = (f"**m-shape ({scenario}):** the paper reports both Calinon et al. and HMMR succeeding. Ours: success "
            + ", ".join(f"{m} {_pct(by[m]['success_rate'])}" for m in ("calinon", "hmmr") if m in by) + ". ")
    ps = [r["p_wilcoxon"] for r in two if r["p_wilcoxon"] is not None]
    if two:
        sig = [r["method"] for r in two if r["p_wilcoxon"] is not None and r["p_wilcoxon"] < 0.05]
        text += ("With a second HMM on velocity/acceleration the paper saw no significant effect; ours: "
                 + ("no method's M1 changes significantly (Wilcoxon signed-rank, p ≥ 0.05): **agrees**."
                    if not sig and ps else
                    f"M1 changes significantly (p < 0.05) for {', '.join(sig)}: **differs**." if sig else
                    "too few pairs to test."))
    return text


def verdict_biased_v(rows: list[dict], sc) -> str:
    left = [s.name for s in sc.starts if s.expect == "left"]
    rate = lambda m: np.mean([r["success"] for r in rows if r["scenario"] == sc.name and r["method"] == m  # noqa: E731
                              and r["start"] in left and r["hmms"] == 1] or [np.nan])
    h, c = rate("hmmr"), rate("calinon")
    if np.isnan(h) or np.isnan(c):
        return ""
    return (f"**V, biased starts (Fig. 10):** the paper shows HMMR following the biased side where Calinon et al. "
            f"fails. Ours, over the left-biased starts ({', '.join(left)}): hmmr succeeds in {_pct(h)}, calinon in "
            f"{_pct(c)}: " + ("**agrees**." if h > c else "**differs** (calinon does at least as well)."))


def render_verdicts(res: TableResult) -> list[str]:
    """One Markdown sentence per claim of the paper that the run tested."""
    cfg, methods = res.config, res.config.methods
    by_name = {sc.name: sc for sc in res.scenarios}
    comp = {sc.name: comparison(res.rows, sc.name, methods) for sc in res.scenarios}
    verdicts = []
    if res.sim:
        verdicts.append(verdict_table1(table1(res.sim, methods)))
    if PAPER_SWEEP_SCENARIO in res.sweep_types:
        verdicts.append(verdict_switch(sweep_summary(res.sweep, PAPER_SWEEP_SCENARIO, methods)))
    if PAPER_SWEEP_SCENARIO in by_name:
        verdicts.append(verdict_biased_v(res.rows, by_name[PAPER_SWEEP_SCENARIO]))
    if cfg.crossing_scenario in comp:
        verdicts.append(verdict_crossing(comp[cfg.crossing_scenario], cfg.crossing_scenario))
        verdicts.append(verdict_overcommit(comp[cfg.crossing_scenario], res.rows, cfg.crossing_scenario))
    if cfg.two_hmm_scenario in comp:
        verdicts.append(verdict_m(comp[cfg.two_hmm_scenario], two_hmm_comparison(res.rows, cfg.two_hmm_scenario,
                                                                                  methods), cfg.two_hmm_scenario))
    return [v for v in verdicts if v]


# ------------------------------------------------------------------------- the report
def render_report(res: TableResult, out: Path) -> str:
    cfg, methods = res.config, res.config.methods
    seeds = list(cfg.seeds)
    by_name = {sc.name: sc for sc in res.scenarios}
    comp = {sc.name: comparison(res.rows, sc.name, methods) for sc in res.scenarios}
    L: list[str] = []
    L.append("# hmmr_bullet: the paper's experiments, reproduced\n")
    L.append(f"Made by `hmmr-bullet table` over **{len(seeds)} seeds** ({seeds[0]}..{seeds[-1]}); a seed re-draws "
             "the demonstration noise and the HMM initialisation (recorded LASA data: the initialisation only). "
             f"Methods: {', '.join(f'`{m}`' for m in methods)}. Scenarios: "
             f"{', '.join(f'`{s.name}`' for s in res.scenarios)}. Robot: {cfg.sim} "
             f"({cfg.sim_scenario}); decision maps on a {cfg.grid} x {cfg.grid} grid. "
             "Every number below is in `runs.csv`, `comparison.csv`, `sweep.csv`, `sim.csv` and "
             "`decision_maps.csv` beside this file; versions and git revision in `report.json`.\n")
    L.append("## Where we agree with the paper, and where we do not\n")
    verdicts = render_verdicts(res)
    L += [f"- {v}" for v in verdicts]
    L.append("")

    L.append("## 1. Comparison per scenario\n")
    L.append("Mean ± std over seeds of the per-seed mean over start points. **success**: intended type (any "
             "single type from an unbiased start), no switch, and the end within the completion tolerance of the "
             "goal; **switched**: changed type along the way; M1: same-step RMS against the expected trajectory; "
             "M2: the same after DTW alignment; M3: mean jerk; **decide**: steps until one type holds 90 % of the "
             "activation; **end err**: distance from the last point to the goal (scenario units).\n")
    for sc in res.scenarios:
        L.append(f"### {sc.name}\n\n{sc.description}\n")
        L.append(md_table(["method", "success", "switched", "M1", "M2", "M3", "decide (steps)", "end err"], [
            [f"`{r['method']}`", _pct(r["success_rate"]), _pct(r["switch_rate"]), _pm(r["m1_mean"], r["m1_std"]),
             _pm(r["m2_mean"], r["m2_std"]), _pm(r["m3_mean"], r["m3_std"], ".3g"),
             _pm(r["decision_time_mean"], r["decision_time_std"], ".1f"),
             _pm(r["completion_mean"], r["completion_std"])] for r in comp[sc.name]]))
        L.append("\nSuccess rate by start point:\n")
        sbs = success_by_start(res.rows, sc, methods)
        L.append(md_table(["method"] + [f"{s.name} ({s.expect or 'any'})" for s in sc.starts],
                          [[f"`{r['method']}`"] + [_pct(r[s.name]) for s in sc.starts] for r in sbs]))
        L.append("")
        for key, alt in ((f"{sc.name}_reproduce", "reproductions"), (f"{sc.name}_decision_map", "decision map")):
            img = _img(res, key, out, f"{sc.name} {alt}")
            if img:
                L.append(img + "\n")

    if res.sim:
        L.append("## 2. Baxter end-effector RMS (the paper's Table 1)\n")
        L.append(f"`{cfg.sim_scenario}` executed on the simulated Baxter ({cfg.sim}, every seed, every start). "
                 "RMS against the expected trajectory of the intended type, mean ± std over seeds; tracking: "
                 "against the commanded path (the robot's own error).\n")
        L.append(md_table(["technique", "paper (m)", "ours (m)", "tracking (m)", "max err (m)", "IK failures"], [
            [f"`{r['method']}`", _f(r["paper_m"], ".5f"), _pm(r["rms_mean"], r["rms_std"], ".5f"),
             _f(r["tracking_mean"], ".2e"), _f(r["max_error_m"], ".4f"), str(r["ik_failures"])]
            for r in table1(res.sim, methods)]))
        L.append("")

    for name in res.sweep_types:
        sc = by_name[name]
        sw = sc.sweep
        L.append(f"## 3. Switch point ({name})\n")
        L.append(f"Start {'xyz'[sw['axis']]} swept from {sw['from']} to {sw['to']} in steps of {sw['step']} (other "
                 f"coordinates of `{sw['base']}`); the switch point is where the produced type first changes "
                 "along the line. `none`: one type along the whole line.\n")
        L.append(md_table(["method", "per seed", "median", "IQR", "clean splits", "paper"], [
            [f"`{r['method']}`", " ".join("none" if v is None else f"{v:.3f}" for v in r["per_seed"]),
             _f(r["median"]), f"{_f(r['q25'])}–{_f(r['q75'])}", f"{r['clean']}/{r['n_seeds']}",
             _f(r["paper"], ".2f") if name == PAPER_SWEEP_SCENARIO else "–"]
            for r in sweep_summary(res.sweep, name, methods)]))
        L.append("\n" + _img(res, f"{name}_switch_point", out, "switch point") + "\n")

    if cfg.crossing_scenario in comp:
        c = comp[cfg.crossing_scenario]
        L.append(f"## 4. Crossing failure ({cfg.crossing_scenario}, the paper's Fig. 3)\n")
        L.append(md_table(["method", "runs that switch type", "success"],
                          [[f"`{r['method']}`", f"{round(r['switch_rate'] * r['n_runs'])}/{r['n_runs']}",
                            _pct(r["success_rate"])] for r in c]))
        img = _img(res, "crossing_failure", out, "crossing failure")
        L.append("\n" + (img or "No `gmm` run switched type, so there is no failure to show.") + "\n")
        L.append(f"## 5. Overcommitting ({cfg.crossing_scenario}, the paper's Fig. 5)\n")
        L.append("Peak per-step velocity jump after the first 5 steps, divided by the mean demonstration speed, "
                 "and M3 (mean jerk).\n")
        L.append(md_table(["method", "velocity jump", "M3"], [
            [f"`{r['method']}`", _pm(r["overcommit_mean"], r["overcommit_std"], ".2f"),
             _pm(r["m3_mean"], r["m3_std"], ".3g")] for r in c]))
        L.append("\n" + _img(res, "overcommit", out, "overcommitting") + "\n")

    if cfg.two_hmm_scenario in comp:
        two = two_hmm_comparison(res.rows, cfg.two_hmm_scenario, methods)
        L.append(f"## 6. {cfg.two_hmm_scenario} with two HMMs (the paper's section 4.2)\n")
        L.append("The second HMM is fitted on [velocity, acceleration] (accelerations by Savitzky-Golay); its "
                 "regressed acceleration, activated by the same rule on the current velocity, is added to the "
                 "controller as a feedforward term. Pairs: the same seed and start with one and with two HMMs; "
                 "p: Wilcoxon signed-rank test on the paired M1.\n")
        L.append(md_table(["method", "success (1 HMM)", "success (2 HMMs)", "M1 (1)", "M1 (2)", "median ΔM1", "p"], [
            [f"`{r['method']}`", _pct(r["success_1"]), _pct(r["success_2"]), _f(r["m1_1"]), _f(r["m1_2"]),
             f"{r['m1_diff_median']:+.3f}", _f(r["p_wilcoxon"], ".3g")] for r in two]))
        L.append("")

    L.append("## 7. Fits\n")
    L.append(md_table(["scenario", "states kept (median)", "EM iterations (median)", "stopped"], [
        [sc.name, f"{np.median([f['n_states_kept'] for f in fs]):.0f}/{fs[0]['n_states_fitted']}",
         f"{np.median([f['n_iter'] for f in fs]):.0f}",
         ", ".join(f"{k} {sum(f['stopped'] == k for f in fs)}" for k in sorted({f['stopped'] for f in fs}))]
        for sc in res.scenarios for fs in [[f for f in res.fits if f["scenario"] == sc.name]]]))
    L.append("")
    return "\n".join(L)
