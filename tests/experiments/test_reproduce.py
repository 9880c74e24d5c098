"""The paper's claims, checked over several seeds (not one lucky one).

Rates measured with this code (seeds 0-9, see the closing notes of issue 2):
- V, unbiased start: hmmr decides (>= 90 % of the activation mass on one type) within one
  step on every seed; calinon needs 0-15 steps (median 5.5).
- V, clearly biased starts (x = 1.5 / 2.5): calinon gives its side's type on 10/10 seeds,
  bcf on 9/10 (left) and 8/10 (right).
- S: gmm changes type after the crossing in 27 of 30 (seed, start) runs; calinon and bcf in 0/30.
The bounds below leave room for the noise of 8 seeds while still failing if a method lost
the behaviour (e.g. gmm switching in under half the runs, or calinon/bcf in a fifth).
"""

import numpy as np
import pytest

from hmmr_bullet import Scenario
from hmmr_bullet.experiments.reproduce import evaluate, fit_scenario, mean_demo_speed, scenario_rollout

SEEDS = range(8)


def _rows(sc, methods):
    rows = []
    for seed in SEEDS:
        demos, model = fit_scenario(sc, seed)
        speed = mean_demo_speed(sc)
        for method in methods:
            for r in evaluate(sc, model, scenario_rollout(sc, model, method), speed):
                rows.append({**r, "seed": seed})
    return rows


@pytest.fixture(scope="module")
def v_rows(scenario_dir):
    return _rows(Scenario.load(scenario_dir / "v_shape.toml"), ("calinon", "hmmr", "bcf"))


@pytest.fixture(scope="module")
def s_rows(scenario_dir):
    return _rows(Scenario.load(scenario_dir / "s_shape.toml"), ("gmm", "calinon", "bcf"))


def _pick(rows, **kw):
    return [r for r in rows if all(r[k] == v for k, v in kw.items())]


def test_v_unbiased_hmmr_commits_within_two_steps_calinon_takes_longer(v_rows):
    hmmr = [r["decision_time"] for r in _pick(v_rows, start="unbiased", method="hmmr")]
    cal = [r["decision_time"] for r in _pick(v_rows, start="unbiased", method="calinon")]
    assert len(hmmr) == len(cal) == len(SEEDS)
    assert all(d is not None and d <= 2 for d in hmmr), hmmr
    slower = sum(c is None or c > h for c, h in zip(cal, hmmr))
    assert slower >= 6, (cal, hmmr)
    assert np.median([c if c is not None else 10**6 for c in cal]) > 2, cal


@pytest.mark.parametrize("method", ["calinon", "bcf"])
def test_v_clearly_biased_starts_give_their_side(v_rows, scenario_dir, method):
    sc = Scenario.load(scenario_dir / "v_shape.toml")
    clear = [s for s in sc.starts if s.biased and "clear" in s.name]
    assert {s.expect for s in clear} == {"left", "right"}
    for s in clear:
        rows = _pick(v_rows, start=s.name, method=method)
        right = sum(r["followed"] == s.expect for r in rows)
        assert right >= 6, (s.name, [r["followed"] for r in rows])


def test_s_gmm_switches_after_the_crossing_calinon_and_bcf_rarely(s_rows):
    rate = {m: np.mean([r["switched"] for r in _pick(s_rows, method=m)]) for m in ("gmm", "calinon", "bcf")}
    assert rate["gmm"] >= 0.6, rate
    assert rate["calinon"] <= 0.2 and rate["bcf"] <= 0.2, rate
