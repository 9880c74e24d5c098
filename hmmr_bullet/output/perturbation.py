"""The perturbation-recovery section of REPORT.md (:mod:`hmmr_bullet.experiments.perturbation`),
from the table's results alone; its figures are :func:`~hmmr_bullet.output.figures.push_success_figure`
and :func:`~hmmr_bullet.output.figures.pushed_runs_figure`."""

from __future__ import annotations

from ..experiments import perturbation as pert
from ..experiments.table import TableResult
from .markdown import md_table, percent

def _rate(s: dict) -> str:
    k = round(s["success_rate"] * s["n_runs"])
    return f"{k}/{s['n_runs']}"


def _sec(v) -> str:
    return "–" if v is None else f"{v:.2f}"


def section(number: int, res: TableResult, img) -> list[str]:
    """The report's perturbation section, numbered ``number``, of the table ``res`` (its pushed
    runs, per scenario the free arm's displacement (m) and the force (N) of each push size and
    the arm's stiffness (N/m)); ``img(key, alt)`` links a figure."""
    rows, methods = res.perturbation, res.config.methods
    if not rows:
        return []
    names = list(res.pushes)
    displacement = {n: res.pushes[n].displacement for n in names}
    forces = {n: res.pushes[n].forces for n in names}
    stiffness = {n: res.pushes[n].stiffness for n in names}
    seeds = sorted({r["seed"] for r in rows})
    closed = [c for c in pert.conditions() if c.loop == "closed"]
    opened = [c for c in pert.conditions() if c.loop == "open"]
    L = [f"## {number}. Perturbation recovery (beyond the paper)\n",
         f"Each method runs from the unbiased start on the impedance-controlled arm ({pert.CONTROL} mode: "
         "gravity compensated, a Cartesian spring and damper to the target) and is pushed once on its end "
         f"effector for {pert.PUSH_DURATION:g} s, perpendicular to its path, towards the nearest other type: at "
         f"{len(pert.PUSH_SIZES)} sizes and {len(pert.PUSH_TIMES)} times, before its decision (half-way to the "
         "decision time of its own offline reproduction; at the first tick for a method that decides at once) and "
         "after it (a quarter of the remaining run past it). Closed loop, the policy continues from wherever the "
         "arm is; open loop, the arm is pulled back to the time-indexed path. Every closed-loop condition runs; "
         f"open loop only {', '.join(f'{c.size} {c.time}' for c in opened)}, the comparison of the two loops at "
         f"one push, to keep `make table` short. Seeds {seeds[0]}-{seeds[-1]} ({len(seeds)}); success is as for "
         "the reproductions: the type of the unpushed reproduction kept, at rest within tolerance of its goal. "
         "This is beyond the paper: the numbers are findings, not verdicts against it.\n",
         md_table(["scenario", "stiffness (N/m)"] + [f"{s} push: N (free arm, mm)" for s in pert.PUSH_SIZES],
                  [[f"`{n}`", f"{stiffness[n]:.0f}"] + [f"{forces[n][s]:.0f} ({1000 * displacement[n][s]:.0f})"
                                                        for s in pert.PUSH_SIZES] for n in names]),
         "\nThe free arm's displacement is measured: the arm held still at the start, pushed alone, its peak "
         "distance from where it was held.\n"]
    summaries = {n: res.push_summary(n) for n in names}
    for n in names:
        by = {(s["method"], s["loop"], s["size"], s["time"]): s for s in summaries[n]}
        L.append(f"### {n}\n")
        L.append("Successes over seeds, per condition (closed loop; push size and time):\n")
        L.append(md_table(["method", "decision (s)"] + [f"{c.size} {c.time}" for c in closed]
                          + [f"open: {c.size} {c.time}" for c in opened], [
            [f"`{m}`", _sec(by[(m, "closed", closed[0].size, closed[0].time)]["decision_median_s"])]
            + [_rate(by[(m, c.loop, c.size, c.time)]) for c in closed + opened] for m in methods]))
        for c in opened:
            L.append(f"\nThe {c.size} push {c.time} the decision, closed loop against open loop (medians over "
                     "seeds; recovery: from the push until the arm is back within tolerance of a path for good, "
                     "over the runs that came back):\n")
            head = ["method", "loop", "success", "type changed", "at rest on a goal", "recovered",
                    "recovery (s)", "peak speed (m/s)", "extra path (m)"]
            body = []
            for m in methods:
                for loop in ("closed", "open"):
                    s = by[(m, loop, c.size, c.time)]
                    body.append([f"`{m}`", loop, _rate(s), percent(s["changed_rate"]), percent(s["at_goal_rate"]),
                                 f"{s['recovered']}/{s['n_runs']}", _sec(s["recovery_median_s"]),
                                 _sec(s["peak_speed_median_mps"]), f"{s['extra_length_median_m']:.3f}"])
            L.append(md_table(head, body))
        L.append("\n" + "\n\n".join(_findings(n, summaries[n], methods)) + "\n")
        L.append("\n" + img(f"{n}_pushed_runs", f"{n}: one pushed run per method") + "\n")
    L.append("\n" + img("perturbation_success", "success against push size") + "\n")
    return L


def _findings(name: str, summary: list[dict], methods) -> list[str]:
    """Statements the numbers of one scenario support, each with its numbers."""
    out = []
    for c in (c for c in pert.conditions() if c.loop == "open"):
        pair = {(s["method"], s["loop"]): s for s in summary if s["size"] == c.size and s["time"] == c.time}
        n = sum(pair[(m, "closed")]["n_runs"] for m in methods)
        kc = sum(round(pair[(m, "closed")]["success_rate"] * pair[(m, "closed")]["n_runs"]) for m in methods)
        ko = sum(round(pair[(m, "open")]["success_rate"] * pair[(m, "open")]["n_runs"]) for m in methods)
        ch_c = sum(round(pair[(m, "closed")]["changed_rate"] * pair[(m, "closed")]["n_runs"]) for m in methods)
        ch_o = sum(round(pair[(m, "open")]["changed_rate"] * pair[(m, "open")]["n_runs"]) for m in methods)
        out.append(f"**Finding ({name}, {c.size} push {c.time} the decision):** over all methods, closed loop "
                   f"kept its type and came to rest on its goal in {kc}/{n} runs, open loop in {ko}/{n}; the push "
                   f"changed the type followed in {ch_c}/{n} closed-loop runs and {ch_o}/{n} open-loop runs.")
    for when in pert.PUSH_TIMES:
        counts = []
        for m in methods:
            rs = [s for s in summary if s["method"] == m and s["loop"] == "closed" and s["time"] == when]
            counts.append(f"`{m}` {sum(round(s['success_rate'] * s['n_runs']) for s in rs)}/"
                          f"{sum(s['n_runs'] for s in rs)}")
        out.append(f"**Finding ({name}, closed loop, pushes {when} the decision, every size):** successes "
                   f"{', '.join(counts)}.")
    return out
