"""The paper's claims, checked over several seeds (not one lucky one).

Rates measured with this code (demonstrations that end at rest, T = 120; seeds 0-9):
- V, unbiased start: hmmr (one-hot on the forward variable) decides (>= 90 % of the GMR
  weights on one type) at step 0 on every seed; calinon needs a median of 5.5 steps.
- V, clearly biased starts (x = 1.5 / 2.5): calinon and bcf give their side's type on most seeds.
- S: gmm changes type after the crossing in 26 of 30 (seed, start) runs; calinon and bcf in 0/30.
- m: success (intended type, no switch, came to rest near the goal) calinon 27/30, hmmr 25/30,
  bcf 24/30; the literal Eq. 3 (hmmr_eq3) 1/30.
The bounds below leave room for the noise of 8 seeds while still failing if a method lost
the behaviour (e.g. gmm switching in under half the runs, or calinon/bcf in a fifth).
"""

import numpy as np
import pytest

from hmmr_bullet import Scenario
from hmmr_bullet.experiments.reproduce import evaluate, scenario_rollout

SEEDS = range(8)


def _rows(fitted, name, methods):
    rows = []
    for seed in SEEDS:
        sc, demos, model = fitted(name, seed)
        for method in methods:
            for r in evaluate(sc, model, scenario_rollout(sc, model, method)):
                rows.append({**r, "seed": seed})
    return rows


@pytest.fixture(scope="module")
def v_rows(fitted):
    return _rows(fitted, "v_shape", ("calinon", "hmmr", "bcf"))


@pytest.fixture(scope="module")
def s_rows(fitted):
    return _rows(fitted, "s_shape", ("gmm", "calinon", "bcf"))


def _pick(rows, **kw):
    return [r for r in rows if all(r[k] == v for k, v in kw.items())]


def test_v_unbiased_hmmr_commits_at_once_calinon_takes_longer(v_rows):
    hmmr = [r["decision_time"] for r in _pick(v_rows, start="unbiased", method="hmmr")]
    cal = [r["decision_time"] for r in _pick(v_rows, start="unbiased", method="calinon")]
    assert len(hmmr) == len(cal) == len(SEEDS)
    assert all(d is not None and d <= 2 for d in hmmr), hmmr
    assert np.median(hmmr) <= 1, hmmr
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


@pytest.fixture(scope="module")
def m_rows(fitted):
    return _rows(fitted, "m_shape", ("calinon", "hmmr", "bcf", "hmmr_eq3"))


def test_m_the_hmm_methods_come_to_rest_on_the_goal_the_literal_eq3_does_not(m_rows):
    rate = {m: np.mean([r["success"] for r in _pick(m_rows, method=m)]) for m in ("calinon", "hmmr", "bcf", "hmmr_eq3")}
    assert rate["calinon"] >= 0.7 and rate["hmmr"] >= 0.7 and rate["bcf"] >= 0.7, rate
    assert rate["hmmr_eq3"] <= 0.3, rate


def test_a_scenario_with_a_long_step_and_low_gains_runs_with_its_own_gains(scenario_dir):
    """tau = 0.1 s with K^P = 10 is stable (tau^2 K^P = 0.1): every rollout of the command,
    the untimed first one that loads the compiled loop included, runs with these gains, not
    the defaults (200 would be tau^2 K^P = 2, refused)."""
    import copy

    from hmmr_bullet.experiments.reproduce import run_reproduce

    data = copy.deepcopy(Scenario.load(scenario_dir / "v_shape.toml").raw)  # the file as parsed (tomli on 3.10)
    data["scenario"]["tau"] = 0.1
    data["reproduction"] = {"gain": "constant", "kp": 10.0}
    sc = Scenario.from_dict(data, source="v_long_step.toml")
    res = run_reproduce(sc, methods=("hmmr",), seed=0)
    assert np.isfinite(res.rollouts["hmmr"].x).all() and res.rollouts["hmmr"].x.shape[1] == sc.n_steps


def test_a_fit_the_file_makes_fail_names_the_file(scenario_dir, monkeypatch):
    """A LASA scenario of 5,000 steps made EM fail ("startprob_ must sum to 1") in a line that
    named neither the file nor what to change in it."""
    from hmmr_bullet.errors import ModelError
    from hmmr_bullet.experiments import reproduce

    class Failing:
        def fit(self, *args, **kwargs):
            raise ModelError("HMM fit failed (startprob_ must sum to 1 (got nan)); try a larger covars_prior")

    monkeypatch.setattr(reproduce, "build_model", lambda sc, seed: Failing())
    with pytest.raises(ModelError, match=r"^v_shape\.toml: HMM fit failed \(startprob_ must sum to 1"):
        reproduce.fit_scenario(Scenario.load(scenario_dir / "v_shape.toml"))
