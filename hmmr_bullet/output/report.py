"""The text of ``REPORT.md``: tables, and plain statements of where we agree with the paper.

Every statement is computed from the numbers by a stated rule, so a new run with other
results says other things; nothing here is written by hand for one outcome.
"""

from __future__ import annotations

import functools
import os
import platform
from pathlib import Path

import numpy as np

from ..experiments.paper import SWITCH_AT as PAPER_SWITCH_AT
from ..experiments.paper import TABLE1_M as PAPER_TABLE1_M
from ..experiments.stats import ALPHA, COMPARABLE_RATIO, readings, success_by_start, table1_over_seeds, wilson
from ..experiments.table import TableResult
from ..experiments.verdicts import (AGREES, DIFFERS, M_SUCCESS_RATE, NOT_CONFIRMED, NOT_TESTABLE, TABLE1_REFERENCE,
                                    BiasedVVerdict, CrossingVerdict, MShapeVerdict, OvercommitVerdict,
                                    SwitchOrderVerdict, SwitchPointVerdict, Table1Verdict, TwoHmmVerdict, Untested,
                                    Verdict, reference_ratios, table_verdicts)
from ..scenario.config import SweepConfig
from . import perturbation
from .markdown import code_list, count, md_table, percent, plural


def _pm(mean, std, fmt=".3f") -> str:
    if mean is None:
        return "–"
    return f"{mean:{fmt}} ± {std:{fmt}}"


def _f(v, fmt=".3f") -> str:
    return "–" if v is None else format(v, fmt)


def _img(figures: dict[str, Path], key: str, out: Path, alt: str) -> str:
    p = figures.get(key)
    return f"![{alt}]({os.path.relpath(p, out)})" if p else ""


# ------------------------------------------------------------------------- verdicts
def _rate_ci(rate: float, n: int) -> str:
    """A success rate with its 95 % Wilson interval, e.g. ``90 % [74–97]``."""
    lo, hi = wilson(round(rate * n), n)
    return f"{rate * 100:.0f} % [{lo * 100:.0f}–{hi * 100:.0f}]"


def _p(t: dict) -> str:
    return (f"Wilcoxon p = {t['p']:.3g}, {count(t['n'], 'seed')}" if t["p"] is not None
            else f"{count(t['n'], 'seed')}: too few to test")


def _line(sw: SweepConfig) -> str:
    """Where a ``[sweep]`` line runs, e.g. ``x = 0.5..3.5``."""
    return f"{'xyz'[sw.axis]} = {sw.first:g}..{sw.last:g}"


def _lead(claim: str, scenario: str, method: str | None = None) -> str:
    """The bold lead of a claim's sentence, e.g. ``**Crossing (Fig. 3, s_shape):** ``."""
    gap = PAPER_SWITCH_AT["hmmr"] - PAPER_SWITCH_AT["calinon"]
    title = {"table1": f"Table 1 (Baxter, {scenario}, unbiased start)",
             "switch_point": f"V switch point, {method} (paper {PAPER_SWITCH_AT.get(method)})",
             "switch_order": f"V switch point, order (paper: hmmr {gap:+.2f} right of calinon)",
             "biased_v": "V, left-biased starts (Fig. 10)",
             "crossing": f"Crossing (Fig. 3, {scenario})",
             "overcommit": f"Overcommitting (Fig. 5, {scenario})",
             "m_success": f"m-shape ({scenario})",
             "two_hmms": f"Two HMMs ({scenario})"}[claim]
    return f"**{title}:** "


@functools.singledispatch
def sentence(v: Verdict) -> str:
    """One Markdown sentence of a verdict: the paper's claim, our numbers, the rule and its
    outcome in bold."""
    raise TypeError(f"no wording for {type(v).__name__}")


@sentence.register
def _(v: Untested) -> str:
    return _lead(v.claim, v.scenario, v.method) + f"needs {v.needs}, which this table did not run: **not testable**."


@sentence.register
def _(v: Table1Verdict) -> str:
    t = v.test
    lo, hi = COMPARABLE_RATIO
    rule = (f"rule: comparable if the paired test is not significant at {ALPHA:g} and the median ratio "
            f"lies in [{lo:g}, {hi:g}]")
    if v.outcome == NOT_TESTABLE:
        outcome = f"{_p(t)} ({rule}): **not testable**."
    else:
        outcome = (f"median ratio hmmr / calinon {t['ratio']:.2f}, hmmr larger on {t['n_positive']} of {t['n']} "
                   f"seeds ({_p(t)}; {rule}): "
                   + ("comparable, **agrees**." if v.outcome == AGREES else "**differs**."))
    fits = [f"{f.norm} {f.median:.4f} m [IQR {f.q25:.4f}–{f.q75:.4f}]" + (" (contains it)" if f.contains else "")
            for f in v.fits]
    return (_lead(v.claim, v.scenario) + "the paper has Calinon et al. and HMMR comparable "
            f"({PAPER_TABLE1_M['calinon']:.5f} vs {PAPER_TABLE1_M['hmmr']:.5f} m). Ours, median over seeds "
            f"(Euclidean RMS): calinon {v.calinon_m:.4f} m, hmmr {v.hmmr_m:.4f} m; {outcome} The paper's "
            f"{PAPER_TABLE1_M['calinon']:.4f} m against calinon's: {'; '.join(fits)}.")


@sentence.register
def _(v: SwitchPointVerdict) -> str:
    head = _lead(v.claim, v.scenario, v.method)
    where = "" if v.sweep is None else f" on {_line(v.sweep)}"
    if v.outcome == NOT_TESTABLE:
        return (head + f"only {v.n_split} seed(s) split the line{where} into two types, too few to compare: "
                "**not testable**.")
    within = ""
    if v.in_window is not None:
        a, z = v.sweep.window
        within = (f"; {v.in_window} of them inside the window {a:g}..{z:g}"
                  + (" the paper swept" if v.paper_window else ""))
    return (head + f"median {v.median:.3f}, IQR {v.q25:.3f}–{v.q75:.3f}, range {v.low:.3f}–{v.high:.3f} over the "
            f"{v.n_split} of {v.n_seeds} seeds whose line{where} changes type{within}. The paper's {v.paper} lies "
            f"{v.side} our IQR: " + ("**agrees**." if v.outcome == AGREES else "**differs**."))


@sentence.register
def _(v: SwitchOrderVerdict) -> str:
    head = _lead(v.claim, v.scenario)
    if v.n == 0:
        return head + "no seed where both split: **not testable**."
    if v.n_right and v.n_left:
        rule = "a single run per method, as in the paper, can give either order"
    elif v.n_right == v.n:
        rule = "the paper's order on every seed"
    elif v.n_left == v.n:
        rule = "the opposite order on every seed"
    else:  # ties, with one order or the other on the rest
        ties = v.n - v.n_right - v.n_left
        order = (f"the paper's order on {count(v.n_right, 'seed')}, " if v.n_right
                 else f"the opposite order on {count(v.n_left, 'seed')}, " if v.n_left else "")
        rule = order + (f"the same switch point on {count(ties, 'seed')}" if order
                        else "the same switch point on every seed")
    verdict = {NOT_TESTABLE: "**not testable**", AGREES: "hmmr switches right of calinon beyond chance, **agrees**",
               DIFFERS: f"calinon switches right of hmmr on {v.n_left} of {v.n}, **differs**",
               NOT_CONFIRMED: "not beyond chance, **does not confirm**"}[v.outcome]
    return (head + f"seed by seed (the {count(v.n, 'seed')} where both split), hmmr − calinon has median {v.median:+.3f} "
            f"(range {v.low:+.3f} to {v.high:+.3f}); hmmr switches right of calinon, the paper's order, on "
            f"{v.n_right} of {v.n}: {rule} (one-sided {_p(v.test)}): {verdict}.")


_LEFT_DIFFERS = "**differs** (calinon goes left at least as often)."


@sentence.register
def _(v: BiasedVVerdict) -> str:
    head = _lead(v.claim, v.scenario) + "the paper shows HMMR going left where Calinon et al. goes right. "
    verdict = {NOT_TESTABLE: "**not testable**.", AGREES: "hmmr goes left more often, **agrees**.",
               DIFFERS: _LEFT_DIFFERS, NOT_CONFIRMED: "not beyond chance, **does not confirm**."}[v.outcome]
    t = v.test
    if v.shares is None:
        return (head + f"Ours, from {', '.join(v.left)}: hmmr follows the left type in {percent(v.rates['hmmr'])} of "
                f"runs, calinon in {percent(v.rates['calinon'])}, hmmr's share larger on {t['n_positive']} of "
                f"{t['n']} seeds (one-sided {_p(t)}): " + verdict)
    sw, h, c = v.sweep, v.shares["hmmr"], v.shares["calinon"]
    a, z = sw.counted
    lo, hi = (a, sw.boundary - sw.margin) if v.side == "low" else (sw.boundary + sw.margin, z)
    return (head + f"Ours, from the {v.n_starts} starts {'xyz'[sw.axis]} = {lo:g}..{hi:g} of the line, each of "
            f"{count(v.n_seeds, 'seed')}: hmmr gives the left type from {percent(h.pooled)} "
            f"(per seed median {percent(h.median)}, IQR {percent(h.q25)}–{percent(h.q75)}), calinon from "
            f"{percent(c.pooled)} (median {percent(c.median)}, IQR {percent(c.q25)}–{percent(c.q75)}); hmmr's share "
            f"larger on {t['n_positive']} of {t['n']} seeds (one-sided {_p(t)}): " + verdict)


@sentence.register
def _(v: CrossingVerdict) -> str:
    head, rates = _lead(v.claim, v.scenario), v.switch_rates
    others = ", ".join(f"{m} {percent(r)}" for m, r in rates.items() if m != "gmm")
    head += ("the paper shows GMM-GMR changing type after the crossing and the HMM methods keeping it. Ours: gmm "
             f"switches in {percent(rates['gmm'])} of runs; {others}")
    if rates["gmm"] == 0:
        return head + ": gmm never switched, the failure is not reproduced: **differs**."
    if v.worst is None:
        return head + f" ({count(v.n_seeds, 'seed')}: too few to test): **not testable**."
    return head + (f"; gmm switches more than each of them (per-seed rates, one-sided Wilcoxon, Holm-adjusted "
                   f"p ≤ {v.worst:.3g}): **agrees**." if v.outcome == AGREES else
                   f"; not more than every HMM method beyond chance (Holm-adjusted p up to {v.worst:.3g}): "
                   "**does not confirm**.")


@sentence.register
def _(v: OvercommitVerdict) -> str:
    head, h, c, t = _lead(v.claim, v.scenario), v.hmmr, v.calinon, v.test
    return (head + "the paper reports sudden velocity jumps for HMMR. Ours: peak "
            f"velocity jump / mean demo speed hmmr {_pm(h['overcommit_mean'], h['overcommit_std'], '.2f')}, calinon "
            f"{_pm(c['overcommit_mean'], c['overcommit_std'], '.2f')}, hmmr's larger on {t['n_positive']} of "
            f"{t['n']} seeds (one-sided {_p(t)}); M3 (jerk) hmmr {_pm(h['m3_mean'], h['m3_std'], '.3g')}, calinon "
            f"{_pm(c['m3_mean'], c['m3_std'], '.3g')}: "
            + {NOT_TESTABLE: "**not testable**.", AGREES: "hmmr jumps more: **agrees**.",
               NOT_CONFIRMED: "not significantly larger: **does not confirm**."}[v.outcome])


@sentence.register
def _(v: MShapeVerdict) -> str:
    r = v.success_rates
    return (_lead(v.claim, v.scenario) + "the paper reports both Calinon et al. and HMMR succeeding. Ours: success "
            f"calinon {percent(r['calinon'])}, hmmr {percent(r['hmmr'])} (rule: both at least "
            f"{M_SUCCESS_RATE * 100:.0f} %): " + ("**agrees**." if v.outcome == AGREES else "**differs**."))


@sentence.register
def _(v: TwoHmmVerdict) -> str:
    lead = (_lead(v.claim, v.scenario) + "the paper saw no significant effect of a second HMM on "
            "velocity/acceleration. Ours (M1 per seed, Wilcoxon, Holm-adjusted over methods): ")
    if v.changed is None:
        return lead + "too few seeds to test: **not testable**."
    if v.changed:
        gain = ", ".join(f"{m} {d:+.3f}" for m, d in v.changed.items())
        return lead + f"M1 changes significantly for {', '.join(v.changed)} (median change {gain}): **differs**."
    return lead + "no significant effect detected for any method: **agrees**."


def render_verdicts(res: TableResult) -> list[str]:
    """One Markdown sentence per claim of the paper that the run tested."""
    return [sentence(v) for v in table_verdicts(res)]


# ------------------------------------------------------------------------- the report
def render_report(res: TableResult, out: Path, figures: dict[str, Path]) -> str:
    """The text of ``REPORT.md`` (``figures``: name -> path of the figures written beside it):
    the run's settings, the verdicts, then one section per experiment the run made."""
    comp = {sc.name: res.comparison(sc.name) for sc in res.scenarios}
    img = lambda key, alt: _img(figures, key, out, alt)  # noqa: E731
    sections = [_head(res), _comparison_section(res, comp, img), _table1_section(res, img),
                _switch_section(res, img), _crossing_section(res, comp, img), _two_hmm_section(res),
                _readings_section(res), perturbation.section(8, res, img), _fits_section(res)]
    return "\n".join(line for lines in sections for line in lines)


def _head(res: TableResult) -> list[str]:
    """The title, what was run, the machine, the settings per scenario and the verdicts."""
    cfg, seeds, robot = res.config, list(res.config.seeds), res.first_with("table1")
    L = ["# hmmr_bullet: the paper's experiments, reproduced\n"]
    L.append(f"Made by `hmmr-bullet table` over **{count(len(seeds), 'seed')}** ({seeds[0]}..{seeds[-1]}); "
             "a seed re-draws "
             "the demonstration noise and the HMM initialisation (recorded LASA data: the initialisation only). "
             f"Methods: {', '.join(f'`{m}`' for m in cfg.methods)}. Scenarios: "
             f"{', '.join(f'`{s.name}`' for s in res.scenarios)}. "
             + (f"Robot: `{robot}` on Baxter ({cfg.sim}), every seed. " if cfg.sim != "off"
                else "Robot: not run. ")
             + (f"Decision maps: a {cfg.grid} x {cfg.grid} grid of starts, first seed. " if cfg.grid
                else "No decision maps. ")
             + _line_seeds_note(res)
             + ("" if res.perturbation else "No pushes (section 8 runs with `--sim physics` and without "
                "`--no-perturbation`, on the scenarios whose `[experiments]` set `perturbation`). ")
             + "Statistical tests pair methods seed by seed (runs of one seed share their fit). "
             f"Every number below is in {code_list(res.csv_files())} beside this file; "
             "versions and git revision in `report.json`.\n")
    L += [f"> Note: {n}\n" for n in res.notes]
    L.append(f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
             f"{platform.system()} (wall time in `report.json`: it differs run to run, this file does not).\n")
    L.append("### Settings per scenario\n")
    L.append(md_table(["scenario", "dim", "K", "EM runs", "tau (s)", "T", "gains K^P", "demos per type", "noise",
                       "units"], [
        [sc.name, str(sc.dim), str(sc.model.n_states), str(sc.model.n_init), f"{sc.tau:g}", str(sc.n_steps),
         (f"adaptive {sc.reproduction.kp_min:g}-{sc.reproduction.kp_max:g}" if sc.reproduction.gain == "adaptive"
          else f"constant {sc.reproduction.kp:g}"),
         str(sc.demonstration.per_type) if sc.demonstration else "recorded",
         f"{sc.demonstration.noise} var {sc.demonstration.variance:g}" if sc.demonstration else "recorded",
         sc.units] for sc in res.scenarios]))
    L.append("")
    L.append("## Where we agree with the paper, and where we do not\n")
    L += [f"- {v}" for v in render_verdicts(res)] or [
        "No claim of the paper was tested: they need the paper's scenarios (`v_shape`, `s_shape`, `m_shape`) "
        "run with `calinon` and `hmmr` (and `gmm` for the crossing)."]
    L.append("")
    return L


def _line_seeds_note(res: TableResult) -> str:
    """The seeds of the ``[sweep]`` lines, where they are more than the table's."""
    seeds = res.config.line_seeds
    if not res.sweep_types or len(seeds) == len(res.config.seeds):
        return ""
    return (f"The `[sweep]` lines (switch points, decision accuracy) run over **{count(len(seeds), 'seed')}** "
            f"({seeds[0]}..{seeds[-1]}). ")


def _comparison_section(res: TableResult, comp: dict[str, list[dict]], img) -> list[str]:
    """Section 1: every method's rates and metrics per scenario, success by start, the figures."""
    L = ["## 1. Comparison per scenario\n"]
    L.append("Mean ± std over seeds of the per-seed mean over start points. **success**: intended type (any "
             "single type from an unbiased start), no switch, and the end within the completion tolerance of the "
             "goal; where the demonstrations end at rest, also a final speed below the scenario's `rest_speed` "
             "(came to rest near the goal); **switched**: changed type along the way; M1: same-step RMS against the expected trajectory; "
             "M2: the same after DTW alignment; M3: mean jerk; **decide**: steps until one type holds 90 % of the "
             "activation, over the runs that ever reach it (**decided**: their share); **end err**: distance from the last "
             "point to the goal (scenario units).\n")
    for sc in res.scenarios:
        L += _scenario_comparison(res, sc, comp[sc.name])
        for key, alt in ((f"{sc.name}_reproduce", "reproductions"), (f"{sc.name}_decision_map", "decision map")):
            shown = img(key, f"{sc.name} {alt}")
            if shown:
                L.append(shown + "\n")
    return L


def _scenario_comparison(res: TableResult, sc, rows_sc: list[dict]) -> list[str]:
    """One scenario's comparison table and its success rates by start point."""
    u, methods = sc.units, res.config.methods
    L = [f"### {sc.name}\n\n{sc.description}\n"]
    L.append(f"Over {rows_sc[0]['n_runs'] if rows_sc else 0} runs per method ({len(sc.starts)} starts x "
             f"{len(res.config.seeds)} seeds); success with its 95 % Wilson interval.\n")
    L.append(md_table(["method", "success [95 % CI]", "switched", "decided", f"M1 ({u})", f"M2 ({u})",
                       f"M3 ({u}/s³)", "decide (steps)", f"end err ({u})"], [
        [f"`{r['method']}`", _rate_ci(r["success_rate"], r["n_runs"]), percent(r["switch_rate"]),
         percent(r["decided_rate"]), _pm(r["m1_mean"], r["m1_std"]),
         _pm(r["m2_mean"], r["m2_std"]), _pm(r["m3_mean"], r["m3_std"], ".3g"),
         _pm(r["decision_time_mean"], r["decision_time_std"], ".1f"),
         _pm(r["completion_mean"], r["completion_std"])] for r in rows_sc]))
    if rows_sc and all(r["decision_time_mean"] == 0 and r["decision_time_std"] == 0 for r in rows_sc
                       if r["decision_time_mean"] is not None):
        L.append("\nEvery method decides at step 0 here: the start points lie in states that belong to one "
                 "type only (the kinds are told apart by where they start), so the first activation already "
                 "holds 90 % of the mass on one type.\n")
    L.append("\nSuccess rate by start point:\n")
    sbs = success_by_start(res.rows, sc, methods)
    L.append(md_table(["method"] + [f"{s.name} ({s.expect or 'any'})" for s in sc.starts],
                      [[f"`{r['method']}`"] + [percent(r[s.name]) for s in sc.starts] for r in sbs]))
    L.append("")
    return L


def _table1_section(res: TableResult, img) -> list[str]:
    """Section 2: the robot's end-effector RMS per method (the paper's Table 1)."""
    if not res.sim:
        return []
    cfg, methods, robot = res.config, res.config.methods, res.first_with("table1")
    L = ["## 2. Baxter end-effector RMS (the paper's Table 1)\n"]
    L.append(f"`{robot}` executed on the simulated Baxter ({cfg.sim}, every seed). As the paper measured it: "
             "from the **unbiased** start, against the expected trajectory of the type produced, same time "
             "steps, in metres, median [IQR] over seeds, in two norms: Euclidean RMS sqrt(mean_t |e_t|^2) and "
             "per-coordinate RMS sqrt(mean over steps and axes of e^2) (= Euclidean / sqrt(3) in 3-D). "
             "Tracking: against the commanded path (the robot's own error); outside: commanded points "
             "outside the workspace box.\n")
    iqr = lambda r, k: f"{_f(r[k + '_median'], '.4f')} [{_f(r[k + '_q25'], '.4f')}–{_f(r[k + '_q75'], '.4f')}]"  # noqa: E731
    L.append(md_table(["technique", "paper (m)", "Euclidean (m)", "per coordinate (m)", "tracking (m)",
                       "max err (m)", "IK failures", "outside"], [
        [f"`{r['method']}`", _f(r["paper_m"], ".5f"), iqr(r, "rms"), iqr(r, "coord"),
         _f(r["tracking_median"], ".2e"), _f(r["max_error_m"], ".4f"), str(r["ik_failures"]), str(r["outside_box"])]
        for r in table1_over_seeds(res.sim, robot, methods)]))
    L.append("")  # a table ends at a blank line: what follows is no row of it
    ratios = _ratios_to_reference(res.sim, robot, methods)
    if ratios:
        L.append(f"Median ratio to `{TABLE1_REFERENCE}` over seeds (the same in both norms): "
                 + ", ".join(ratios) + ".\n")
    shown = img("table1", "Table 1: end-effector paths and error, unbiased start")
    if shown:
        L.append(shown + "\n")
    L.append("Biased starts (they begin off the path, so their error includes the start offset):\n")
    L.append(md_table(["technique", "Euclidean (m)", "per coordinate (m)", "runs"], [
        [f"`{r['method']}`", iqr(r, "rms"), iqr(r, "coord"), str(r["n_runs"])]
        for r in table1_over_seeds(res.sim, robot, methods, unbiased=False)]))
    L.append("")
    return L


def _ratios_to_reference(sim: list[dict], robot: str, methods) -> list[str]:
    """Each method's median RMS ratio to :data:`TABLE1_REFERENCE` from the unbiased start, with its test."""
    return [f"`{m}` {t['ratio']:.2f} ({_p(t)})" for m, t in reference_ratios(sim, robot, methods).items()]


def _switch_section(res: TableResult, img) -> list[str]:
    """Section 3: the switch point of every method on every scenario with a ``[sweep]`` line
    and, where the line has a boundary, decision accuracy (:func:`_decision_block`)."""
    if not res.sweep_types:
        return []
    seeds = res.config.line_seeds
    L = ["## 3. Switch points and decision accuracy\n"]
    for name in res.sweep_types:
        sc = res.scenario(name)
        sw = sc.sweep
        L.append(f"### {name}\n")
        marked = ""
        if sw.window is not None:
            marked = (f" The dotted lines mark the window {sw.window[0]:g}..{sw.window[1]:g}"
                      + (" the paper swept." if sc.experiments.paper_switch_point else "."))
        L.append(f"Start {'xyz'[sw.axis]} swept from {sw.first:g} to {sw.last:g} in steps of {sw.step:g} (other "
                 f"coordinates of `{sw.base}`), {count(len(seeds), 'seed')} ({seeds[0]}..{seeds[-1]}); the switch point is "
                 "where the produced type first changes along the line. `none`: one type along the whole line."
                 f"{marked}\n")
        L.append(md_table(["method", "per seed", "median", "IQR", "clean splits", "paper"], [
            [f"`{r['method']}`", " ".join("none" if v is None else f"{v:.3f}" for v in r["per_seed"]),
             _f(r["median"]), f"{_f(r['q25'])}–{_f(r['q75'])}", f"{r['clean']}/{r['n_seeds']}",
             _f(r["paper"], ".2f") if sc.experiments.paper_switch_point else "–"]
            for r in res.sweep_summary(name)]))
        L.append("\n" + img(f"{name}_switch_point", "switch point") + "\n")
        if sw.decides:
            L += _decision_block(res, sc, img)
    return L


def _decision_block(res: TableResult, sc, img) -> list[str]:
    """One scenario's decision accuracy: per method over the line's seeds, with the seeds
    that never split the window and the switch point against the first states' durations."""
    sw, u = sc.sweep, sc.units
    summary = res.decision_summary(sc.name)
    if not summary:
        return []
    dec = [r for r in res.decision if r["scenario"] == sc.name]
    a, z = sw.counted
    ax = "xyz"[sw.axis]
    L = [f"#### Decision accuracy ({sc.name})\n"]
    L.append(f"The start alone should pick the type: from {ax} <= {sw.boundary - sw.margin:g} `{sw.low_type}`, from "
             f"{ax} >= {sw.boundary + sw.margin:g} `{sw.high_type}` ({u}; the boundary {sw.boundary:g}, "
             f"{sw.margin:g} either side not counted). **accuracy**: the share of the counted starts of "
             f"{ax} = {a:g}..{z:g} ({dec[0]['low_starts']} + {dec[0]['high_starts']} per seed) that give the "
             f"expected type, pooled over {count(summary[0]['n_seeds'], 'seed')}, with its 95 % Wilson interval counting the "
             "seeds as the units (the starts of one seed share its fit). **never split**: the seeds whose "
             f"window {a:g}..{z:g} gives one type only. **switch point**: median [IQR] over the seeds whose "
             f"whole line ({_line(sc.sweep)}) changes type. **x\\* vs n_high − n_low**: the switch point against how "
             f"many frames longer the state `{sw.high_type}` starts in lasts than `{sw.low_type}`'s (expected "
             "durations 1 / (1 − a_ii) of the states maximising pi_i s_ik), fitted over the seeds: "
             "x\\* = intercept + slope (n_high − n_low), Pearson r. `hmmr` takes its type at t = 0 from "
             "pi_i N_i(x_0), so its switch point follows the first states' durations "
             "(docs/algorithm.md section 3).\n")
    L.append(md_table(["method", "accuracy [95 % CI]", f"{sw.low_type} side", f"{sw.high_type} side",
                       "never split", f"switch point ({u})", "x\\* vs n_high − n_low"], [
        [f"`{r['method']}`", f"{r['accuracy']:.3f} [{r['ci_low']:.3f}–{r['ci_high']:.3f}]",
         _side(dec, r["method"], "low"), _side(dec, r["method"], "high"),
         _never_split(r["never_split"]),
         f"{_f(r['switch_median'])} [{_f(r['switch_q25'])}–{_f(r['switch_q75'])}] "
         f"({r['switch_found']}/{r['n_seeds']})",
         ("–" if r["slope"] is None else f"{r['intercept']:.3f} {r['slope']:+.4f}/frame, r = {r['r']:.2f}")]
        for r in summary]))
    L.append("\n" + img(f"{sc.name}_switch_gap", "switch point against the first states' durations") + "\n")
    return L


def _never_split(seeds: str) -> str:
    """The ``never_split`` cell (seed numbers, space-separated) as read: ``0``, ``1 (seed 0)``,
    ``2 (seeds 3, 7)``."""
    ids = seeds.split()
    return f"{len(ids)} ({plural(len(ids), 'seed')} {', '.join(ids)})" if ids else "0"


def _side(dec: list[dict], method: str, side: str) -> str:
    """A method's correct starts of one side over the seeds, e.g. ``770/820``."""
    rs = [r for r in dec if r["method"] == method]
    return f"{sum(r[side + '_correct'] for r in rs)}/{sum(r[side + '_starts'] for r in rs)}"


def _crossing_section(res: TableResult, comp: dict[str, list[dict]], img) -> list[str]:
    """Sections 4 and 5: the crossing failure and overcommitting, on the crossing scenario."""
    crossing = res.first_with("crossing")
    if crossing is None:
        return []
    c = comp[crossing]
    L = [f"## 4. Crossing failure ({crossing}, the paper's Fig. 3)\n"]
    L.append(md_table(["method", "runs that switch type", "success"],
                      [[f"`{r['method']}`", f"{round(r['switch_rate'] * r['n_runs'])}/{r['n_runs']}",
                        percent(r["success_rate"])] for r in c]))
    shown = img("crossing_failure", "crossing failure")
    L.append("\n" + (shown or "No `gmm` run switched type, so there is no failure to show.") + "\n")
    L.append(f"## 5. Overcommitting ({crossing}, the paper's Fig. 5)\n")
    L.append("Peak per-step velocity jump after the first 5 steps, divided by the mean demonstration speed, "
             "and M3 (mean jerk).\n")
    L.append(md_table(["method", "velocity jump", "M3"], [
        [f"`{r['method']}`", _pm(r["overcommit_mean"], r["overcommit_std"], ".2f"),
         _pm(r["m3_mean"], r["m3_std"], ".3g")] for r in c]))
    L.append("\n" + img("overcommit", "overcommitting") + "\n")
    return L


def _two_hmm_section(res: TableResult) -> list[str]:
    """Section 6: the scenario run with a second HMM on [velocity, acceleration]."""
    two_hmms = res.first_with("two_hmms")
    if two_hmms is None:
        return []
    two = res.two_hmm_comparison(two_hmms)
    L = [f"## 6. {two_hmms} with two HMMs (the paper's section 4.2)\n"]
    L.append("The second HMM is fitted on [velocity, acceleration] (accelerations by Savitzky-Golay); its "
             "regressed acceleration, activated by the same rule on the current velocity, is added to the "
             "controller as a feedforward term. M1 is averaged over the start points of each seed and "
             "compared seed by seed (Wilcoxon signed-rank; Holm-adjusted over the methods).\n")
    L.append(md_table(["method", "success (1 HMM)", "success (2 HMMs)", "M1 (1)", "M1 (2)", "median ΔM1",
                       "p", "p (Holm)"], [
        [f"`{r['method']}`", percent(r["success_1"]), percent(r["success_2"]), _f(r["m1_1"]), _f(r["m1_2"]),
         f"{r['m1_diff_median']:+.3f}", _f(r["p_wilcoxon"], ".3g"), _f(r["p_holm"], ".3g")] for r in two]))
    L.append("")
    return L


def _readings_section(res: TableResult) -> list[str]:
    """Section 7: the readings of the paper's Eq. 3 side by side, on the paper's scenarios."""
    paper_scenarios = [sc for sc in res.scenarios if sc.experiments.paper_switch_point or sc.experiments.crossing
                       or sc.experiments.two_hmms]
    family = [m for m in res.config.methods if m == "calinon" or m.startswith("hmmr")]
    if not paper_scenarios or not any(m.startswith("hmmr") for m in family):
        return []
    L = ["## 7. Readings of Eq. 3\n"]
    L.append("The printed Eq. 3 is garbled; every reading of it we ship, side by side (`calinon` for "
             "reference; docs/algorithm.md section 3). `hmmr` is GMR from the single most probable state of "
             "the forward variable; `hmmr_fwdstar` the printed formula with the state estimated by the forward "
             "variable; `hmmr_eq3` the formula read literally; `hmmr_maxproduct` the Viterbi-like reading. "
             "**decide**: median steps from the unbiased start until one type holds 90 % of the GMR weights; "
             "**M2** and **jump** (peak velocity jump / mean demonstration speed): medians over seeds.\n")
    for sc in paper_scenarios:
        L.append(f"### {sc.name}\n")
        L.append(md_table(["method", "decide (steps)", "success", "switched", "M2", "jump"], [
            [f"`{r['method']}`", _f(r["decision_median"], ".1f"), f"{r['successes']}/{r['n_runs']}",
             f"{r['switches']}/{r['n_runs']}", _f(r["m2_median"]), _f(r["jump_median"], ".2f")]
            for r in readings(res.rows, sc.name, family)]))
        L.append("")
    return L


def _fits_section(res: TableResult) -> list[str]:
    """The last section: how the fits went, per scenario."""
    L = ["## 9. Fits\n"]  # numbered as every section is, whether or not the ones before it ran
    L.append("**stopped**: `converged` (the last EM step changed the log-likelihood by less than `tol`), "
             "`reached n_iter`, or `likelihood decreased`: EM stopped after a step that lowered the "
             "log-likelihood by more than `tol`. With the covariance prior EM maximises the posterior, which "
             "can lower the plain likelihood a little; the fit is still used, and the report says how often.\n")
    L.append(md_table(["scenario", "states kept (median)", "EM iterations (median)", "stopped"], [
        [sc.name, f"{np.median([f['n_states_kept'] for f in fs]):.0f}/{fs[0]['n_states_fitted']}",
         f"{np.median([f['n_iter'] for f in fs]):.0f}",
         ", ".join(f"{k} {sum(f['stopped'] == k for f in fs)}" for k in sorted({f['stopped'] for f in fs}))]
        for sc in res.scenarios for fs in [[f for f in res.fits if f["scenario"] == sc.name]]]))
    L.append("")
    return L
