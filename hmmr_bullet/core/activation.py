"""State activation rules ``h_t`` -- the only thing the reproduction methods differ in.

Each rule is written once, in one class: its numpy reference (:meth:`ActivationRule.first`,
:meth:`ActivationRule.step`) and, beside it, its compiled twin (``kernel_first``,
``kernel_step``), built from the blocks of :mod:`hmmr_bullet.core.blocks`. The compiled loop
(:mod:`hmmr_bullet.core.kernel`) derives its dispatch from the shipped rules (:data:`SHIPPED`)
and calls the twins of a rule registered later by their address, so any registered rule that
defines its twins runs compiled (a twin returns nothing and compiles for the loop's arguments,
:data:`hmmr_bullet.core.kernel.TWIN_ARGS`, or the rollout says so in one line); one whose
``step`` is newer than its ``kernel_step`` (a subclass that changes ``step`` only) runs the
numpy loop.

The numpy methods work on a batch in log space: ``log_n`` is ``(N, K)``, the log density of each
of N current positions under each state's position block; ``h`` and ``log_h`` are ``(N, K)``,
the previous step's normalised GMR weights and their exact logarithms (``h`` may underflow to
0 where ``log_h`` is merely very negative). A rule returns *unnormalised* log weights; the
rollout normalises them with log-sum-exp and falls back to ``gmm`` weights where a whole row is
``-inf`` (docs/algorithm.md section 3).

The compiled twins work on one block of starts, arrays ``(K, lanes)`` of which the first ``w``
lanes are used, with the signature
``(a, ln, h, log_h, log_alpha, star_prev, star, m, R, w)``: they write the unnormalised log
weights into ``a`` from ``ln`` (log densities), ``h``/``log_h`` (the previous weights),
``log_alpha`` (the forward variable) and ``star_prev`` (its previous argmax, per lane), with
``R`` a :class:`~hmmr_bullet.core.blocks.RuleArrays`; ``star`` (int, lanes) and ``m`` (float,
lanes) are scratch. A ``one_hot`` rule writes the state it regresses from into ``star``
instead of weights into ``a``.

A rule that estimates the state with the HMM forward variable but regresses with other
weights (``hmmr``, ``hmmr_fwdstar``, ``hmmr_delayed``) sets ``forward_belief = True``: both loops then also
propagate the forward variable alpha, exactly as ``calinon`` does, and pass it to the rule.

A new method is a subclass with a ``step`` (and ``first`` if it starts differently) and, to run
compiled, a ``kernel_step`` (and ``kernel_first``), registered with :func:`register`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .blocks import RuleArrays, add_rows, argmax, compiled, exp, from_state, log, max_product, prior
from .blocks import predict as predict_block
from .metrics import DECISION_MASS
from .params import PARAMS


def _log(a: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return np.log(a)


def predict(h: np.ndarray, transmat: np.ndarray) -> np.ndarray:
    """``log sum_j h_j a_ji`` for each row of ``h`` (N, K): the HMM forward prediction.

    Rows of ``h`` are normalised (max >= 1/K), so the matmul is the log-sum-exp over j to
    double precision, without an (N, K, K) array, wherever the prediction is representable.
    Where it underflows (every term below ~1e-308 of the row's mass) the state gets weight 0
    this step and recovers through its predecessors: an exact log-sum-exp there could not
    change a double-precision sum. The compiled twin is :func:`hmmr_bullet.core.blocks.predict`.
    """
    # no errstate here: the rollout loop silences divide-by-zero once for the whole loop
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
    """Base rule: HMM start ``pi_i N_i(x_1)``; subclasses define :meth:`step` and its twin.

    Parameters
    ----------
    log_weights : ndarray, shape (K,)
        Log occupancy weights (the ``gmm`` weights, also the fallback).
    startprob : ndarray, shape (K,)
    transmat : ndarray, shape (K, K)
    **options
        Every option of the rollout (:class:`~hmmr_bullet.core.params.RolloutOptions`, by name),
        the model's ``state_types`` and the states' ``log_norm``; a rule takes the ones it uses.
    """

    name = "base"
    #: both loops propagate the forward variable for this rule and pass it to the rule
    forward_belief = False
    #: the compiled twin names one state per lane (``star``); the GMR weights are one-hot on it
    one_hot = False

    def __init__(self, log_weights: np.ndarray, startprob: np.ndarray, transmat: np.ndarray, **options):
        self.log_weights = log_weights
        self.log_startprob = _log(startprob)
        self.transmat = transmat
        self.log_transmat = _log(transmat)

    def first(self, log_n: np.ndarray, belief: Forward | None = None) -> np.ndarray:
        """Unnormalised log weights at the first step, ``(N, K)``."""
        return self.log_startprob + log_n

    @staticmethod
    @compiled
    def kernel_first(a, ln, h, log_h, log_alpha, star_prev, star, m, R, w):
        """The compiled twin of :meth:`first`."""
        prior(a, ln, R.log_pi, w)

    def step(self, h: np.ndarray, log_h: np.ndarray, log_n: np.ndarray,
             belief: Forward | None = None) -> np.ndarray:  # pragma: no cover
        """Unnormalised log weights at a later step from the previous weights, ``(N, K)``."""
        raise NotImplementedError

    def kernel_extra(self) -> np.ndarray:
        """The rule's own ``(K, K)`` matrix for its compiled twin (``R.extra``); zeros here."""
        return np.zeros_like(self.transmat)

    def kernel_types(self) -> np.ndarray:
        """The state-to-type shares ``(K, n_types)`` the compiled twin reads (``R.types``);
        none, ``(K, 0)``, here."""
        return np.zeros((len(self.transmat), 0))

    def kernel_arrays(self) -> RuleArrays:
        """What the compiled twin reads, as contiguous float64 arrays."""
        c = lambda v: np.ascontiguousarray(v, dtype=float)  # noqa: E731 -- one compiled signature
        return RuleArrays(c(self.log_weights), c(self.log_startprob), c(self.transmat), c(self.log_transmat),
                          c(self.kernel_extra()), c(self.kernel_types()), float(DECISION_MASS))


def compiled_twins(rule: type[ActivationRule]) -> bool:
    """True if ``rule`` has compiled twins of its own numpy methods: for ``first`` and for
    ``step``, the class that defines the numpy method also defines its ``kernel_`` twin. A
    subclass that overrides ``step`` but not ``kernel_step`` is not compiled (its twin would
    compute its parent's rule)."""
    def owner(attr):
        return next((c for c in rule.__mro__ if attr in c.__dict__), None)

    return all(owner(py) is not None and owner(py) is owner(f"kernel_{py}") for py in ("first", "step"))


class GMM(ActivationRule):
    """GMM-GMR: ``h_i ~ w_i N_i(x_t)``, occupancy weights, no transitions."""

    name = "gmm"

    def first(self, log_n, belief=None):
        return self.log_weights + log_n

    def step(self, h, log_h, log_n, belief=None):
        return self.log_weights + log_n

    @staticmethod
    @compiled
    def kernel_first(a, ln, h, log_h, log_alpha, star_prev, star, m, R, w):
        prior(a, ln, R.log_w, w)

    kernel_step = kernel_first


class Calinon(ActivationRule):
    """Calinon et al. 2010, the HMM forward variable: ``h_i ~ (sum_j h_j a_ji) N_i(x_t)``."""

    name = "calinon"

    def step(self, h, log_h, log_n, belief=None):
        return predict(h, self.transmat) + log_n

    @staticmethod
    @compiled
    def kernel_step(a, ln, h, log_h, log_alpha, star_prev, star, m, R, w):
        predict_block(a, ln, h, R.transmat, w)


class HMMR(ActivationRule):
    """The paper's HMMR as we read it: GMR from the single most probable state,
    ``h = onehot(argmax_i alpha_t,i)``, with alpha the forward variable (``calinon``'s).

    The prose of the paper ("uses only the most probable state as a guide", and a sudden
    change of velocity when the most probable state changes) fits this reading; the printed
    Eq. 3 is ``hmmr_eq3`` (docs/algorithm.md section 3).
    """

    name = "hmmr"
    forward_belief = True
    one_hot = True

    def first(self, log_n, belief=None):
        return one_hot(belief.log_alpha)

    def step(self, h, log_h, log_n, belief=None):
        return one_hot(belief.log_alpha)

    @staticmethod
    @compiled
    def kernel_first(a, ln, h, log_h, log_alpha, star_prev, star, m, R, w):
        argmax(log_alpha, w, star, m)

    kernel_step = kernel_first


class HMMRFwdStar(ActivationRule):
    """The reading closest to the printed Eq. 3, with the state estimated by the forward
    variable: ``j* = argmax_j alpha_{t-1,j}``; ``h_i ~ a_{j* i} N_i(x_t)``."""

    name = "hmmr_fwdstar"
    forward_belief = True

    def step(self, h, log_h, log_n, belief=None):
        return self.log_transmat[belief.log_alpha_prev.argmax(axis=1)] + log_n

    @staticmethod
    @compiled
    def kernel_step(a, ln, h, log_h, log_alpha, star_prev, star, m, R, w):
        from_state(a, ln, R.log_A, star_prev, w)


class HMMREq3(ActivationRule):
    """The paper's Eq. 3, literal: ``j* = argmax_j h_j`` of its own previous weights;
    ``h_i ~ a_{j* i} N_i(x_t)`` (the factor ``max_j h_j`` is common to every state and cancels).
    It leaves a state only when the next state's density beats ``a_jj / a_j,j+1``, so it
    stalls near state centres."""

    name = "hmmr_eq3"

    def step(self, h, log_h, log_n, belief=None):
        return self.log_transmat[log_h.argmax(axis=1)] + log_n

    @staticmethod
    @compiled
    def kernel_step(a, ln, h, log_h, log_alpha, star_prev, star, m, R, w):
        argmax(log_h, w, star, m)
        from_state(a, ln, R.log_A, star, w)


class HMMRMaxProduct(ActivationRule):
    """The other reading of Eq. 3: ``h_i ~ max_j (h_j a_ji) N_i(x_t)`` (Viterbi-like)."""

    name = "hmmr_maxproduct"

    def __init__(self, log_weights, startprob, transmat, **options):
        super().__init__(log_weights, startprob, transmat)
        # Only transitions with a_ji > 0 can win the max, and fitted HMMs keep few of them, so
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

    @staticmethod
    @compiled
    def kernel_step(a, ln, h, log_h, log_alpha, star_prev, star, m, R, w):
        max_product(a, ln, log_h, R.log_A, m, w)


def branches(transmat: np.ndarray, threshold: float) -> np.ndarray:
    """``(K, K)`` bool: ``[j, i]`` is True if i is j, an ancestor or a descendant of j
    in the graph of transitions with ``a_ji > threshold`` (read-only; cached by value)."""
    transmat = np.ascontiguousarray(transmat, dtype=float)
    return _branches(transmat.tobytes(), len(transmat), float(threshold))


def _reach(transmat: np.ndarray, threshold: float) -> np.ndarray:
    """``(K, K)`` bool: ``[j, i]`` is True if i can follow j (or is j) through transitions more
    likely than ``threshold``."""
    reach = (transmat > threshold) | np.eye(len(transmat), dtype=bool)
    while True:  # transitive closure by repeated squaring: at most log2(K) rounds
        nxt = (reach.astype(np.int64) @ reach.astype(np.int64)) > 0
        if np.array_equal(nxt, reach):
            return reach
        reach = nxt


@lru_cache(maxsize=64)
def _branches(key: bytes, K: int, threshold: float) -> np.ndarray:
    # every bcf rollout builds its rule, and a short rollout would spend much of its time on
    # the closure: a lookup by the matrix's bytes is far cheaper
    transmat = np.frombuffer(key).reshape(K, K)
    reach = _reach(transmat, threshold)
    out = reach | reach.T
    out.setflags(write=False)  # shared between rules
    return out


class BCF(Calinon):
    """Branch-committed forward (ours): the ``calinon`` recursion, but every state outside
    the branch of ``j* = argmax_j h_j`` is down-weighted by ``gamma`` each step."""

    name = "bcf"

    def __init__(self, log_weights, startprob, transmat, *, bcf_gamma: float = PARAMS["bcf_gamma"].default,
                 bcf_threshold: float = PARAMS["bcf_threshold"].default, **options):
        super().__init__(log_weights, startprob, transmat)
        self.log_penalty = np.where(branches(transmat, bcf_threshold), 0.0, np.log(bcf_gamma))

    def step(self, h, log_h, log_n, belief=None):
        return super().step(h, log_h, log_n) + self.log_penalty[log_h.argmax(axis=1)]

    def kernel_extra(self) -> np.ndarray:
        """The log penalty of each state ``i`` given ``j*``, ``[j*, i]``."""
        return self.log_penalty

    @staticmethod
    @compiled
    def kernel_step(a, ln, h, log_h, log_alpha, star_prev, star, m, R, w):
        predict_block(a, ln, h, R.transmat, w)
        argmax(log_h, w, star, m)
        add_rows(a, R.extra, star, w)


#: Transitions more likely than this link two states into a chain (:func:`chain_types`): a
#: type's own chain moves on with about one over a state's duration in frames, while EM drives
#: the transitions between types to zero (docs/algorithm.md section 3).
CHAIN_THRESHOLD = 1e-6


def chain_types(transmat: np.ndarray, threshold: float = CHAIN_THRESHOLD) -> np.ndarray:
    """Each state's share per type, read from the transitions alone (no labels), ``(K, n)``.

    In the graph of the transitions ``a_ji > threshold`` (``j != i``), a type is a chain from
    a start to an end: a pair of a source (a group of states nothing else leads to) and a
    sink (one that leads nowhere else) that it reaches. A state belongs to every chain that
    passes through it, in equal shares: a stretch the types share (the stroke before the
    hump of an m, the end an S's two halves meet at) is shared. Types are numbered by their
    source, then their sink (each group named by its lowest state).

    Parameters
    ----------
    transmat : ndarray, shape (K, K)
    threshold : float

    Returns
    -------
    ndarray, shape (K, n)
        Rows sum to 1 (read-only; cached by value).
    """
    transmat = np.ascontiguousarray(transmat, dtype=float)
    return _chain_types(transmat.tobytes(), len(transmat), float(threshold))


@lru_cache(maxsize=64)
def _chain_types(key: bytes, K: int, threshold: float) -> np.ndarray:
    transmat = np.frombuffer(key).reshape(K, K)
    reach = _reach(transmat, threshold)
    group = (reach & reach.T).argmax(axis=1)  # the lowest state of each one's cycle (itself, if none)
    source = ~(reach & ~reach.T).any(axis=0)  # nothing outside its group leads to it
    sink = ~(reach & ~reach.T).any(axis=1)  # it leads to nothing outside its group
    pairs = [(s, e) for s in np.unique(group[source]) for e in np.unique(group[sink]) if reach[s, e]]
    member = np.array([reach[s] & reach[:, e] for s, e in pairs], dtype=float).T  # (K, n)
    out = member / member.sum(axis=1, keepdims=True)  # every state lies on some chain
    out.setflags(write=False)  # shared between rules
    return out


@compiled
def _delayed(a, log_alpha, star, m, S, dm, w):
    """The weights of :class:`HMMRDelayed` into ``a`` (K, lanes) from the forward variable,
    ``S`` (K, n) the state-to-type shares and ``dm`` the decision mass. ``star`` and ``m``
    are scratch: ``star`` holds the argmax of ``log_alpha``, turned into ``-1 - argmax`` in a
    lane where a type holds ``dm``, and ``m`` one type's mass at a time (a twin gets no other
    scratch, and allocates none)."""
    K, n = S.shape
    floor = (1.0 - dm) / n  # a type below it is out of play
    argmax(log_alpha, w, star, m)
    for i in range(K):
        for b in range(w):
            a[i, b] = 0.0
    for t in range(n):  # a[i] = sum_t S[i, t] / mass_t over the types in play
        for b in range(w):
            m[b] = 0.0
        for j in range(K):
            s = S[j, t]
            if s != 0.0:
                for b in range(w):
                    m[b] += s * exp(log_alpha[j, b])
        for b in range(w):
            star[b] = -1 - star[b] if (m[b] >= dm) & (star[b] >= 0) else star[b]
            m[b] = 1.0 / m[b] if (m[b] >= floor) & (m[b] > 0.0) else 0.0
        for i in range(K):
            s = S[i, t]
            if s != 0.0:
                for b in range(w):
                    a[i, b] += s * m[b]
    for i in range(K):
        for b in range(w):
            neutral = log_alpha[i, b] + log(a[i, b]) if a[i, b] > 0.0 else -math.inf
            a[i, b] = neutral if star[b] >= 0 else (0.0 if i == -1 - star[b] else -math.inf)


class HMMRDelayed(ActivationRule):
    """Delayed commitment (ours, beyond the paper): the forward variable alpha as in
    ``calinon``, but started from ``pi_i N_i(x_1) / N_i(mu_i) = pi_i exp(-d_i(x_1)^2 / 2)``,
    the start's Mahalanobis term without the density's normalising constant, so that a
    state does not gain the start for being narrow (a short first state would claim the
    shared start of a V for its type, whichever side the start is on); while no type holds
    :data:`~hmmr_bullet.core.metrics.DECISION_MASS` of it,
    the GMR weights give every type in play the same total weight, spread over its states
    as alpha is, ``h_i ~ alpha_i sum_t s_it / m_t`` (``s_it`` state i's share of type t,
    ``m_t = sum_j alpha_j s_jt`` the type's mass), so the motion stays neutral between the
    types; wherever one type holds it, it is ``hmmr``: one-hot on ``argmax_i alpha_i``. With
    no transitions between types (what EM learns) a type's mass keeps growing once the motion
    follows it, so the rule needs no memory of having decided. A type whose mass is below ``(1 - DECISION_MASS) / n_types`` is
    out of play (with two types, none is before the decision). docs/algorithm.md section 3.

    Parameters
    ----------
    log_weights, startprob, transmat
        As for :class:`ActivationRule`.
    state_types : ndarray, shape (K, n_types), optional
        Each state's share per type (the model's ``state_types_``, from labels). Without
        it, the types are the chains of the transitions (:func:`chain_types`).
    log_norm : ndarray, shape (K,), optional
        ``log N_i(mu_i)``, each state's log density at its centre
        (:attr:`~hmmr_bullet.core.gmr.GMR.log_norm`); without it every state's is taken
        equal, and alpha is ``calinon``'s.

    Notes
    -----
    The constant ``1 / N_i(mu_i)`` is folded into the start probabilities the loops start
    alpha from (``log_startprob``), so both run the recursion unchanged; scaled to at most 1
    (the widest state's), which alpha's normalisation cancels. Only the start: weighing every
    step so raised v_shape's decision accuracy further, but sent starts 3 cm beside a narrow
    arm of a precise recording to the other type (docs/algorithm.md section 3).
    """

    name = "hmmr_delayed"
    forward_belief = True

    def __init__(self, log_weights, startprob, transmat, *, state_types: np.ndarray | None = None,
                 log_norm: np.ndarray | None = None, **options):
        super().__init__(log_weights, startprob, transmat)
        if log_norm is not None:
            log_c = np.min(log_norm) - np.asarray(log_norm, dtype=float)  # <= 0, one scale per state
            self.log_startprob = self.log_startprob + log_c
        if state_types is None:
            shares = chain_types(transmat)
        else:
            shares = np.asarray(state_types, dtype=float)
            shares = shares[:, shares.sum(axis=0) > 0]  # a type no state holds plays no part
        self.types = np.ascontiguousarray(shares / shares.sum(axis=1, keepdims=True))
        self.floor = (1.0 - DECISION_MASS) / self.types.shape[1]

    def weights(self, log_alpha: np.ndarray) -> np.ndarray:
        """Unnormalised log weights ``(N, K)`` from the forward variable's logs ``(N, K)``."""
        mass = np.exp(log_alpha) @ self.types  # (N, n_types)
        decided = (mass >= DECISION_MASS).any(axis=1)
        play = (mass >= self.floor) & (mass > 0.0)
        f = np.divide(1.0, mass, out=np.zeros_like(mass), where=play) @ self.types.T  # (N, K)
        out = np.where(f > 0.0, log_alpha + np.log(np.where(f > 0.0, f, 1.0)), -np.inf)
        out[decided] = one_hot(log_alpha[decided])
        return out

    def first(self, log_n, belief=None):
        return self.weights(belief.log_alpha)

    def step(self, h, log_h, log_n, belief=None):
        return self.weights(belief.log_alpha)

    def kernel_types(self) -> np.ndarray:
        """The state-to-type shares ``(K, n_types)``."""
        return self.types

    @staticmethod
    @compiled
    def kernel_first(a, ln, h, log_h, log_alpha, star_prev, star, m, R, w):
        _delayed(a, log_alpha, star, m, R.types, R.decision_mass, w)

    kernel_step = kernel_first


#: The method registry: the one place that lists the reproduction methods. Everything else
#: (CLI choices, scenario checks, tables, the figures' methods) derives from it.
RULES: dict[str, type[ActivationRule]] = {r.name: r for r in (GMM, Calinon, HMMR, HMMRFwdStar, HMMREq3,
                                                                HMMRMaxProduct, BCF, HMMRDelayed)}

#: The rules shipped with the package, whose twins the compiled loop is built with
#: (:mod:`hmmr_bullet.core.kernel`); a rule registered later runs its twins by address.
SHIPPED: tuple[type[ActivationRule], ...] = tuple(RULES.values())


def register(rule: type[ActivationRule]) -> type[ActivationRule]:
    """Add ``rule`` to :data:`RULES` under ``rule.name`` (usable as a class decorator)."""
    RULES[rule.name] = rule
    return rule


def methods() -> tuple[str, ...]:
    """The registered method names, in registration order (read at call time, so rules
    registered after import are included)."""
    return tuple(RULES)


METHODS = tuple(r.name for r in SHIPPED)  # the methods shipped with the package (all: methods())
