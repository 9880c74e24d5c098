"""State activation rules ``h_t`` -- the only thing the reproduction methods differ in.

Every rule works on a batch in log space: ``log_n`` is ``(N, K)``, the log density of each
of N current positions under each state's position block; ``h`` and ``log_h`` are
``(N, K)``, the previous step's normalised GMR weights and their exact logarithms (``h``
may underflow to 0 where ``log_h`` is merely very negative). A rule returns *unnormalised*
log weights; the rollout normalises them with log-sum-exp and falls back to ``gmm`` weights
where a whole row is ``-inf`` (docs/algorithm.md section 3).

A rule that estimates the state with the HMM forward variable but regresses with other
weights (``hmmr``, ``hmmr_fwdstar``) sets ``forward_belief = True``: the rollout then also
propagates the forward variable alpha, exactly as ``calinon`` does, and passes it to
:meth:`ActivationRule.first` / :meth:`ActivationRule.step` as a :class:`Forward`.

A new method is a subclass with a ``step`` (and ``first`` if it starts differently),
registered with :func:`register`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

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


@dataclass(frozen=True)
class Forward:
    """The HMM forward variable at this step and the last, normalised, ``(N, K)`` each:
    ``alpha_1 ~ pi N(x_1)``, ``alpha_t ~ (alpha_{t-1} A) N(x_t)``. ``log_alpha_prev`` is None
    at the first step."""

    alpha: np.ndarray
    log_alpha: np.ndarray
    log_alpha_prev: np.ndarray | None


def one_hot(log_p: np.ndarray) -> np.ndarray:
    """Log weights that put all the mass on each row's most probable state: 0 there, -inf
    elsewhere, ``(N, K)``."""
    out = np.full(log_p.shape, -np.inf)
    out[np.arange(len(log_p)), log_p.argmax(axis=1)] = 0.0
    return out


class ActivationRule:
    """Base rule: HMM start ``pi_i N_i(x_1)``; subclasses define :meth:`step`.

    Parameters
    ----------
    log_weights : ndarray, shape (K,)
        Log occupancy weights (the ``gmm`` weights, also the fallback).
    startprob : ndarray, shape (K,)
    transmat : ndarray, shape (K, K)
    **options
        Rule options (``bcf_gamma``, ``bcf_threshold``); rules ignore the ones they do not use.
    """

    name = "base"
    #: the rollout propagates the forward variable for this rule and passes it as ``belief``
    forward_belief = False

    def __init__(self, log_weights: np.ndarray, startprob: np.ndarray, transmat: np.ndarray, **options):
        self.log_weights = log_weights
        self.log_startprob = _log(startprob)
        self.transmat = transmat
        self.log_transmat = _log(transmat)

    def first(self, log_n: np.ndarray, belief: Forward | None = None) -> np.ndarray:
        """Unnormalised log weights at the first step, ``(N, K)``."""
        return self.log_startprob + log_n

    def step(self, h: np.ndarray, log_h: np.ndarray, log_n: np.ndarray,
             belief: Forward | None = None) -> np.ndarray:  # pragma: no cover
        """Unnormalised log weights at a later step from the previous weights, ``(N, K)``."""
        raise NotImplementedError


class GMM(ActivationRule):
    """GMM-GMR: ``h_i ~ w_i N_i(x_t)``, occupancy weights, no transitions."""

    name = "gmm"

    def first(self, log_n, belief=None):
        return self.log_weights + log_n

    def step(self, h, log_h, log_n, belief=None):
        return self.log_weights + log_n


class Calinon(ActivationRule):
    """Calinon et al. 2010, the HMM forward variable: ``h_i ~ (sum_j h_j a_ji) N_i(x_t)``."""

    name = "calinon"

    def step(self, h, log_h, log_n, belief=None):
        return _predict(h, self.transmat) + log_n


class HMMR(ActivationRule):
    """The paper's HMMR as we read it: GMR from the single most probable state,
    ``h = onehot(argmax_i alpha_t,i)``, with alpha the forward variable (``calinon``'s).

    The prose of the paper ("uses only the most probable state as a guide", and a sudden
    change of velocity when the most probable state changes) fits this reading; the printed
    Eq. 3 is ``hmmr_eq3`` (docs/algorithm.md section 3).
    """

    name = "hmmr"
    forward_belief = True

    def first(self, log_n, belief=None):
        return one_hot(belief.log_alpha)

    def step(self, h, log_h, log_n, belief=None):
        return one_hot(belief.log_alpha)


class HMMRFwdStar(ActivationRule):
    """The reading closest to the printed Eq. 3, with the state estimated by the forward
    variable: ``j* = argmax_j alpha_{t-1,j}``; ``h_i ~ a_{j* i} N_i(x_t)``."""

    name = "hmmr_fwdstar"
    forward_belief = True

    def step(self, h, log_h, log_n, belief=None):
        return self.log_transmat[belief.log_alpha_prev.argmax(axis=1)] + log_n


class HMMREq3(ActivationRule):
    """The paper's Eq. 3, literal: ``j* = argmax_j h_j`` of its own previous weights;
    ``h_i ~ a_{j* i} N_i(x_t)`` (the factor ``max_j h_j`` is common to every state and cancels).
    It leaves a state only when the next state's density beats ``a_jj / a_j,j+1``, so it
    stalls near state centres."""

    name = "hmmr_eq3"

    def step(self, h, log_h, log_n, belief=None):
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

    def step(self, h, log_h, log_n, belief=None):
        # exact logs here (not h): a state reachable only from near-zero states stays finite
        best = np.maximum.reduceat(log_h[:, self._src] + self._log_a, self._first, axis=1)
        if not self._dense:  # states that no state leads to
            full = np.full(log_n.shape, -np.inf)
            full[:, self._targets] = best
            best = full
        return best + log_n


def branches(transmat: np.ndarray, threshold: float) -> np.ndarray:
    """``(K, K)`` bool: ``[j, i]`` is True if i is j, an ancestor or a descendant of j
    in the graph of transitions with ``a_ji > threshold`` (read-only; cached by value)."""
    transmat = np.ascontiguousarray(transmat, dtype=float)
    return _branches(transmat.tobytes(), len(transmat), float(threshold))


@lru_cache(maxsize=64)
def _branches(key: bytes, K: int, threshold: float) -> np.ndarray:
    # every bcf rollout builds its rule: the closure cost ~50 us, 0.4 us a step of a lone
    # 120-step start, against a ~1 us lookup by the matrix's bytes
    transmat = np.frombuffer(key).reshape(K, K)
    reach = (transmat > threshold) | np.eye(K, dtype=bool)
    while True:  # transitive closure by repeated squaring: at most log2(K) rounds
        nxt = (reach.astype(np.int64) @ reach.astype(np.int64)) > 0
        if np.array_equal(nxt, reach):
            break
        reach = nxt
    out = reach | reach.T
    out.setflags(write=False)  # shared between rules
    return out


class BCF(Calinon):
    """Branch-committed forward (ours): the ``calinon`` recursion, but every state outside
    the branch of ``j* = argmax_j h_j`` is down-weighted by ``gamma`` each step."""

    name = "bcf"

    def __init__(self, log_weights, startprob, transmat, *, bcf_gamma: float = 0.5,
                 bcf_threshold: float = 0.01, **options):
        super().__init__(log_weights, startprob, transmat)
        self.log_penalty = np.where(branches(transmat, bcf_threshold), 0.0, np.log(bcf_gamma))

    def step(self, h, log_h, log_n, belief=None):
        return super().step(h, log_h, log_n) + self.log_penalty[log_h.argmax(axis=1)]


#: The method registry: the one place that lists the reproduction methods. Everything else
#: (CLI choices, scenario checks, tables, figure colours) derives from it.
RULES: dict[str, type[ActivationRule]] = {r.name: r for r in (GMM, Calinon, HMMR, HMMRFwdStar, HMMREq3,
                                                                HMMRMaxProduct, BCF)}


def register(rule: type[ActivationRule]) -> type[ActivationRule]:
    """Add ``rule`` to :data:`RULES` under ``rule.name`` (usable as a class decorator)."""
    RULES[rule.name] = rule
    return rule


def methods() -> tuple[str, ...]:
    """The registered method names, in registration order (read at call time, so rules
    registered after import are included)."""
    return tuple(RULES)


METHODS = methods()  # the methods shipped with the package
