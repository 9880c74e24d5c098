"""Activation rules against brute-force sums and maxima over all state paths."""

import itertools

import numpy as np
import pytest

from hmmr_bullet.core.activation import RULES, branches
from hmmr_bullet.core.rollout import _RuleState


def _tiny_hmm(seed=0, K=3):
    rng = np.random.default_rng(seed)
    A = rng.dirichlet(np.ones(K), size=K)
    pi = rng.dirichlet(np.ones(K))
    return pi, A


def _run(rule, log_n_seq):
    """The rule's GMR weights along a sequence of emission log densities, as the rollout
    computes them (its per-rule state, forward variable included)."""
    state = _RuleState(rule, np.zeros(log_n_seq.shape[1], dtype=int))
    with np.errstate(divide="ignore"):
        return [state(log_n.copy()).copy() for log_n in log_n_seq]


def _forward_brute_force(pi, A, log_n, t):
    """alpha_t by summing over every state path of length t + 1, normalised."""
    K = len(pi)
    alpha = np.zeros(K)
    for path in itertools.product(range(K), repeat=t + 1):
        p = pi[path[0]] * np.exp(log_n[0, 0, path[0]])
        for s in range(1, t + 1):
            p *= A[path[s - 1], path[s]] * np.exp(log_n[s, 0, path[s]])
        alpha[path[-1]] += p
    return alpha / alpha.sum()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_calinon_equals_brute_force_sum_over_paths(seed):
    K, T = 3, 4
    pi, A = _tiny_hmm(seed, K)
    rng = np.random.default_rng(100 + seed)
    log_n = rng.normal(size=(T, 1, K)) * 3  # emission log densities of one rollout
    h = _run(RULES["calinon"](np.log(np.ones(K) / K), pi, A), log_n)
    for t in range(T):
        np.testing.assert_allclose(h[t][0], _forward_brute_force(pi, A, log_n, t), rtol=1e-10)


def _case(seed: int, K: int = 4, T: int = 4):
    """A random HMM and a random sequence of emission log densities (one rollout)."""
    pi, A = _tiny_hmm(seed, K)
    return pi, A, np.random.default_rng(1000 + seed).normal(size=(T, 1, K)) * 2


@pytest.mark.parametrize("seed", range(6))
def test_hmmr_is_gmr_from_the_most_probable_state_of_the_forward_variable(seed):
    pi, A, log_n = _case(seed)
    K, T = A.shape[0], len(log_n)
    h = _run(RULES["hmmr"](np.log(np.ones(K) / K), pi, A), log_n)
    for t in range(T):
        want = np.eye(K)[_forward_brute_force(pi, A, log_n, t).argmax()]
        np.testing.assert_array_equal(h[t][0], want)


@pytest.mark.parametrize("seed", range(6))
def test_hmmr_fwdstar_follows_the_argmax_of_the_previous_forward_variable(seed):
    pi, A, log_n = _case(seed)
    K, T = A.shape[0], len(log_n)
    h = _run(RULES["hmmr_fwdstar"](np.log(np.ones(K) / K), pi, A), log_n)
    first = pi * np.exp(log_n[0, 0])
    np.testing.assert_allclose(h[0][0], first / first.sum(), rtol=1e-12)
    for t in range(1, T):
        j = _forward_brute_force(pi, A, log_n, t - 1).argmax()
        want = A[j] * np.exp(log_n[t, 0])
        np.testing.assert_allclose(h[t][0], want / want.sum(), rtol=1e-10)


def test_the_readings_differ_on_some_sequence():
    """The readings are not the same function in disguise (so the tests above are not
    vacuous): among a few random HMMs, each pair of readings disagrees on one at least."""
    K, T = 4, 6
    differ = set()
    for seed in range(20):
        pi, A, log_n = _case(seed, K, T)
        runs = {m: np.array(_run(RULES[m](np.log(np.ones(K) / K), pi, A), log_n))
                for m in ("hmmr", "hmmr_fwdstar", "hmmr_eq3", "calinon")}
        differ |= {(a, b) for a in runs for b in runs if a < b and not np.allclose(runs[a], runs[b])}
    assert differ == {(a, b) for a in ("hmmr", "hmmr_fwdstar", "hmmr_eq3", "calinon")
                      for b in ("hmmr", "hmmr_fwdstar", "hmmr_eq3", "calinon") if a < b}


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_maxproduct_equals_brute_force_max_over_paths(seed):
    K, T = 3, 4
    pi, A = _tiny_hmm(seed, K)
    rng = np.random.default_rng(200 + seed)
    log_n = rng.normal(size=(T, 1, K)) * 3
    h = _run(RULES["hmmr_maxproduct"](np.log(np.ones(K) / K), pi, A), log_n)
    for t in range(T):
        delta = np.zeros(K)
        for path in itertools.product(range(K), repeat=t + 1):
            p = pi[path[0]] * np.exp(log_n[0, 0, path[0]])
            for s in range(1, t + 1):
                p *= A[path[s - 1], path[s]] * np.exp(log_n[s, 0, path[s]])
            delta[path[-1]] = max(delta[path[-1]], p)
        np.testing.assert_allclose(h[t][0], delta / delta.sum(), rtol=1e-10)


def test_hmmr_eq3_uses_only_its_own_most_probable_previous_state():
    pi, A = _tiny_hmm(4)
    rule = RULES["hmmr_eq3"](np.log(np.ones(3) / 3), pi, A)
    log_h = np.log(np.array([[0.2, 0.5, 0.3]]))
    log_n = np.array([[-1.0, -2.0, -0.5]])
    want = A[1] * np.exp(log_n[0])
    got = rule.step(np.exp(log_h), log_h, log_n)
    np.testing.assert_allclose(np.exp(got - np.logaddexp.reduce(got, axis=1)), [want / want.sum()], rtol=1e-12)


def test_gmm_ignores_the_past():
    pi, A = _tiny_hmm(5)
    w = np.array([0.5, 0.3, 0.2])
    rule = RULES["gmm"](np.log(w), pi, A)
    log_n = np.array([[-1.0, -2.0, -0.5]])
    h1, h2 = np.array([[1.0, 1e-300, 1e-300]]), np.array([[1e-300, 1e-300, 1.0]])
    a1 = rule.step(h1, np.log(h1), log_n)
    a2 = rule.step(h2, np.log(h2), log_n)
    np.testing.assert_allclose(a1, a2)


def test_branches_of_a_two_armed_chain():
    # 0 -> 1 -> 2 (left arm) and 0 -> 3 -> 4 (right arm)
    A = np.zeros((5, 5))
    for j, i in [(0, 1), (1, 2), (0, 3), (3, 4)]:
        A[j, i] = 0.1
    A += np.eye(5) * 0.9
    A /= A.sum(1, keepdims=True)
    B = branches(A, 0.01)
    assert B[0].all()  # the shared start reaches everything
    assert set(np.flatnonzero(B[1])) == {0, 1, 2}
    assert set(np.flatnonzero(B[4])) == {0, 3, 4}
    # cached by value (every bcf rollout asks), read-only, and keyed on the threshold too
    assert branches(A.copy(), 0.01) is B and not B.flags.writeable
    assert not branches(A, 0.5)[0, 2] and branches(A, 0.5) is not B


def test_bcf_downweights_states_off_the_branch():
    A = np.array([[0.8, 0.1, 0.1], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    pi = np.array([1.0, 0.0, 0.0])
    cal = RULES["calinon"](np.zeros(3), pi, A)
    bcf = RULES["bcf"](np.zeros(3), pi, A, bcf_gamma=0.5)
    log_h = np.log(np.array([[0.05, 0.9, 0.05]]))  # committed to branch {0, 1}
    log_n = np.zeros((1, 3))
    diff = bcf.step(np.exp(log_h), log_h, log_n) - cal.step(np.exp(log_h), log_h, log_n)
    np.testing.assert_allclose(diff, [[0.0, 0.0, np.log(0.5)]])


def test_calinon_prediction_below_double_precision_is_zero_not_nan():
    # state 2 is reachable only from state 1, whose activation is e^-800 (0.0 as a float):
    # documented behaviour: weight 0 (log -inf) this step, the others exact, nothing NaN
    A = np.array([[1.0, 0.0, 0.0], [0.0, 0.5, 0.5], [0.0, 0.0, 1.0]])
    rule = RULES["calinon"](np.zeros(3), np.ones(3) / 3, A)
    log_h = np.array([[0.0, -800.0, -np.inf]])
    with np.errstate(divide="ignore"):  # as inside the rollout loop
        got = rule.step(np.exp(log_h), log_h, np.zeros((1, 3)))
    assert got[0, 0] == 0.0 and np.isneginf(got[0, 1]) and np.isneginf(got[0, 2])
    assert not np.isnan(got).any()
    # while the max-product reading, which works on log_h itself, keeps it exactly
    mp = RULES["hmmr_maxproduct"](np.zeros(3), np.ones(3) / 3, A)
    np.testing.assert_allclose(mp.step(np.exp(log_h), log_h, np.zeros((1, 3))),
                               [[0.0, -800.0 + np.log(0.5), -800.0 + np.log(0.5)]])


def test_maxproduct_over_sparse_transitions_equals_the_dense_max():
    rng = np.random.default_rng(11)
    K = 6
    A = rng.dirichlet(np.ones(K), size=K) * (rng.random((K, K)) < 0.4)
    A[:, 2] = 0.0  # a state nothing leads to
    A[np.arange(K), np.arange(K)] += 0.1
    A /= A.sum(1, keepdims=True)
    rule = RULES["hmmr_maxproduct"](np.zeros(K), np.ones(K) / K, A)
    log_h = np.log(rng.dirichlet(np.ones(K), size=9))
    log_h[0, :3] = -np.inf
    log_n = rng.normal(size=(9, K))
    with np.errstate(divide="ignore"):
        dense = (log_h[:, :, None] + np.log(A)[None]).max(axis=1) + log_n
    np.testing.assert_array_equal(rule.step(np.exp(log_h), log_h, log_n), dense)
