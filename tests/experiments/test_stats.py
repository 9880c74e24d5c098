"""The report's statistics on hand-made rows: per-seed aggregation, pairing, Holm."""

import numpy as np
import pytest

from hmmr_bullet.experiments.stats import comparison, holm, two_hmm_comparison


def test_comparison_is_mean_and_std_over_seeds_of_the_mean_over_starts(run_row):
    rows = [run_row(0, "a", m1=1.0), run_row(0, "b", m1=3.0), run_row(1, "a", m1=5.0, success=False),
            run_row(1, "b", m1=7.0, decision_time=None, switched=True)]
    (c,) = comparison(rows, "sc", ["hmmr"])
    assert c["m1_mean"] == pytest.approx(4.0)  # per-seed means 2 and 6
    assert c["m1_std"] == pytest.approx(np.std([2.0, 6.0], ddof=1))
    assert c["success_rate"] == pytest.approx(0.75) and c["switch_rate"] == pytest.approx(0.25)
    assert c["decision_time_mean"] == pytest.approx(3.0)  # the run that never decided is left out
    assert comparison(rows, "sc", ["calinon"]) == []


def test_two_hmms_are_paired_by_seed(run_row):
    # seeds differ a lot (0.5 per seed), the second HMM lowers M1 by 0.1 + 0.01 * seed on every
    # seed; pairing by seed sees it, pairing in row order (shuffled) would not
    rows = [run_row(s, st, hmms=h, m1=1.0 + 0.5 * s + (st == "b") - (h == 2) * (0.1 + 0.01 * s))
            for s in range(8) for st in ("a", "b") for h in (1, 2)]
    np.random.default_rng(0).shuffle(rows)
    (r,) = two_hmm_comparison(rows, "sc", ["hmmr"])
    assert r["n_seeds"] == 8 and r["m1_diff_median"] == pytest.approx(-0.135)
    assert r["p_wilcoxon"] < 0.01 and r["p_holm"] == r["p_wilcoxon"]  # one method: Holm changes nothing
    assert r["success_1"] == r["success_2"] == 1.0


def test_holm_adjusts_and_keeps_order():
    assert holm([0.01, 0.04, None, 0.03]) == pytest.approx([0.03, 0.06, None, 0.06], abs=1e-12)


def test_comparable_needs_no_significant_difference_and_a_ratio_near_one():
    from hmmr_bullet.experiments.stats import comparable

    a = {s: 0.02 + 0.001 * s for s in range(10)}
    # a few percent apart, either way across seeds: comparable
    wobble = {s: a[s] * (1.03 if s % 2 else 0.98) for s in a}
    t = comparable(a, wobble)
    assert t["comparable"] is True and 0.97 < t["ratio"] < 1.04 and t["p"] >= 0.05
    # 10 % larger on every seed: significant, so not comparable although the ratio is near 1
    t = comparable(a, {s: 1.1 * v for s, v in a.items()})
    assert t["comparable"] is False and t["ratio"] == pytest.approx(1.1) and t["p"] < 0.05
    # 1.5x on half the seeds and 1.0x on the rest: not significant, ratio outside the band
    mixed = {s: a[s] * (1.5 if s % 2 else 1.0) for s in a}
    mixed.update({0: a[0] * 0.5, 2: a[2] * 1.5, 4: a[4] * 1.5})
    t = comparable(a, mixed)
    assert t["ratio"] > 1.25 and t["comparable"] is False
    # too few seeds to test
    assert comparable({0: 1.0, 1: 1.0}, {0: 1.0, 1: 1.1})["comparable"] is None


def test_median_iqr():
    from hmmr_bullet.experiments.stats import median_iqr

    assert median_iqr([1.0, 2.0, 3.0, 4.0, 5.0]) == (3.0, 2.0, 4.0)
    assert median_iqr([]) == (None, None, None)
