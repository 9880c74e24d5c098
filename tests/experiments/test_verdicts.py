"""The verdicts follow their stated rules on hand-made rows, and their sentences say the
numbers the rules were applied to."""

import json
import re

import numpy as np
import pytest

from hmmr_bullet.experiments.stats import comparison, sweep_summary
from hmmr_bullet.experiments.verdicts import (OUTCOMES, Verdict, biased_v_verdict, crossing_verdict, switch_verdicts,
                                              table1_verdict, table_verdicts)
from hmmr_bullet.output.report import sentence


def _crossing(run_row, gmm_switches, hmmr_switches):
    """8 seeds x 3 starts; ``*_switches(seed, start)`` says whether that run switched."""
    rows = [run_row(s, st, method=m, switched=f(s, st))
            for s in range(8) for st in range(3) for m, f in (("gmm", gmm_switches), ("hmmr", hmmr_switches))]
    v = crossing_verdict(rows, comparison(rows, "sc", ["gmm", "hmmr"]), "sc")
    return v, sentence(v)


def _switch(rows, methods=("hmmr", "calinon"), sc=None):
    verdicts = switch_verdicts(sweep_summary(rows, "v", list(methods)), sc)
    return [v.outcome for v in verdicts], [sentence(v) for v in verdicts]


def test_verdicts_follow_the_numbers(run_row):
    v, text = _crossing(run_row, lambda s, st: st > 0, lambda s, st: s == 0 and st == 0)
    assert v.outcome == "agrees" and text.endswith("**agrees**.") and v.worst < 0.05
    assert v.switch_rates == pytest.approx({"gmm": 2 / 3, "hmmr": 1 / 24}) and v.n_seeds == 8
    v, text = _crossing(run_row, lambda s, st: st == 0, lambda s, st: st == 0)
    assert v.outcome == "does not confirm" and text.endswith("**does not confirm**.")
    v, text = _crossing(run_row, lambda s, st: False, lambda s, st: st == 1)
    assert v.outcome == "differs" and "failure is not reproduced: **differs**" in text
    sweep = [{"scenario": "v", "seed": s, "method": m, "switch_at": at, "n_changes": 1}
             for s, (h, c) in enumerate([(1.93, 1.60), (1.95, 1.63), (1.94, 1.62)])
             for m, at in (("hmmr", h), ("calinon", c))]
    outcomes, (hmmr, calinon, order) = _switch(sweep)
    assert outcomes == ["agrees", "agrees", "not testable"]  # 3 seeds: too few for the paired test
    assert "**agrees**" in hmmr and "**agrees**" in calinon
    assert "the paper's order, on 3 of 3: the paper's order on every seed" in order
    assert "**not testable**" in order
    flipped = [dict(r, switch_at=r["switch_at"] + (0.5 if r["seed"] == 0 and r["method"] == "calinon" else 0.0))
               for r in sweep]
    order = _switch(flipped)[1][2]
    assert "on 2 of 3: a single run per method, as in the paper, can give either order" in order
    few = [r for r in sweep if r["seed"] < 2]
    outcomes, texts = _switch(few)
    assert outcomes == ["not testable"] * 3 and " ".join(texts).count("**not testable**") == 3
    # a table run without calinon tests neither calinon's switch point nor the order, and says so
    outcomes, alone = _switch([r for r in sweep if r["method"] == "hmmr"], ("hmmr",))
    assert outcomes == ["agrees", "not testable", "not testable"] and "calinon" not in alone[0]
    assert alone[1] == ("**V switch point, calinon (paper 1.62):** needs calinon, which this table did not run: "
                        "**not testable**.")
    assert alone[2].startswith("**V switch point, order") and "needs hmmr and calinon, which" in alone[2]


def _v_sweep(hmmr_at, calinon_at):
    """Sweep rows of seeds 0.. for hmmr and calinon switching at the given points."""
    return [{"scenario": "v", "seed": s, "method": m, "switch_at": at, "n_changes": 1}
            for s, pair in enumerate(zip(hmmr_at, calinon_at)) for m, at in zip(("hmmr", "calinon"), pair)]


def test_switch_verdicts_state_the_spread_over_seeds(scenario_dir):
    from hmmr_bullet import Scenario

    sc = Scenario.load(scenario_dir / "v_shape.toml")
    h = [1.90 + 0.01 * s for s in range(8)]  # IQR 1.9175-1.9525 holds 1.94
    rows = _v_sweep(h, [x - 0.3 for x in h])  # calinon's IQR 1.6175-1.6525 holds 1.62; hmmr right on 8 of 8
    outcomes, (hmmr, calinon, order) = _switch(rows, sc=sc)
    assert outcomes == ["agrees", "agrees", "agrees"]
    q25, q75 = np.percentile(h, [25, 75])
    assert f"median 1.935, IQR {q25:.3f}–{q75:.3f}, range 1.900–1.970 over the 8 of 8 seeds" in hmmr
    assert "on x = 0.5..3.5" in hmmr and "8 of them inside the window 1.5..2.5 the paper swept" in hmmr
    assert hmmr.endswith("inside our IQR: **agrees**.") and calinon.endswith("inside our IQR: **agrees**.")
    assert "hmmr switches right of calinon beyond chance, **agrees**" in order and "on 8 of 8" in order
    # calinon right of hmmr on 6 of 8 seeds, both IQRs away from the paper's values
    rows = _v_sweep([2.6] * 8, [2.7] * 6 + [2.1] * 2)
    outcomes, (hmmr, calinon, order) = _switch(rows, sc=sc)
    assert outcomes == ["differs", "differs", "differs"]
    assert "0 of them inside the window" in hmmr  # every hmmr switch right of 2.5
    assert "lies below our IQR: **differs**" in hmmr and "lies below our IQR: **differs**" in calinon
    assert "calinon switches right of hmmr on 6 of 8, **differs**" in order


def test_the_biased_v_verdict_pairs_the_low_side_by_seed(scenario_dir):
    from hmmr_bullet import Scenario

    sc = Scenario.load(scenario_dir / "v_shape.toml")

    def verdict_biased_v(runs, sc, decision):
        v = biased_v_verdict(runs, sc, decision)
        return v.outcome, sentence(v)

    def rows(hmmr_left, calinon_left):
        return [{"scenario": "v_shape", "seed": s, "method": m, "low_correct": k, "low_starts": 41,
                 "high_correct": 41, "high_starts": 41} for s in range(8)
                for m, k in (("hmmr", hmmr_left[s]), ("calinon", calinon_left[s]))]

    outcome, text = verdict_biased_v([], sc, rows([41] * 8, [30, 31, 32, 33, 34, 35, 36, 37]))
    assert outcome == "agrees" and "from the 41 starts x = 1.5..1.9 of the line, each of 8 seeds" in text
    assert "hmmr gives the left type from 100 %" in text and "larger on 8 of 8 seeds" in text
    assert text.endswith("hmmr goes left more often, **agrees**.")
    outcome, text = verdict_biased_v([], sc, rows([30] * 8, [41] * 8))
    assert outcome == "differs" and text.endswith("**differs** (calinon goes left at least as often).")
    outcome, text = verdict_biased_v([], sc, rows([41, 30] * 4, [35] * 8))  # larger on half the seeds only
    assert outcome == "does not confirm" and text.endswith("not beyond chance, **does not confirm**.")


def test_the_biased_v_verdict_reads_the_side_of_the_left_type(scenario_dir, tmp_path):
    """A scenario whose [sweep] names the types the other way round: the left type's side is
    the high one, and its counts are the claim's."""
    from hmmr_bullet import Scenario

    text = (scenario_dir / "v_shape.toml").read_text()
    text = text.replace('low_type = "left"\nhigh_type = "right"', 'low_type = "right"\nhigh_type = "left"')
    (tmp_path / "swapped.toml").write_text(text)
    sc = Scenario.load(tmp_path / "swapped.toml")
    rows = [{"scenario": sc.name, "seed": s, "method": m, "low_correct": 0, "low_starts": 30,
             "high_correct": k, "high_starts": 41} for s in range(8) for m, k in (("hmmr", 41), ("calinon", 20))]
    v = biased_v_verdict([], sc, rows)
    assert (v.outcome, v.side, v.n_starts) == ("agrees", "high", 41)
    assert (v.shares["hmmr"].pooled, v.shares["calinon"].pooled) == (1.0, 20 / 41)
    assert "from the 41 starts x = 2.1..2.5 of the line, each of 8 seeds: hmmr gives the left type" in sentence(v)


def test_without_decision_rows_the_biased_v_verdict_pairs_the_left_starts_by_seed(scenario_dir, run_row):
    """From the run rows (no [sweep] boundary was run): one seed where both went left was a
    "differs" (calinon at least as often), with no test."""
    from hmmr_bullet import Scenario

    sc = Scenario.load(scenario_dir / "v_shape.toml")
    left = [s.name for s in sc.starts if s.expect == "left"]

    def runs(seeds, hmmr_left, calinon_left):
        return [run_row(seed, st, method=m, scenario="v_shape", intended="left",
                        followed="left" if went(seed) else "right")
                for seed in range(seeds) for st in left for m, went in (("hmmr", hmmr_left), ("calinon", calinon_left))]

    one = biased_v_verdict(runs(1, lambda s: True, lambda s: True), sc)
    assert one.outcome == "not testable" and one.shares is None and "1 seed: too few to test" in sentence(one)
    v = biased_v_verdict(runs(8, lambda s: True, lambda s: s == 0), sc)
    assert (v.outcome, v.rates) == ("agrees", {"hmmr": 1.0, "calinon": 1 / 8}) and v.n_seeds == 8
    assert biased_v_verdict(runs(8, lambda s: s < 2, lambda s: True), sc).outcome == "differs"


def test_the_switch_order_says_which_order_the_seeds_give():
    def order(pairs):
        rows = [{"scenario": "v", "seed": s, "method": m, "switch_at": at, "n_changes": 1}
                for s, (h, c) in enumerate(pairs) for m, at in (("hmmr", h), ("calinon", c))]
        return sentence(switch_verdicts(sweep_summary(rows, "v", ["hmmr", "calinon"]))[-1])

    assert "on 0 of 3: the opposite order on every seed" in order([(1.5, 1.9), (1.6, 1.8), (1.5, 1.7)])
    assert "on 3 of 3: the paper's order on every seed" in order([(1.9, 1.5), (1.8, 1.6), (1.7, 1.5)])
    assert "on 0 of 3: the same switch point on every seed" in order([(1.9, 1.9)] * 3)
    assert "on 1 of 3: the paper's order on 1 seed, the same switch point on 2 seeds" in order(
        [(1.9, 1.5), (1.8, 1.8), (1.7, 1.7)])


def _sim(seed, method, rms, intended="any"):
    return {"scenario": "s", "seed": seed, "method": method, "start": "u" if intended == "any" else "b",
            "intended": intended, "rms_expected_m": rms, "rms_expected_coord_m": rms / 3 ** 0.5,
            "rms_commanded_m": 1e-6, "max_error_m": rms, "ik_failures": 0, "outside_box": 0}


def test_table1_verdict_follows_the_comparable_rule():
    def verdict_table1(rows, scenario):
        return sentence(table1_verdict(rows, scenario))

    base = {s: 0.015 + 0.002 * s for s in range(10)}
    same = [_sim(s, "calinon", v) for s, v in base.items()] + \
           [_sim(s, "hmmr", v * (1.02 if s % 2 else 0.99)) for s, v in base.items()]
    v = table1_verdict(same, "s")
    assert v.outcome == "agrees" and v.test["ratio"] == pytest.approx(1.0, abs=0.03)
    text = verdict_table1(same, "s")
    assert "comparable, **agrees**" in text and "median ratio hmmr / calinon 1.0" in text
    worse = [_sim(s, "calinon", v) for s, v in base.items()] + [_sim(s, "hmmr", 1.6 * v) for s, v in base.items()]
    assert table1_verdict(worse, "s").outcome == "differs"
    text = verdict_table1(worse, "s")
    assert "**differs**" in text and "median ratio hmmr / calinon 1.60" in text
    # biased starts do not enter Table 1: a huge error from a biased start changes nothing
    biased = same + [_sim(s, "hmmr", 9.0, intended="plus") for s in base]
    assert verdict_table1(biased, "s") == verdict_table1(same, "s")
    # the paper's 0.0137 m is inside the per-coordinate IQR of these numbers, not the Euclidean
    euclid, coord = text.split("The paper's 0.0137 m against calinon's:")[1].split("per-coordinate")
    assert "(contains it)" in coord and "(contains it)" not in euclid
    assert [(f.norm, f.contains) for f in table1_verdict(worse, "s").fits] == [("Euclidean", False),
                                                                              ("per-coordinate", True)]
    # without both methods on the robot there is nothing to compare
    assert table1_verdict([r for r in same if r["method"] == "hmmr"], "s").outcome == "not testable"


def test_the_m_shape_verdicts_follow_their_rules():
    from hmmr_bullet.experiments.verdicts import m_verdicts

    comp = [{"method": "calinon", "success_rate": 0.5}, {"method": "hmmr", "success_rate": 0.9}]
    two = [{"method": "calinon", "p_holm": 0.01, "m1_diff_median": -0.02}, {"method": "hmmr", "p_holm": 0.4,
                                                                          "m1_diff_median": 0.001}]
    m, second = m_verdicts(comp, two, "m")
    assert (m.outcome, second.outcome, second.changed) == ("agrees", "differs", {"calinon": -0.02})
    assert "(rule: both at least 50 %): **agrees**." in sentence(m)
    assert "M1 changes significantly for calinon (median change calinon -0.020): **differs**." in sentence(second)
    m, second = m_verdicts([dict(comp[0], success_rate=0.4), comp[1]], [dict(r, p_holm=0.3) for r in two], "m")
    assert (m.outcome, second.outcome) == ("differs", "agrees")
    assert m_verdicts(comp, [dict(two[0], p_holm=None), two[1]], "m")[1].outcome == "not testable"
    untested = m_verdicts(comp[:1], [], "m")  # without hmmr: the m shape's success untested, and no two HMMs
    assert [v.summary() for v in untested] == [{"claim": "m_success", "scenario": "m", "outcome": "not testable"}]


def test_a_table_s_verdicts_each_say_their_outcome(small_run):
    """Every claim the small table tests is one verdict, its outcome one of the four, the
    last bold words of its sentence in REPORT.md and an entry of report.json."""
    res, out = small_run
    verdicts = table_verdicts(res)
    assert json.loads((out / "report.json").read_text())["verdicts"] == [v.summary() for v in verdicts]
    report = (out / "REPORT.md").read_text()
    assert len({tuple(v.summary().items()) for v in verdicts}) == len(verdicts) >= 8  # each its own entry
    for v in verdicts:
        assert isinstance(v, Verdict) and v.outcome in OUTCOMES
        said = re.findall(r"\*\*(agrees|differs|does not confirm|not testable)\*\*", sentence(v))
        assert said[-1] == v.outcome and f"- {sentence(v)}\n" in report, (v, said)
        assert v.summary() == {"claim": v.claim, "scenario": v.scenario, "outcome": v.outcome,
                               **({"method": v.method} if v.claim == "switch_point" else {})}
    assert table_verdicts(res) is verdicts  # computed once per result
