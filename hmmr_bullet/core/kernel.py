"""The shared rollout loop and DTW, compiled with numba (docs/algorithm.md section 4).

:func:`integrate` computes what :func:`hmmr_bullet.core.rollout._integrate` computes --
the numpy loop stays the reference the tests compare against, and the fallback for a rule
registered by a user (:func:`supports`) and for the two-HMM variant -- one start at a
time, with every per-step quantity in a few registers instead of (N, K) temporaries:
a step of S (K = 12, D = 3) is ~1,000 floating-point operations, where numpy spends
~25 us in call overhead.

Each shipped rule is one small compiled function returning its unnormalised log weights
(``_gmm`` ... ``_bcf``; hmmr is the one-hot of the forward variable), chosen by an integer
code in the one loop (``_run``), which also carries the forward variable for the rules
with ``forward_belief`` and normalises with log-sum-exp, falling back to the ``gmm``
weights, as ``_RuleState`` does. The arithmetic
is the reference's, in the same order where that is cheap, but BLAS sums products in its
own order, so the two agree to rounding (the tests ask 1e-9 relative), not bit for bit.

``cache=True``: the machine code is written next to this file (or under
``NUMBA_CACHE_DIR``) at the first call after an install -- the Makefile triggers it with
``python -m hmmr_bullet.core.kernel`` -- and later processes load it.
"""

from __future__ import annotations

import math
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from numba import njit

from .activation import BCF, GMM, HMMR, Calinon, HMMREq3, HMMRFwdStar, HMMRMaxProduct

#: The shipped rule classes and their codes in the compiled loop. Exact classes: a subclass
#: may change ``step``, so it runs in numpy.
RULE_CODES: dict[type, int] = {GMM: 0, Calinon: 1, HMMR: 2, HMMRFwdStar: 3, HMMREq3: 4, HMMRMaxProduct: 5,
                               BCF: 6}
_GMM, _CALINON, _HMMR, _FWDSTAR, _EQ3, _MAXPRODUCT, _BCF = range(7)

# IEEE semantics as numpy's: x / 0 is inf, not an exception; no fast-math (no reassociation)
_JIT = dict(cache=True, nogil=True, error_model="numpy")


def supports(rule, acc=None) -> bool:
    """True if the compiled loop implements ``rule`` (an instance of a shipped rule class)
    without an acceleration model; otherwise the rollout runs the numpy loop."""
    return acc is None and type(rule) in RULE_CODES


# ---------------------------------------------------------------------------------------
# the rules: unnormalised log weights ``a`` (K,) of one start
# ---------------------------------------------------------------------------------------

@njit(inline="always", **_JIT)
def _argmax(v):
    """``np.argmax``: the first maximum (a NaN counts as the maximum, as in numpy)."""
    best, vb = 0, v[0]
    if vb != vb:
        return 0
    for i in range(1, v.shape[0]):
        if v[i] != v[i]:
            return i
        if v[i] > vb:
            best, vb = i, v[i]
    return best


@njit(inline="always", **_JIT)
def _gmm(a, ln, log_w):
    for i in range(a.shape[0]):
        a[i] = log_w[i] + ln[i]


@njit(inline="always", **_JIT)
def _calinon(a, ln, h, transmat):
    K = a.shape[0]
    a[:] = 0.0
    for j in range(K):  # rows of A: the loop over i is contiguous (vectorised); same sum order
        if h[j] != 0.0:
            for i in range(K):
                a[i] += h[j] * transmat[j, i]
    for i in range(K):
        s = a[i]
        # log(0) = -inf: the state recovers through its predecessors (activation._predict)
        a[i] = (math.log(s) if s > 0.0 else (-math.inf if s == 0.0 else math.nan)) + ln[i]


@njit(inline="always", **_JIT)
def _from_state(a, ln, log_A, j):
    """``log a_{j i} + log N_i``: the transitions out of one state (hmmr_fwdstar, hmmr_eq3)."""
    for i in range(a.shape[0]):
        a[i] = log_A[j, i] + ln[i]


@njit(inline="always", **_JIT)
def _maxproduct(a, ln, log_h, log_A):
    K = a.shape[0]
    for i in range(K):
        m = -math.inf
        for j in range(K):
            v = log_h[j] + log_A[j, i]
            if v > m:
                m = v
        a[i] = m + ln[i]


@njit(inline="always", **_JIT)
def _bcf(a, ln, h, log_h, transmat, log_penalty):
    _calinon(a, ln, h, transmat)
    j = _argmax(log_h)
    for i in range(a.shape[0]):
        a[i] += log_penalty[j, i]


@njit(inline="always", **_JIT)
def _normalise(a, ln, log_w, h, log_h):
    """``h``, ``log h`` from unnormalised log weights ``a`` by log-sum-exp (``a`` is
    overwritten); a row where every weight underflowed gets the gmm weights. True if it did."""
    K = a.shape[0]
    m = a[0]
    for i in range(1, K):
        if a[i] > m or a[i] != a[i]:
            m = a[i]
    bad = not (abs(m) < math.inf)
    if bad:
        for i in range(K):
            a[i] = log_w[i] + ln[i]
        m = a[0]
        for i in range(1, K):
            if a[i] > m or a[i] != a[i]:
                m = a[i]
    s = 0.0
    for i in range(K):
        a[i] -= m
        h[i] = math.exp(a[i])
        s += h[i]
    ls = math.log(s)
    for i in range(K):
        h[i] /= s
        log_h[i] = a[i] - ls
    return bad


# ---------------------------------------------------------------------------------------
# the loop
# ---------------------------------------------------------------------------------------

@njit(**_JIT)
def _run(code, forward, x0, tau, adaptive, current, KP, Q, P, log_w, log_pi, transmat, log_A, log_penalty,
         X, Xd, H, fallback):
    """Integrate every start of ``x0`` (N, D), shifted, from rest, writing ``X``, ``Xd``
    (N, T, D), ``H`` (N, T, K) when it has T rows, and the fallback counts (N,)."""
    N, T, D = X.shape
    K = log_w.shape[0]
    record_h = H.shape[1] == T
    kv = 1.0 / tau  # K^V = 1 / tau (Eq. 7)
    x1 = np.empty(D + 1)
    xd = np.empty(D)
    ln = np.empty(K)
    a = np.empty(K)
    h = np.empty(K)
    log_h = np.empty(K)
    alpha = np.empty(K)
    log_alpha = np.empty(K)
    L = P.shape[1]
    oA, oW = (D + 1) * D, 2 * (D + 1) * D  # offsets of [A; b] and W in a row of P
    M = np.empty(L)
    v_hat = np.empty(D)
    x_hat = np.empty(D)
    d = np.empty(D)
    pull = np.empty(D)
    for n in range(N):
        for r in range(D):
            x1[r] = x0[n, r]
            xd[r] = 0.0
        x1[D] = 1.0  # homogeneous: x1 = [x - origin, 1]
        for t in range(T):
            for r in range(D):
                X[n, t, r] = x1[r]
                Xd[n, t, r] = xd[r]
            # log N_k(x) = vec(x1 x1^T) . Q[:, k] over the upper triangle (Q symmetric, see
            # integrate()); the loop over k is contiguous (vectorised)
            row = 0
            for k in range(K):
                ln[k] = Q[0, k]  # the constant term, x1[D]^2 = 1
            for p in range(D):  # (D, D) is the constant term above
                for q in range(p, D + 1):
                    row += 1
                    c = x1[p] * x1[q]
                    for k in range(K):
                        ln[k] += c * Q[row, k]
            bad = False
            star_prev = 0
            if forward:  # the forward variable, as calinon's weights
                star_prev = _argmax(log_alpha) if t > 0 else 0
                if t == 0:
                    for k in range(K):
                        a[k] = log_pi[k] + ln[k]
                else:
                    _calinon(a, ln, alpha, transmat)
                bad = _normalise(a, ln, log_w, alpha, log_alpha)
            if code == _GMM:
                _gmm(a, ln, log_w)
            elif code == _HMMR:
                pass  # the one-hot on argmax alpha_t, below
            elif t == 0:  # every other rule starts as the HMM does: pi_i N_i(x_1)
                for k in range(K):
                    a[k] = log_pi[k] + ln[k]
            elif code == _CALINON:
                _calinon(a, ln, h, transmat)
            elif code == _FWDSTAR:
                _from_state(a, ln, log_A, star_prev)
            elif code == _EQ3:
                _from_state(a, ln, log_A, _argmax(log_h))
            elif code == _MAXPRODUCT:
                _maxproduct(a, ln, log_h, log_A)
            else:
                _bcf(a, ln, h, log_h, transmat, log_penalty)
            if code == _HMMR:  # one-hot on argmax alpha_t: nothing to normalise (no K exps)
                h[:] = 0.0
                log_h[:] = -math.inf
                j = _argmax(log_alpha)
                h[j] = 1.0
                log_h[j] = 0.0
                if bad:
                    fallback[n] += 1
            elif _normalise(a, ln, log_w, h, log_h) or bad:  # one count per step, whichever fell back
                fallback[n] += 1
            if record_h:
                for k in range(K):
                    H[n, t, k] = h[k]
            # GMR is linear in the per-state matrices: mix them first, M = sum_k h_k P_k (one
            # contiguous, vectorised loop per state, skipping weight 0: a one-hot rule mixes
            # one state), then three small products. [B | A; b | W] per row of P, see integrate().
            M[:] = 0.0
            for k in range(K):
                if h[k] != 0.0:
                    for i in range(L):
                        M[i] += h[k] * P[k, i]
            for e in range(D):  # v_hat = x1 @ B_mix
                s = 0.0
                for r in range(D + 1):
                    s += x1[r] * M[r * D + e]
                v_hat[e] = s
            for e in range(D):  # x_hat = [v, 1] @ [A; b]_mix, v = v_hat (this paper) or xdot
                s = M[oA + D * D + e]
                for r in range(D):
                    s += (xd[r] if current else v_hat[r]) * M[oA + r * D + e]
                x_hat[e] = s
            for r in range(D):
                d[r] = x_hat[r] - x1[r]
            for e in range(D):  # K^P d, K^P = sum_k h_k W_k (adaptive) or constant
                s = 0.0
                for r in range(D):
                    s += d[r] * (M[oW + r * D + e] if adaptive else KP[r, e])
                pull[e] = s
            for r in range(D):  # semi-implicit Euler
                xd[r] = xd[r] + tau * ((v_hat[r] - xd[r]) * kv + pull[r])
                x1[r] += tau * xd[r]


def integrate(x, n_steps: int, *, gmr, rule, tau: float, KP: np.ndarray | None, current: bool,
              record_h: bool = True, threads: int = 1):
    """The compiled twin of :func:`hmmr_bullet.core.rollout._integrate` (no acceleration model).

    Parameters
    ----------
    x : ndarray, shape (N, D)
        Start points, shifted by ``gmr.origin``.
    n_steps : int
    gmr : GMR
    rule : ActivationRule
        An instance of a shipped rule (:func:`supports`).
    tau : float
    KP : ndarray, shape (D, D), or None
        Constant stiffness; None for the adaptive one.
    current : bool
        Condition the desired position on the current velocity (Calinon 2010).
    record_h : bool
    threads : int
        Run chunks of starts on this many threads (the loop releases the GIL).

    Returns
    -------
    X, Xd : ndarray, shape (N, n_steps, D)
        Positions (shifted) and velocities.
    H : ndarray, shape (N, n_steps, K), or None
    fallback : ndarray of int, shape (N,)
    """
    x = np.ascontiguousarray(x, dtype=float)
    N, D = x.shape
    K = len(rule.log_weights)
    X = np.empty((N, n_steps, D))
    Xd = np.empty((N, n_steps, D))
    H = np.empty((N, n_steps, K)) if record_h else np.empty((N, 0, K))
    fallback = np.zeros(N, dtype=np.int64)
    penalty = getattr(rule, "log_penalty", None)
    args = (RULE_CODES[type(rule)], bool(rule.forward_belief))
    c = lambda v: np.ascontiguousarray(v, dtype=float)  # noqa: E731 -- one compiled signature
    params = (float(tau), KP is None, bool(current), c(np.zeros((D, D)) if KP is None else KP),
              gmr.Q_upper, gmr.per_state, c(rule.log_weights), c(rule.log_startprob),
              c(rule.transmat), c(rule.log_transmat), c(np.zeros((K, K)) if penalty is None else penalty))

    def chunk(lo, hi):
        _run(*args, x[lo:hi], *params, X[lo:hi], Xd[lo:hi], H[lo:hi], fallback[lo:hi])

    threads = max(1, min(int(threads), N // 64))  # a thread per <64 starts costs more than it saves
    if threads == 1:
        chunk(0, N)
    else:
        bounds = np.linspace(0, N, threads + 1).astype(int)
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(chunk, bounds[:-1], bounds[1:]))
    return X, Xd, (H if record_h else None), fallback


@njit(**_JIT)
def _dtw(a, b):
    """Accumulated squared-distance cost and path length of the DTW alignment, two rows at
    a time; ties go to the diagonal, then (i-1, j), then (i, j-1), as in the numpy version."""
    n, m = a.shape[0], b.shape[0]
    acc_prev = np.full(m + 1, np.inf)
    acc = np.full(m + 1, np.inf)
    len_prev = np.zeros(m + 1)
    length = np.zeros(m + 1)
    acc_prev[0] = 0.0
    for i in range(1, n + 1):
        acc[0] = np.inf
        length[0] = 0.0
        for j in range(1, m + 1):
            c = 0.0
            for e in range(a.shape[1]):
                c += (a[i - 1, e] - b[j - 1, e]) ** 2
            best, lb = acc_prev[j - 1], len_prev[j - 1]
            if acc_prev[j] < best:
                best, lb = acc_prev[j], len_prev[j]
            if acc[j - 1] < best:
                best, lb = acc[j - 1], length[j - 1]
            acc[j] = c + best
            length[j] = lb + 1.0
        acc, acc_prev = acc_prev, acc
        length, len_prev = len_prev, length
    return acc_prev[m], len_prev[m]


def dtw_rms(a: np.ndarray, b: np.ndarray) -> float:
    """Compiled :func:`hmmr_bullet.core.metrics.dtw_rms_reference`, in O(len(b)) memory."""
    total, length = _dtw(np.ascontiguousarray(a, float), np.ascontiguousarray(b, float))
    return float(np.sqrt(total / length))


@njit(**_JIT)
def _nearest(X, PT, centres, radii, bounds, out):
    """Squared distance from each row of ``X`` to the nearest column of ``PT`` (the path,
    transposed), whose columns are cut into chunks ``bounds[c]:bounds[c+1]`` of centre ``centres[c]`` and radius ``radii[c]``.

    A chunk is searched only if its lower bound ``|x - centre| - radius`` could beat the best
    distance so far; the search starts in the chunk that held the previous point's nearest
    (consecutive points of a trajectory are close), so most points visit one or two chunks."""
    M, D = X.shape
    C = radii.shape[0]
    buf = np.empty(np.max(bounds[1:] - bounds[:-1]))
    last = 0
    for m in range(M):
        best = np.inf
        reach = np.inf  # sqrt(best), updated when best changes
        for sweep in range(C + 1):
            c = last if sweep == 0 else sweep - 1
            if sweep > 0:
                if c == last:
                    continue
                e = 0.0
                for d in range(D):
                    e += (X[m, d] - centres[c, d]) ** 2
                # |x - centre| - radius bounds the chunk's distances from below: skip the
                # chunk if that bound beats the best so far (with room for rounding)
                r = radii[c] + reach
                if e > r * r * (1.0 + 1e-9):
                    continue
            lo, hi = bounds[c], bounds[c + 1]
            for i in range(lo, hi):  # over points: contiguous rows of P^T (vectorised)
                buf[i - lo] = (X[m, 0] - PT[0, i]) ** 2
            for d in range(1, D):
                for i in range(lo, hi):
                    buf[i - lo] += (X[m, d] - PT[d, i]) ** 2
            improved = False
            for i in range(hi - lo):
                if buf[i] < best:
                    best = buf[i]
                    improved = True
            if improved:
                last = c
                reach = math.sqrt(best)
        out[m] = best


def nearest_distance(x: np.ndarray, path: np.ndarray, chunk: int = 32) -> np.ndarray:
    """Compiled :func:`hmmr_bullet.core.metrics.nearest_distance_reference` for a path of
    consecutive points (chunks of ``chunk`` points bound the search; any point set gives
    the exact answer, an ordered path gives it fast): distances ``(M,)`` for ``x`` (M, D)."""
    X = np.ascontiguousarray(x, dtype=float)
    P = np.ascontiguousarray(path, dtype=float)
    bounds = np.append(np.arange(0, len(P), chunk), len(P))
    chunks = [P[a:b] for a, b in zip(bounds[:-1], bounds[1:])]
    centres = np.array([c.mean(axis=0) for c in chunks])
    # a hair larger than the farthest point: rounding must not make a sphere too small
    radii = np.array([np.sqrt(((c - m) ** 2).sum(axis=1)).max() * (1 + 1e-12) for c, m in zip(chunks, centres)])
    out = np.empty(len(X))
    _nearest(X, np.ascontiguousarray(P.T), centres, radii, bounds.astype(np.int64), out)
    return np.sqrt(out)


def warm() -> float:
    """Compile (or load from the cache) every rule's loop and DTW; returns the seconds taken."""
    from .gmr import GMR

    t0 = time.perf_counter()
    rng = np.random.default_rng(0)
    K, D = 3, 2
    means = rng.normal(size=(K, 2 * D))
    covars = np.tile(np.eye(2 * D), (K, 1, 1))
    gmr = GMR.from_params(means, covars)
    transmat = np.full((K, K), 1.0 / K)
    for cls in RULE_CODES:
        rule = cls(np.log(np.full(K, 1.0 / K)), np.full(K, 1.0 / K), transmat)
        integrate(rng.normal(size=(2, D)), 3, gmr=gmr, rule=rule, tau=0.01, KP=None, current=False)
    dtw_rms(means[:, :D], means[:, :D])
    nearest_distance(means[:, :D], means[:, :D])
    return time.perf_counter() - t0


if __name__ == "__main__":  # `python -m hmmr_bullet.core.kernel`: fill the cache after an install
    print(f"hmmr_bullet: compiled rollout ready ({warm():.1f} s)", file=sys.stderr)
