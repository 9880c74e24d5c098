"""Activation rules against brute-force sums and maxima over all state paths."""

import itertools

import numpy as np
import pytest

from hmmr_bullet.core.activation import RULES, branches, chain_types
from hmmr_bullet.core.metrics import DECISION_MASS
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


# -- hmmr_delayed: neutral between the types until one holds the decision mass -------------
def _two_chains(seed: int, shared_first: bool = False):
    """A random HMM of two chains of states, 0 -> 1 and 2 -> 3 (with ``shared_first``: a
    state 0 that leads into both, 0 -> 1 -> 2 and 0 -> 3 -> 4), no transitions between them."""
    rng = np.random.default_rng(seed)
    edges = [(0, 1), (1, 2), (0, 3), (3, 4)] if shared_first else [(0, 1), (2, 3)]
    K = 5 if shared_first else 4
    A = np.diag(rng.uniform(0.5, 0.9, K))
    for j, i in edges:
        A[j, i] = rng.uniform(0.05, 0.5)
    A /= A.sum(1, keepdims=True)
    pi = np.eye(K)[0] if shared_first else np.array([0.5, 0.0, 0.5, 0.0])
    shares = (np.array([[0.5, 0.5], [1, 0], [1, 0], [0, 1], [0, 1]]) if shared_first
              else np.array([[1, 0], [1, 0], [0, 1], [0, 1]], dtype=float))
    return pi, A, shares


def _delayed_by_definition(alpha, shares, mass_needed=DECISION_MASS):
    """docs/algorithm.md section 3: one-hot on argmax alpha if a type holds the decision
    mass, else every type in play the same total weight, spread over its states as alpha."""
    mass = alpha @ shares
    if mass.max() >= mass_needed:
        return np.eye(len(alpha))[alpha.argmax()]
    play = mass >= (1 - mass_needed) / shares.shape[1]
    h = alpha * (shares[:, play] / mass[play]).sum(1)
    return h / h.sum()


@pytest.mark.parametrize("shared_first", [False, True])
@pytest.mark.parametrize("seed", range(4))
def test_hmmr_delayed_equals_its_definition_on_the_brute_force_forward_variable(seed, shared_first):
    # the forward variable of the definition sums over every path, the first step's evidence
    # N_i(x_1) / N_i(mu_i): log_n minus the state's log density at its centre
    pi, A, shares = _two_chains(seed, shared_first)
    K, T = len(pi), 5
    rng = np.random.default_rng(300 + seed)
    log_n = rng.normal(size=(T, 1, K)) * 1.5
    log_norm = rng.normal(size=K) * 3.0
    first = log_n.copy()
    first[0] -= log_norm
    for rule in (RULES["hmmr_delayed"](np.zeros(K), pi, A, log_norm=log_norm),  # types from the chains of A
                 RULES["hmmr_delayed"](np.zeros(K), pi, A, state_types=shares, log_norm=log_norm)):
        h = _run(rule, log_n)
        for t in range(T):
            want = _delayed_by_definition(_forward_brute_force(pi, A, first, t), shares)
            np.testing.assert_allclose(h[t][0], want, rtol=1e-10, atol=1e-15)
    # without log_norm every state's constant is the same: alpha is calinon's
    h = _run(RULES["hmmr_delayed"](np.zeros(K), pi, A), log_n)
    np.testing.assert_allclose(h[-1][0], _delayed_by_definition(_forward_brute_force(pi, A, log_n, T - 1), shares),
                               rtol=1e-10, atol=1e-15)


def test_hmmr_delayed_does_not_give_a_start_to_the_narrower_state():
    # the mechanism of issue 22 in one dimension: two types start from state 0 (narrow,
    # centre 0.1) and state 1 (ten times wider, centre -1); x = 0 is 1 sd from each, so it
    # is no evidence either way, yet the density favours the narrow one 10:1, past the
    # decision mass. The delayed rule stays neutral; on densities (no log_norm) it would
    # commit to the narrow one at once, as calinon's forward variable leans to it
    from hmmr_bullet.core.gmr import GMR

    means = np.array([[0.1, 0.0], [-1.0, 0.0]])  # [x, v] per state
    covars = np.array([np.diag([0.1**2, 1.0]), np.diag([1.0, 1.0])])
    gmr = GMR.from_params(means, covars)
    log_n = gmr.log_density(np.zeros((1, 1)))[None]  # (T = 1, N = 1, K)
    np.testing.assert_allclose(log_n[0, 0, 0] - log_n[0, 0, 1], np.log(10.0), rtol=1e-12)
    pi, A = np.array([0.5, 0.5]), np.eye(2)
    delayed = _run(RULES["hmmr_delayed"](np.zeros(2), pi, A, log_norm=gmr.log_norm), log_n)[0][0]
    on_densities = _run(RULES["hmmr_delayed"](np.zeros(2), pi, A), log_n)[0][0]
    calinon = _run(RULES["calinon"](np.zeros(2), pi, A), log_n)[0][0]
    np.testing.assert_allclose(delayed, [0.5, 0.5], rtol=1e-12)
    np.testing.assert_array_equal(on_densities, [1.0, 0.0])
    np.testing.assert_allclose(calinon, [10 / 11, 1 / 11], rtol=1e-12)


def test_hmmr_delayed_is_neutral_then_hmmr():
    # starts between the two chains: equal total weight per type until one holds 0.9, then
    # hmmr's one-hot weights; the sequence is one of the test above, the checks not vacuous
    pi, A, shares = _two_chains(0)
    K = len(pi)
    log_n = np.zeros((8, 1, K))
    log_n[:, 0, 2:] = -np.linspace(0.0, 1.5, 8)[:, None]  # evidence for the first chain, growing
    h = np.array(_run(RULES["hmmr_delayed"](np.zeros(K), pi, A), log_n))[:, 0]
    hmmr = np.array(_run(RULES["hmmr"](np.zeros(K), pi, A), log_n))[:, 0]
    alpha = np.array(_run(RULES["calinon"](np.zeros(K), pi, A), log_n))[:, 0]  # the forward variable
    decided = (alpha @ shares).max(1) >= DECISION_MASS
    assert not decided[0] and decided[-1]
    np.testing.assert_allclose((h @ shares)[~decided], 0.5, rtol=1e-12)
    np.testing.assert_array_equal(h[decided], hmmr[decided])
    assert not np.allclose(h[~decided], hmmr[~decided]) and not np.allclose(h[~decided], alpha[~decided])


def test_a_type_out_of_play_takes_no_weight():
    # three types, one with 2 % of the forward variable (below (1 - 0.9) / 3): the other two
    # share the weights equally, the third gets none
    rule = RULES["hmmr_delayed"](np.zeros(3), np.ones(3) / 3, np.eye(3))
    assert rule.types.shape == (3, 3)  # three chains of one state each
    log_alpha = np.log(np.array([[0.6, 0.38, 0.02]]))
    a = rule.weights(log_alpha)
    np.testing.assert_allclose(np.exp(a - np.logaddexp.reduce(a, axis=1)), [[0.5, 0.5, 0.0]], atol=1e-15)


def test_chain_types_of_separate_shared_start_and_shared_end_chains():
    def A(K, edges):
        out = np.eye(K) * 0.9
        for j, i in edges:
            out[j, i] = 0.1
        return out / out.sum(1, keepdims=True)

    # two chains, no transition between them (a cross term of 1e-160, as EM leaves it)
    V = A(4, [(0, 2), (1, 3)])
    V[0, 1] = 1e-160
    np.testing.assert_array_equal(chain_types(V), [[1, 0], [0, 1], [1, 0], [0, 1]])
    # a shared stroke, then two branches (an m): the stroke is half of each
    m = chain_types(A(5, [(0, 1), (1, 2), (1, 3), (3, 4)]))
    np.testing.assert_array_equal(m, [[0.5, 0.5], [0.5, 0.5], [1, 0], [0, 1], [0, 1]])
    # two halves that meet at a shared end (an S)
    s = chain_types(A(5, [(0, 2), (1, 3), (2, 4), (3, 4)]))
    np.testing.assert_array_equal(s, [[1, 0], [0, 1], [1, 0], [0, 1], [0.5, 0.5]])
    # a cycle inside a chain is one group of it; no transitions at all: a type per state
    np.testing.assert_array_equal(chain_types(A(3, [(0, 1), (1, 0), (1, 2)])), np.ones((3, 1)))
    np.testing.assert_array_equal(chain_types(np.zeros((3, 3))), np.eye(3))
    assert chain_types(V.copy()) is chain_types(V) and not chain_types(V).flags.writeable


def test_hmmr_delayed_types_from_labels_drop_a_type_no_state_holds():
    shares = np.array([[0.7, 0.3, 0.0], [0.0, 1.0, 0.0]])
    rule = RULES["hmmr_delayed"](np.zeros(2), np.ones(2) / 2, np.eye(2), state_types=shares)
    np.testing.assert_array_equal(rule.types, shares[:, :2])


def test_hmmr_delayed_twin_equals_its_numpy_weights():
    # the compiled twin on one block of lanes: decided and undecided lanes, a state at -inf,
    # a type out of play, a shared state; the rollouts of tests/core/test_kernel.py compare
    # whole runs for every method
    from hmmr_bullet.core.activation import HMMRDelayed

    rng = np.random.default_rng(12)
    K, lanes = 6, 9
    shares = np.array([[1, 0, 0], [0.5, 0.5, 0], [0, 1, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1]], dtype=float)
    rule = HMMRDelayed(np.zeros(K), np.ones(K) / K, np.eye(K), state_types=shares)
    alpha = rng.dirichlet(np.ones(K) * 0.6, size=lanes)
    alpha[0] = [0.95, 0.02, 0.01, 0.01, 0.005, 0.005]  # decided
    alpha[1] = [0.0, 0.4, 0.3, 0.29, 0.01, 0.0]  # the third type out of play, exact zeros
    alpha[2] = [0.0, 1.0, 0.0, 0.0, 0.0, 0.0]  # all on the shared state: half of each type
    with np.errstate(divide="ignore"):
        log_alpha = np.log(alpha)
    want = rule.weights(log_alpha)
    a = np.full((K, lanes), np.nan)
    star, m = np.zeros(lanes, dtype=np.int64), np.zeros(lanes)
    scratch = np.zeros((K, lanes))
    for twin in (rule.kernel_first, rule.kernel_step):
        twin(a, scratch, scratch, scratch, np.ascontiguousarray(log_alpha.T), star, star, m, rule.kernel_arrays(),
             lanes)
        np.testing.assert_allclose(a.T, want, rtol=1e-12, atol=0)
    assert (want == 0).sum(1)[0] == 1 and np.isneginf(want[1, 4]) and np.isfinite(want[2, 1])


def test_hmmr_delayed_splits_a_v_that_hmmr_does_not(fitted):
    # v_shape seed 2 (issue 22): the right arm's first state is 15 frames shorter than the
    # left's, so hmmr's t = 0 argmax is the right type from x = 1.5 on; waiting for the
    # positions reached sends x = 1.5 left and x = 2.5 right, and starting from the start's
    # distance, not its density, x = 1.6 too (the rollout passes the states' constants: from
    # the density this draw switched between 1.58 and 1.59, from the distance 1.62 and 1.63)
    from hmmr_bullet.core import metrics
    from hmmr_bullet.experiments.reproduce import scenario_rollout

    sc, _, model = fitted("v_shape", 2)
    starts = np.array([[1.5, 1.0], [1.6, 1.0], [2.5, 1.0]])
    paths = [t.dense() for t in sc.types]
    got = {m: [sc.types[k].name for k in metrics.types_followed(scenario_rollout(sc, model, m, starts=starts,
                                                                                 record_h=False).x, paths)]
           for m in ("hmmr", "hmmr_delayed")}
    assert got == {"hmmr": ["right", "right", "right"], "hmmr_delayed": ["left", "left", "right"]}
