"""The report's verdicts follow its stated rules, on hand-made rows."""

import numpy as np

from hmmr_bullet.experiments.stats import comparison, sweep_summary
from hmmr_bullet.output.report import verdict_crossing, verdict_switch


def _crossing(run_row, gmm_switches, hmmr_switches):
    """8 seeds x 3 starts; ``*_switches(seed, start)`` says whether that run switched."""
    rows = [run_row(s, st, method=m, switched=f(s, st))
            for s in range(8) for st in range(3) for m, f in (("gmm", gmm_switches), ("hmmr", hmmr_switches))]
    return verdict_crossing(rows, comparison(rows, "sc", ["gmm", "hmmr"]), "sc")


def test_verdicts_follow_the_numbers(run_row):
    assert "**agrees**" in _crossing(run_row, lambda s, st: st > 0, lambda s, st: s == 0 and st == 0)
    assert "**does not confirm**" in _crossing(run_row, lambda s, st: st == 0, lambda s, st: st == 0)
    assert "failure is not reproduced: **differs**" in _crossing(run_row, lambda s, st: False, lambda s, st: st == 1)
    sweep = [{"scenario": "v", "seed": s, "method": m, "switch_at": at, "n_changes": 1}
             for s, (h, c) in enumerate([(1.93, 1.60), (1.95, 1.63), (1.94, 1.62)])
             for m, at in (("hmmr", h), ("calinon", c))]
    hmmr, calinon, order = verdict_switch(sweep_summary(sweep, "v", ["hmmr", "calinon"]))
    assert "**agrees**" in hmmr and "**agrees**" in calinon and "the paper's order, on 3 of 3: the same order" in order
    assert "**not testable**" in order  # 3 seeds: too few for the paired test
    flipped = [dict(r, switch_at=r["switch_at"] + (0.5 if r["seed"] == 0 and r["method"] == "calinon" else 0.0))
               for r in sweep]
    order = verdict_switch(sweep_summary(flipped, "v", ["hmmr", "calinon"]))[2]
    assert "on 2 of 3: a single run per method, as in the paper, can give either order" in order
    few = [r for r in sweep if r["seed"] < 2]
    assert " ".join(verdict_switch(sweep_summary(few, "v", ["hmmr", "calinon"]))).count("**not testable**") == 3
    # a table run without calinon says nothing of calinon's switch point, nor of the order
    alone = verdict_switch(sweep_summary([r for r in sweep if r["method"] == "hmmr"], "v", ["hmmr"]))
    assert len(alone) == 1 and alone[0].startswith("**V switch point, hmmr") and "calinon" not in alone[0]


def _v_sweep(hmmr_at, calinon_at):
    """Sweep rows of seeds 0.. for hmmr and calinon switching at the given points."""
    return [{"scenario": "v", "seed": s, "method": m, "switch_at": at, "n_changes": 1}
            for s, pair in enumerate(zip(hmmr_at, calinon_at)) for m, at in zip(("hmmr", "calinon"), pair)]


def test_switch_verdicts_state_the_spread_over_seeds(scenario_dir):
    from hmmr_bullet import Scenario

    sc = Scenario.load(scenario_dir / "v_shape.toml")
    h = [1.90 + 0.01 * s for s in range(8)]  # IQR 1.9175-1.9525 holds 1.94
    rows = _v_sweep(h, [x - 0.3 for x in h])  # calinon's IQR 1.6175-1.6525 holds 1.62; hmmr right on 8 of 8
    hmmr, calinon, order = verdict_switch(sweep_summary(rows, "v", ["hmmr", "calinon"]), sc)
    q25, q75 = np.percentile(h, [25, 75])
    assert f"median 1.935, IQR {q25:.3f}–{q75:.3f}, range 1.900–1.970 over the 8 of 8 seeds" in hmmr
    assert "on x = 0.5..3.5" in hmmr and "8 of them inside the window 1.5..2.5 the paper swept" in hmmr
    assert hmmr.endswith("inside our IQR: **agrees**.") and calinon.endswith("inside our IQR: **agrees**.")
    assert "hmmr switches right of calinon beyond chance, **agrees**" in order and "on 8 of 8" in order
    # calinon right of hmmr on 6 of 8 seeds, both IQRs away from the paper's values
    rows = _v_sweep([2.6] * 8, [2.7] * 6 + [2.1] * 2)
    hmmr, calinon, order = verdict_switch(sweep_summary(rows, "v", ["hmmr", "calinon"]), sc)
    assert "0 of them inside the window" in hmmr  # every hmmr switch right of 2.5
    assert "lies below our IQR: **differs**" in hmmr and "lies below our IQR: **differs**" in calinon
    assert "calinon switches right of hmmr on 6 of 8, **differs**" in order


def test_the_biased_v_verdict_pairs_the_low_side_by_seed(scenario_dir):
    from hmmr_bullet import Scenario
    from hmmr_bullet.output.report import verdict_biased_v

    sc = Scenario.load(scenario_dir / "v_shape.toml")

    def rows(hmmr_left, calinon_left):
        return [{"scenario": "v_shape", "seed": s, "method": m, "low_correct": k, "low_starts": 41,
                 "high_correct": 41, "high_starts": 41} for s in range(8)
                for m, k in (("hmmr", hmmr_left[s]), ("calinon", calinon_left[s]))]

    text = verdict_biased_v([], sc, rows([41] * 8, [30, 31, 32, 33, 34, 35, 36, 37]))
    assert "from the 41 starts x = 1.5..1.9 of the line, each of 8 seeds" in text
    assert "hmmr gives the left type from 100 %" in text and "larger on 8 of 8 seeds" in text
    assert text.endswith("hmmr goes left more often, **agrees**.")
    text = verdict_biased_v([], sc, rows([30] * 8, [41] * 8))
    assert text.endswith("**differs** (calinon goes left at least as often).")
    text = verdict_biased_v([], sc, rows([41, 30] * 4, [35] * 8))  # larger on half the seeds only
    assert text.endswith("not beyond chance, **does not confirm**.")


def _sim(seed, method, rms, intended="any"):
    return {"scenario": "s", "seed": seed, "method": method, "start": "u" if intended == "any" else "b",
            "intended": intended, "rms_expected_m": rms, "rms_expected_coord_m": rms / 3 ** 0.5,
            "rms_commanded_m": 1e-6, "max_error_m": rms, "ik_failures": 0, "outside_box": 0}


def test_table1_verdict_follows_the_comparable_rule():
    from hmmr_bullet.output.report import verdict_table1

    base = {s: 0.015 + 0.002 * s for s in range(10)}
    same = [_sim(s, "calinon", v) for s, v in base.items()] + \
           [_sim(s, "hmmr", v * (1.02 if s % 2 else 0.99)) for s, v in base.items()]
    text = verdict_table1(same, "s")
    assert "comparable, **agrees**" in text and "median ratio hmmr / calinon 1.0" in text
    worse = [_sim(s, "calinon", v) for s, v in base.items()] + [_sim(s, "hmmr", 1.6 * v) for s, v in base.items()]
    text = verdict_table1(worse, "s")
    assert "**differs**" in text and "median ratio hmmr / calinon 1.60" in text
    # biased starts do not enter Table 1: a huge error from a biased start changes nothing
    biased = same + [_sim(s, "hmmr", 9.0, intended="plus") for s in base]
    assert verdict_table1(biased, "s") == verdict_table1(same, "s")
    # the paper's 0.0137 m is inside the per-coordinate IQR of these numbers, not the Euclidean
    euclid, coord = text.split("The paper's 0.0137 m against calinon's:")[1].split("per-coordinate")
    assert "(contains it)" in coord and "(contains it)" not in euclid


def test_a_small_table_reports_decision_accuracy_with_its_numbers(tmp_path):
    """2 seeds of v_shape: the section, its table and the verdicts come from the run's rows."""
    from hmmr_bullet.experiments.decision import summarise_decision
    from hmmr_bullet.experiments.table import TableConfig, run_table
    from hmmr_bullet.output.report import render_report, render_verdicts

    cfg = TableConfig(scenarios=("v_shape",), methods=("calinon", "hmmr"), seeds=(0, 1), sweep_seeds=2, grid=0,
                      sweep_step=0.05, sim="off")
    res = run_table(cfg, progress=False)
    assert {r["seed"] for r in res.decision} == {0, 1} and len(res.decision) == 4
    text = render_report(res, tmp_path, {})
    section = text.split("#### Decision accuracy (v_shape)\n")[1].split("\n## ")[0]
    assert "from x <= 1.9 `left`, from x >= 2.1 `right`" in section and "(9 + 9 per seed)" in section
    assert "pooled over 2 seeds" in section
    for r in summarise_decision(res.decision, res.sweep, "v_shape", cfg.methods):
        line = next(x for x in section.splitlines() if x.startswith(f"| `{r['method']}` |"))
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert cells[1] == f"{r['accuracy']:.3f} [{r['ci_low']:.3f}–{r['ci_high']:.3f}]"
        low = sum(d["low_correct"] for d in res.decision if d["method"] == r["method"])
        assert cells[2] == f"{low}/18"
        assert cells[4] == ("0" if not r["never_split"] else f"{len(r['never_split'].split())}: {r['never_split']}")
        assert cells[5].startswith(f"{r['switch_median']:.3f} [")
        assert 0.0 <= r["accuracy"] <= 1.0 and "nan" not in line
    verdicts = render_verdicts(res)
    assert any(v.startswith("**V switch point, hmmr (paper 1.94):**") and v.endswith("**not testable**.")
               for v in verdicts)  # 2 seeds: too few to compare
    assert any(v.startswith("**V, left-biased starts (Fig. 10):**") and "each of 2 seeds" in v for v in verdicts)
