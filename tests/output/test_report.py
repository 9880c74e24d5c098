"""The report's verdicts follow its stated rules, on hand-made rows."""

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
    text = verdict_switch(sweep_summary(sweep, "v", ["hmmr", "calinon"]))
    assert text.count("**agrees**") == 2 and "the paper's order, on 3 of 3." in text
    flipped = [dict(r, switch_at=r["switch_at"] + (0.5 if r["seed"] == 0 and r["method"] == "calinon" else 0.0))
               for r in sweep]
    text = verdict_switch(sweep_summary(flipped, "v", ["hmmr", "calinon"]))
    assert "on 2 of 3: a single run per method, as in the paper, can give either order" in text
    few = [r for r in sweep if r["seed"] < 2]
    assert verdict_switch(sweep_summary(few, "v", ["hmmr", "calinon"])).count("**not testable**") == 2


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
