"""State activation rules ``h_t`` -- the only thing the reproduction methods differ in.

Every rule works on a batch in log space: ``log_n`` is ``(N, K)``, the log density of each
of N current positions under each state's position block; ``h`` and ``log_h`` are
``(N, K)``, the previous step's normalised activations and their exact logarithms (``h``
may underflow to 0 where ``log_h`` is merely very negative). A rule returns *unnormalised*
log weights; the rollout normalises them with log-sum-exp and falls back to ``gmm`` weights
where a whole row is ``-inf`` (docs/algorithm.md section 3).

A new method is a subclass with a ``step`` (and ``first`` if it starts differently),
registered in :data:`RULES` (:func:`register`).
"""

from __future__ import annotations

import numpy as np


def _log(a: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return np.log(a)


def _predict(h: np.ndarray, transmat: np.ndarray) -> np.ndarray:
    """``log sum_j h_j a_ji`` for each row: the HMM forward prediction.

    Rows of ``h`` are normalised (max >= 1/K), so the matmul is the log-sum-exp over j to
    double precision, without an (N, K, K) array, wherever the prediction is representable.
    Where it underflows (every term below ~1e-308 of the row's mass) the state gets weight 0
    this step and recovers through its predecessors; an exact (N, K, K) log-sum-exp there
    made ``calinon`` 2-3x slower for contributions that cannot change a double-precision sum.
    """
    # no errstate here (it costs more than the log): the rollout loop silences divide-by-zero
    return np.log(h @ transmat)


class ActivationRule:
    """Base rule: HMM start ``pi_i N_i(x_1)``; subclasses define :meth:`step`."""

    name = "base"

    def __init__(self, log_weights: np.ndarray, startprob: np.ndarray, transmat: np.ndarray, **options):
        self.log_weights = log_weights
        self.log_startprob = _log(startprob)
        self.transmat = transmat
        self.log_transmat = _log(transmat)

    def first(self, log_n: np.ndarray) -> np.ndarray:
        return self.log_startprob + log_n

    def step(self, h: np.ndarray, log_h: np.ndarray, log_n: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError


class GMM(ActivationRule):
    """GMM-GMR: ``h_i ~ w_i N_i(x_t)``, occupancy weights, no transitions."""

    name = "gmm"

    def first(self, log_n):
        return self.log_weights + log_n

    def step(self, h, log_h, log_n):
        return self.log_weights + log_n


class Calinon(ActivationRule):
    """Calinon et al. 2010, the HMM forward variable: ``h_i ~ (sum_j h_j a_ji) N_i(x_t)``."""

    name = "calinon"

    def step(self, h, log_h, log_n):
        return _predict(h, self.transmat) + log_n


class HMMR(ActivationRule):
    """The paper's Eq. 3, literal: ``j* = argmax_j h_j``; ``h_i ~ a_{j* i} N_i(x_t)``.

    (The factor ``max_j h_j`` in Eq. 3 is common to every state and cancels.)
    """

    name = "hmmr"

    def step(self, h, log_h, log_n):
        return self.log_transmat[log_h.argmax(axis=1)] + log_n


class HMMRMaxProduct(ActivationRule):
    """The other reading of Eq. 3: ``h_i ~ max_j (h_j a_ji) N_i(x_t)`` (Viterbi-like)."""

    name = "hmmr_maxproduct"

    def __init__(self, log_weights, startprob, transmat, **options):
        super().__init__(log_weights, startprob, transmat)
        # Only transitions with a_ji > 0 can win the max; fitted HMMs keep ~1/4 of them, so
        # the max runs over that list (grouped by target state) instead of an (N, K, K) array.
        dst, src = np.nonzero(transmat.T)  # sorted by target i
        self._src = src
        self._log_a = self.log_transmat[src, dst]
        self._targets, self._first = np.unique(dst, return_index=True)
        self._dense = self._targets.size == len(transmat)

    def step(self, h, log_h, log_n):
        # exact logs here (not h): a state reachable only from near-zero states stays finite
        best = np.maximum.reduceat(log_h[:, self._src] + self._log_a, self._first, axis=1)
        if not self._dense:  # states that no state leads to
            full = np.full(log_n.shape, -np.inf)
            full[:, self._targets] = best
            best = full
        return best + log_n


def branches(transmat: np.ndarray, threshold: float) -> np.ndarray:
    """``(K, K)`` bool: ``[j, i]`` is True if i is j, an ancestor or a descendant of j
    in the graph of transitions with ``a_ji > threshold``."""
    K = len(transmat)
    reach = (transmat > threshold) | np.eye(K, dtype=bool)
    while True:  # transitive closure by repeated squaring: at most log2(K) rounds
        nxt = (reach.astype(np.int64) @ reach.astype(np.int64)) > 0
        if np.array_equal(nxt, reach):
            break
        reach = nxt
    return reach | reach.T


class BCF(Calinon):
    """Branch-committed forward (ours): the ``calinon`` recursion, but every state outside
    the branch of ``j* = argmax_j h_j`` is down-weighted by ``gamma`` each step."""

    name = "bcf"

    def __init__(self, log_weights, startprob, transmat, *, bcf_gamma: float = 0.5,
                 bcf_threshold: float = 0.01, **options):
        super().__init__(log_weights, startprob, transmat)
        self.log_penalty = np.where(branches(transmat, bcf_threshold), 0.0, np.log(bcf_gamma))

    def step(self, h, log_h, log_n):
        return super().step(h, log_h, log_n) + self.log_penalty[log_h.argmax(axis=1)]


#: The method registry: the one place that lists the reproduction methods. Everything else
#: (CLI choices, scenario checks, tables, figure colours) derives from it.
RULES: dict[str, type[ActivationRule]] = {r.name: r for r in (GMM, Calinon, HMMR, HMMRMaxProduct, BCF)}


def register(rule: type[ActivationRule]) -> type[ActivationRule]:
    """Add ``rule`` to :data:`RULES` under ``rule.name`` (usable as a class decorator)."""
    RULES[rule.name] = rule
    return rule


def methods() -> tuple[str, ...]:
    """The registered method names, in registration order (read at call time, so rules
    registered after import are included)."""
    return tuple(RULES)


METHODS = methods()  # the methods shipped with the package
