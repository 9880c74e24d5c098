"""The paper's claims, tested on a table's results: one typed verdict per claim, with the
numbers its rule was applied to (docs/algorithm.md section 7).

Each verdict's ``outcome`` is one of :data:`OUTCOMES`. The report words the verdicts
(:mod:`hmmr_bullet.output.report`); ``report.json`` lists their outcomes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..scenario import Scenario
from ..scenario.config import SweepConfig
from .paper import SWITCH_AT as PAPER_SWITCH_AT
from .paper import TABLE1_M as PAPER_TABLE1_M
from .stats import ALPHA, comparable, holm, median_iqr, paired_test, seed_means
from .table import TableResult

AGREES, DIFFERS, NOT_CONFIRMED, NOT_TESTABLE = "agrees", "differs", "does not confirm", "not testable"
#: what a verdict can say of a claim of the paper
OUTCOMES = (AGREES, DIFFERS, NOT_CONFIRMED, NOT_TESTABLE)
#: the method the others' Table 1 errors are divided by (the paper's baseline, Calinon et al. 2010)
TABLE1_REFERENCE = "calinon"
#: the success rate both HMM methods must reach on the m shape for the paper's claim to hold
M_SUCCESS_RATE = 0.5
#: seeds that must split the ``[sweep]`` line before a switch point is compared with the paper's
MIN_SPLIT_SEEDS = 3


@dataclass(frozen=True)
class Verdict:
    """A claim of the paper tested on one scenario's results: what the rule gave."""

    claim: ClassVar[str]  # a short name of the claim (``report.json``)
    scenario: str
    outcome: str

    def summary(self) -> dict:
        """The claim, the scenario and the outcome, for ``report.json``; with the method, for a
        claim made per method (a switch point's)."""
        out = {"claim": self.claim, "scenario": self.scenario, "outcome": self.outcome}
        method = getattr(self, "method", None)
        return out if method is None else {**out, "method": method}


def _one_sided(t: dict, against: bool) -> str:
    """The outcome of a one-sided paired test of the paper's direction: agrees if
    significant at :data:`ALPHA`, differs if the numbers point the other way (``against``),
    else does not confirm; not testable without a p-value."""
    if t["p"] is None:
        return NOT_TESTABLE
    if t["p"] < ALPHA:
        return AGREES
    return DIFFERS if against else NOT_CONFIRMED


@dataclass(frozen=True)
class Untested(Verdict):
    """A claim the table could not test because the methods it compares did not run:
    ``of`` is the claim (another verdict's ``claim``), ``needs`` the methods it needs, in
    words; ``method``: the method a per-method claim is of (a switch point's)."""

    of: str
    needs: str
    method: str | None = None

    @property
    def claim(self) -> str:
        """The claim it stands for."""
        return self.of


def _untested(scenario: str, of: str, needs: str, method: str | None = None) -> Untested:
    return Untested(scenario, NOT_TESTABLE, of=of, needs=needs, method=method)


@dataclass(frozen=True)
class NormFit:
    """calinon's Table 1 error in one norm: median and IQR over seeds, and whether the IQR
    holds the paper's figure."""

    norm: str
    median: float
    q25: float
    q75: float
    contains: bool


@dataclass(frozen=True)
class Table1Verdict(Verdict):
    """Table 1: calinon and hmmr end-effector RMS from the unbiased start, paired by seed, by
    the rule of :func:`~hmmr_bullet.experiments.stats.comparable` (``test``). ``fits``:
    calinon's error in both norms against the paper's figure."""

    claim: ClassVar[str] = "table1"
    test: dict
    calinon_m: float
    hmmr_m: float
    fits: tuple[NormFit, ...]


def table1_verdict(sim_rows: list[dict], scenario: str) -> Table1Verdict | Untested:
    """:class:`Table1Verdict` of the robot rows ``sim_rows`` of ``scenario``."""
    unb = [r for r in sim_rows if r["intended"] == "any"]
    c = seed_means(unb, scenario, "calinon", "rms_expected_m")
    h = seed_means(unb, scenario, "hmmr", "rms_expected_m")
    if not c or not h:
        return _untested(scenario, "table1", "calinon and hmmr run on the robot from the unbiased start")
    t = comparable(c, h)
    outcome = NOT_TESTABLE if t["comparable"] is None else AGREES if t["comparable"] else DIFFERS
    fits = []
    for key, norm in (("rms_expected_m", "Euclidean"), ("rms_expected_coord_m", "per-coordinate")):
        med, q25, q75 = median_iqr(seed_means(unb, scenario, "calinon", key).values())
        fits.append(NormFit(norm, med, q25, q75, q25 <= PAPER_TABLE1_M["calinon"] <= q75))
    return Table1Verdict(scenario, outcome, t, float(np.median(list(c.values()))),
                         float(np.median(list(h.values()))), tuple(fits))


def reference_ratios(sim_rows: list[dict], scenario: str, methods) -> dict[str, dict]:
    """Per method but :data:`TABLE1_REFERENCE`, its median RMS ratio to the reference from
    the unbiased start with its paired test (:func:`~hmmr_bullet.experiments.stats.comparable`);
    methods without a ratio are left out."""
    unbiased = [r for r in sim_rows if r["intended"] == "any"]
    ref = seed_means(unbiased, scenario, TABLE1_REFERENCE, "rms_expected_m")
    out = {}
    for m in methods:
        if m == TABLE1_REFERENCE or not ref:
            continue
        t = comparable(ref, seed_means(unbiased, scenario, m, "rms_expected_m"))
        if t["ratio"] is not None:
            out[m] = t
    return out


@dataclass(frozen=True)
class SwitchPointVerdict(Verdict):
    """Section 4.3: one method's V switch point over the seeds whose ``[sweep]`` line
    changes type, against the paper's: its value inside our IQR agrees, outside differs
    (``side``: where it lies). Too few split seeds (:data:`MIN_SPLIT_SEEDS`): not testable,
    and no numbers. ``sweep``: the scenario's line (None: not known)."""

    claim: ClassVar[str] = "switch_point"
    method: str
    paper: float
    n_split: int
    n_seeds: int
    median: float | None = None
    q25: float | None = None
    q75: float | None = None
    low: float | None = None
    high: float | None = None
    in_window: int | None = None  # of the split seeds, those whose switch lies in the sweep's window
    side: str | None = None  # "inside", "below" or "above" our IQR
    sweep: SweepConfig | None = None
    paper_window: bool = False  # the window is the paper's


@dataclass(frozen=True)
class SwitchOrderVerdict(Verdict):
    """Section 4.3: hmmr switches right of calinon, seed by seed over the seeds where both
    split (one-sided Wilcoxon of hmmr - calinon > 0: agrees if significant, differs if
    calinon is right of hmmr on most seeds, else does not confirm). ``n`` = 0: no seed
    where both split."""

    claim: ClassVar[str] = "switch_order"
    paper_gap: float
    n: int = 0
    median: float | None = None
    low: float | None = None
    high: float | None = None
    n_right: int = 0  # seeds where hmmr switches right of calinon
    n_left: int = 0
    test: dict | None = None


def switch_verdicts(summary: list[dict], sc: Scenario | None = None) -> list[Verdict]:
    """The switch points of hmmr and calinon (those of them in ``summary``, a
    :func:`~hmmr_bullet.experiments.stats.sweep_summary`) and, with both, their order.
    ``sc``: the scenario, for its line and the paper's window."""
    by = {r["method"]: r for r in summary}
    name = "" if sc is None else sc.name
    sw = None if sc is None else sc.sweep
    out: list[Verdict] = []
    for m, paper in PAPER_SWITCH_AT.items():
        r = by.get(m)
        if r is None:
            out.append(_untested(name, "switch_point", m, method=m))
            continue
        common = dict(method=m, paper=paper, n_split=r["n_split"], n_seeds=r["n_seeds"], sweep=sw,
                      paper_window=sc is not None and sc.experiments.paper_switch_point)
        if r["n_split"] < MIN_SPLIT_SEEDS:
            out.append(SwitchPointVerdict(name, NOT_TESTABLE, **common))
            continue
        found = [v for v in r["per_seed"] if v is not None]
        in_window = None
        if sw is not None and sw.window is not None:
            a, z = sw.window
            in_window = sum(a <= v <= z for v in found)
        inside = r["q25"] <= paper <= r["q75"]
        side = "inside" if inside else ("below" if paper < r["q25"] else "above")
        out.append(SwitchPointVerdict(name, AGREES if inside else DIFFERS, median=r["median"], q25=r["q25"],
                                      q75=r["q75"], low=min(found), high=max(found), in_window=in_window,
                                      side=side, **common))
    if "hmmr" in by and "calinon" in by:
        out.append(_switch_order(name, by["hmmr"]["per_seed"], by["calinon"]["per_seed"]))
    else:
        out.append(_untested(name, "switch_order", "hmmr and calinon"))
    return out


def _switch_order(name: str, hmmr: list, calinon: list) -> SwitchOrderVerdict:
    gap = PAPER_SWITCH_AT["hmmr"] - PAPER_SWITCH_AT["calinon"]
    h = {s: v for s, v in enumerate(hmmr) if v is not None}
    c = {s: v for s, v in enumerate(calinon) if v is not None}
    both = sorted(h.keys() & c.keys())
    if not both:
        return SwitchOrderVerdict(name, NOT_TESTABLE, paper_gap=gap)
    d = np.array([h[s] - c[s] for s in both])
    t = paired_test(c, h, alternative="greater")
    n_right, n_left = int((d > 0).sum()), int((d < 0).sum())
    return SwitchOrderVerdict(name, _one_sided(t, against=n_left > n_right), paper_gap=gap, n=len(d),
                              median=float(np.median(d)), low=float(d.min()), high=float(d.max()), n_right=n_right,
                              n_left=n_left, test=t)


@dataclass(frozen=True)
class Share:
    """One method's share of the left-biased starts that give the left type: pooled over
    the seeds, and the median and IQR of the per-seed shares."""

    pooled: float
    median: float
    q25: float
    q75: float


@dataclass(frozen=True)
class BiasedVVerdict(Verdict):
    """Fig. 10: from left-biased V starts, hmmr gives the left type more often than calinon.

    With decision rows (``shares`` set: the side of the ``[sweep]`` boundary whose type is
    ``left``, ``side``, every counted start of each of ``n_seeds`` seeds), else from the
    scenario's left-biased starts (``left``; ``rates`` over runs); either way paired by seed
    (``test``: one-sided Wilcoxon of hmmr's per-seed share greater than calinon's): agrees if
    significant, differs if hmmr's share over every run is not larger, else does not confirm."""

    claim: ClassVar[str] = "biased_v"
    shares: dict[str, Share] | None = None  # hmmr and calinon, from the line
    side: str | None = None  # "low" or "high": the side of the boundary whose type is "left"
    n_starts: int = 0  # counted starts of that side per seed
    n_seeds: int = 0
    test: dict | None = None
    sweep: SweepConfig | None = None
    left: tuple[str, ...] = ()  # the left-biased starts, without decision rows
    rates: dict[str, float] | None = None


def biased_v_verdict(rows: list[dict], sc: Scenario, decision: list[dict] | None = None) -> BiasedVVerdict | Untested:
    """:class:`BiasedVVerdict` of ``sc`` from its decision rows, else from its run ``rows``."""
    dec = [r for r in decision or [] if r["scenario"] == sc.name]
    sw = sc.sweep
    side = None if sw is None else "low" if sw.low_type == "left" else "high" if sw.high_type == "left" else None
    if dec and side and {"hmmr", "calinon"} <= {r["method"] for r in dec}:
        right, n = f"{side}_correct", f"{side}_starts"
        share = {m: {r["seed"]: r[right] / r[n] for r in dec if r["method"] == m} for m in ("hmmr", "calinon")}
        pooled = {m: sum(r[right] for r in dec if r["method"] == m) / sum(r[n] for r in dec if r["method"] == m)
                  for m in share}
        t = paired_test(share["calinon"], share["hmmr"], alternative="greater")
        shares = {m: Share(pooled[m], *median_iqr(v.values())) for m, v in share.items()}
        outcome = _one_sided(t, against=pooled["hmmr"] <= pooled["calinon"])
        return BiasedVVerdict(sc.name, outcome, shares=shares, side=side, n_starts=dec[0][n],
                              n_seeds=len(share["hmmr"]), test=t, sweep=sw)
    left = tuple(s.name for s in sc.starts if s.expect == "left")
    runs = [r for r in rows if r["scenario"] == sc.name and r["start"] in left and r["hmms"] == 1]
    went = [dict(r, went_left=float(r["followed"] == r["intended"])) for r in runs]
    per_seed = {m: seed_means(went, sc.name, m, "went_left") for m in ("hmmr", "calinon")}
    if not per_seed["hmmr"] or not per_seed["calinon"]:
        return _untested(sc.name, "biased_v", "hmmr and calinon")
    rate = {m: float(np.mean([r["went_left"] for r in went if r["method"] == m])) for m in per_seed}
    t = paired_test(per_seed["calinon"], per_seed["hmmr"], alternative="greater")
    return BiasedVVerdict(sc.name, _one_sided(t, against=rate["hmmr"] <= rate["calinon"]), n_seeds=t["n"], test=t,
                          left=left, rates=rate)


@dataclass(frozen=True)
class CrossingVerdict(Verdict):
    """Fig. 3: gmm switches type after the crossing more often than every HMM method
    (per-seed switch rates, one-sided Wilcoxon, Holm-adjusted over the HMM methods;
    ``worst``: the largest adjusted p, None where no test ran). ``switch_rates`` over runs,
    per method. A gmm that never switches differs whatever the number of seeds: the failure
    the claim is about did not happen."""

    claim: ClassVar[str] = "crossing"
    switch_rates: dict[str, float]
    n_seeds: int = 0
    worst: float | None = None


def crossing_verdict(rows: list[dict], comp: list[dict], scenario: str) -> CrossingVerdict | Untested:
    """:class:`CrossingVerdict` of ``scenario`` from its runs and their comparison ``comp``."""
    by = {r["method"]: r for r in comp}
    hmm = [m for m in by if m != "gmm"]
    if "gmm" not in by or not hmm:
        return _untested(scenario, "crossing", "gmm and at least one HMM method")
    rates = {m: by[m]["switch_rate"] for m in by}
    if by["gmm"]["switch_rate"] == 0:
        return CrossingVerdict(scenario, DIFFERS, rates)
    g = seed_means(rows, scenario, "gmm", "switched")
    tests = [paired_test(seed_means(rows, scenario, m, "switched"), g, alternative="greater") for m in hmm]
    adj = holm([t["p"] for t in tests])
    if any(p is None for p in adj):
        return CrossingVerdict(scenario, NOT_TESTABLE, rates, tests[0]["n"])
    worst = max(adj)
    return CrossingVerdict(scenario, AGREES if worst < ALPHA else NOT_CONFIRMED, rates, tests[0]["n"], worst)


@dataclass(frozen=True)
class OvercommitVerdict(Verdict):
    """Fig. 5: hmmr's peak velocity jumps are larger than calinon's, paired by seed
    (one-sided Wilcoxon). ``hmmr`` and ``calinon``: their comparison rows."""

    claim: ClassVar[str] = "overcommit"
    hmmr: dict
    calinon: dict
    test: dict


def overcommit_verdict(comp: list[dict], rows: list[dict], scenario: str) -> OvercommitVerdict | Untested:
    """:class:`OvercommitVerdict` of ``scenario`` from its comparison ``comp`` and runs."""
    by = {r["method"]: r for r in comp}
    if not {"calinon", "hmmr"} <= by.keys():
        return _untested(scenario, "overcommit", "calinon and hmmr")
    jumps = {m: seed_means(rows, scenario, m, "overcommit") for m in ("calinon", "hmmr")}
    t = paired_test(jumps["calinon"], jumps["hmmr"], alternative="greater")
    outcome = NOT_TESTABLE if t["p"] is None else AGREES if t["p"] < ALPHA else NOT_CONFIRMED
    return OvercommitVerdict(scenario, outcome, by["hmmr"], by["calinon"], t)


@dataclass(frozen=True)
class MShapeVerdict(Verdict):
    """The m shape: calinon and hmmr both succeed (rule: both at least
    :data:`M_SUCCESS_RATE`). ``success_rates`` over runs."""

    claim: ClassVar[str] = "m_success"
    success_rates: dict[str, float] | None = None


@dataclass(frozen=True)
class TwoHmmVerdict(Verdict):
    """Section 4.2: a second HMM has no significant effect on M1 (Wilcoxon per seed,
    Holm-adjusted over methods). ``changed``: the median M1 change of each method it
    changes significantly (empty: agrees; None: too few seeds, not testable)."""

    claim: ClassVar[str] = "two_hmms"
    changed: dict[str, float] | None = None


def m_verdicts(comp: list[dict], two: list[dict], scenario: str) -> list[Verdict]:
    """The m shape's success (with calinon and hmmr) and, with ``two`` (a
    :func:`~hmmr_bullet.experiments.stats.two_hmm_comparison`), the effect of a second HMM."""
    by = {r["method"]: r for r in comp}
    out: list[Verdict] = []
    if {"calinon", "hmmr"} <= by.keys():
        rates = {m: by[m]["success_rate"] for m in ("calinon", "hmmr")}
        ok = all(v >= M_SUCCESS_RATE for v in rates.values())
        out.append(MShapeVerdict(scenario, AGREES if ok else DIFFERS, rates))
    else:
        out.append(_untested(scenario, "m_success", "calinon and hmmr"))
    if two:
        if any(r["p_holm"] is None for r in two):
            out.append(TwoHmmVerdict(scenario, NOT_TESTABLE))
        else:
            changed = {r["method"]: r["m1_diff_median"] for r in two if r["p_holm"] < ALPHA}
            out.append(TwoHmmVerdict(scenario, DIFFERS if changed else AGREES, changed))
    return out


def table_verdicts(res: TableResult) -> list[Verdict]:
    """Every claim of the paper the table tested, in the report's order (computed once per
    result, as its other summaries are)."""
    return res.once(("verdicts",), lambda: _verdicts(res))


def _verdicts(res: TableResult) -> list[Verdict]:
    robot, paper_v = res.first_with("table1"), res.first_with("paper_switch_point")
    crossing, two_hmms = res.first_with("crossing"), res.first_with("two_hmms")
    out: list[Verdict] = []
    if res.sim:
        out.append(table1_verdict(res.sim, robot))
    if paper_v in res.sweep_types:
        out += switch_verdicts(res.sweep_summary(paper_v), res.scenario(paper_v))
    if paper_v is not None:
        out.append(biased_v_verdict(res.rows, res.scenario(paper_v), res.decision))
    if crossing is not None:
        comp = res.comparison(crossing)
        out += [crossing_verdict(res.rows, comp, crossing), overcommit_verdict(comp, res.rows, crossing)]
    if two_hmms is not None:
        out += m_verdicts(res.comparison(two_hmms), res.two_hmm_comparison(two_hmms), two_hmms)
    return out
