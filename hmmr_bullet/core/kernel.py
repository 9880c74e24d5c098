"""The shared rollout loop, compiled with numba (docs/algorithm.md section 4).

:func:`integrate` computes what :func:`hmmr_bullet.core.rollout._integrate` computes; the
numpy loop stays the reference the tests compare against, and runs a rule registered by a
user (:func:`supports`) and the two-HMM variant.

Starts run in blocks of :data:`LANES`, one per SIMD lane: every per-step quantity is a
``(rows, LANES)`` array whose innermost loop runs over the block. The same loop built for
one lane (``_run_one``, scalar code) runs a lone start and a batch's last few. No sum crosses
lanes and nothing is fused, so a start's numbers do not depend on its batch or thread.
``math.exp``/``math.log`` would keep the loops scalar (the pip llvmlite has no SVML, see
``numba -s``), hence :func:`_exp` and :func:`_log` here.

Each shipped rule is a small function of unnormalised log weights (``_prior`` ...
``_bcf``), chosen by an integer code in the one loop, which also carries the forward
variable and normalises with the ``gmm`` fallback, as ``_RuleState`` does. It agrees with
the reference to rounding (the tests ask 1e-9 relative), not bit for bit.

``cache=True``: the Makefile compiles at install (``python -m hmmr_bullet.core.kernel``),
later processes load the machine code. numba keys that cache on this file only, so every
compiled piece of the loop lives here: an edit to another module would leave it stale.
"""

from __future__ import annotations

import math
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from .activation import BCF, GMM, HMMR, Calinon, HMMREq3, HMMRFwdStar, HMMRMaxProduct

#: The shipped rule classes and their codes in the compiled loop. Exact classes: a subclass
#: may change ``step``, so it runs in numpy.
RULE_CODES: dict[type, int] = {GMM: 0, Calinon: 1, HMMR: 2, HMMRFwdStar: 3, HMMREq3: 4, HMMRMaxProduct: 5,
                               BCF: 6}
_GMM, _CALINON, _HMMR, _FWDSTAR, _EQ3, _MAXPRODUCT, _BCF = range(7)

#: From this many starts on, a block padded to LANES lanes is cheaper than one start at a
#: time (S, 120 steps: a padded block 0.5-0.7 ms, one start at a time 0.04-0.065 ms each).
PAD_FROM = 12

#: Starts per block: the vectorised loops pay a fixed cost per entry, so 4 or 8 (a vector)
#: are too few. On S, one thread: 8 ran at 2.8-4.0 M start-steps/s, 16 at 3.5-5.8, 32 at
#: 3.9-6.9, 64 no faster; 32 keeps a block's ~40 KB in the L1 cache.
LANES = 32

# IEEE semantics as numpy's: x / 0 is inf, not an exception; no fast-math (no reassociation,
# no fused multiply-add), so a lane computes exactly what a scalar loop would
_JIT = dict(cache=True, nogil=True, error_model="numpy")


def supports(rule, acc=None) -> bool:
    """True if the compiled loop implements ``rule`` (an instance of a shipped rule class)
    without an acceleration model; otherwise the rollout runs the numpy loop."""
    return acc is None and type(rule) in RULE_CODES


# --- exp and log that vectorise ---

@intrinsic
def _bits(typingctx, x):
    """The IEEE bits of a float64 as an int64 (a register move, no conversion)."""
    def codegen(context, builder, sig, args):
        return builder.bitcast(args[0], ir.IntType(64))
    return types.int64(types.float64), codegen


@intrinsic
def _float(typingctx, i):
    """The float64 whose IEEE bits are the int64 ``i``."""
    def codegen(context, builder, sig, args):
        return builder.bitcast(args[0], ir.DoubleType())
    return types.float64(types.int64), codegen


_LOG2E = 1.4426950408889634
# ln 2 in two parts: the high part has 32 significant bits, so k * _LN2_HI is exact for
# every |k| < 2**21 (Cody & Waite's range reduction)
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_ROUND = 1.5 * 2.0**52  # x + _ROUND - _ROUND rounds x to an integer; its low bits hold it
_SQRT2 = math.sqrt(2.0)
_TINY = 2.0**-1022  # the smallest normal double
# Taylor coefficients 1/k!, k = 2..13: the remainder r^14/14! < 5e-18 for |r| <= ln(2)/2
_E2, _E3, _E4, _E5, _E6, _E7, _E8, _E9, _E10, _E11, _E12, _E13 = (1.0 / math.factorial(k) for k in range(2, 14))
# log(1 + f) = 2 atanh(s), s = f / (2 + f): 2 s + s R(s^2), R(z) = sum_k 2 z^k / (2k + 1);
# |s| <= 0.172 on [sqrt(1/2), sqrt(2)), so ten terms leave a remainder below 1e-18
_L1, _L2, _L3, _L4, _L5, _L6, _L7, _L8, _L9, _L10 = (2.0 / (2 * k + 1) for k in range(1, 11))


@njit(inline="always", **_JIT)
def _exp(x):
    """``exp(x)`` for any double, within 1.1 ulp of the C library's on sampled inputs,
    subnormal results included, 0 below -745, inf above 709.8 and NaN for NaN, in
    straight-line code that vectorises."""
    x = -1400.0 if x < -1400.0 else (1400.0 if x > 1400.0 else x)  # NaN passes; 2^k stays representable
    kr = x * _LOG2E + _ROUND
    k = _bits(kr) - _bits(_ROUND)  # round(x / ln 2)
    kf = kr - _ROUND
    r = (x - kf * _LN2_HI) - kf * _LN2_LO  # |r| <= ln(2) / 2
    p = _E13 * r + _E12
    p = p * r + _E11
    p = p * r + _E10
    p = p * r + _E9
    p = p * r + _E8
    p = p * r + _E7
    p = p * r + _E6
    p = p * r + _E5
    p = p * r + _E4
    p = p * r + _E3
    p = p * r + _E2
    p = p * r + 1.0
    p = p * r + 1.0
    # 2^k as two normal powers of two: the product rounds once into a subnormal or inf
    k1 = k >> 1
    return p * _float((k1 + 1023) << 52) * _float((k - k1 + 1023) << 52)


@njit(inline="always", **_JIT)
def _log(x):
    """``log(x)`` for any double, within 1.1 ulp of the C library's on sampled inputs,
    subnormals included; -inf at 0, NaN below 0 or for NaN, in straight-line code that
    vectorises."""
    tiny = x < _TINY
    y = x * 2.0**54 if tiny else x  # a subnormal becomes normal, exactly
    b = _bits(y)
    e = (b >> 52) - (1023 + 54 if tiny else 1023)
    m = _float((b & 0xFFFFFFFFFFFFF) | 0x3FF0000000000000)  # y = m 2^e, m in [1, 2)
    big = m > _SQRT2
    m = 0.5 * m if big else m  # m in [sqrt(1/2), sqrt(2)), exactly
    k = float(e + 1 if big else e)
    f = m - 1.0  # exact (Sterbenz)
    hfsq = 0.5 * f * f
    s = f / (2.0 + f)
    z = s * s
    R = _L10 * z + _L9
    R = R * z + _L8
    R = R * z + _L7
    R = R * z + _L6
    R = R * z + _L5
    R = R * z + _L4
    R = R * z + _L3
    R = R * z + _L2
    R = R * z + _L1
    R = R * z
    # log(1 + f) = f - (hfsq - s (hfsq + R)): the leading f is exact, the rest a small correction
    out = k * _LN2_HI + (f - (hfsq - (s * (hfsq + R) + k * _LN2_LO)))
    out = out if x > 0.0 else (-math.inf if x == 0.0 else math.nan)
    return x if x == math.inf else out


# --- the rules on a block: unnormalised log weights ``a`` (K, LANES) of ``w`` starts ---

@njit(**_JIT)
def _argmax(v, w, out, best):
    """``np.argmax`` of each column: the first maximum (a NaN counts as the maximum, as in
    numpy), into ``out`` (LANES,); ``best`` is scratch."""
    for b in range(w):
        out[b] = 0
        best[b] = v[0, b]
    for i in range(1, v.shape[0]):
        for b in range(w):
            x = v[i, b]
            if (x > best[b]) | ((x != x) & (best[b] == best[b])):  # a select, not a branch
                out[b] = i
                best[b] = x


@njit(**_JIT)
def _any_nonzero(h, k, w):
    """True if row ``k`` of ``h`` is not 0 in some lane (NaN counts as not 0)."""
    nz = False
    for b in range(w):
        nz |= h[k, b] != 0.0
    return nz


@njit(**_JIT)
def _mix_weights(h, k, w, out):
    """Row ``k`` of ``h`` for the GMR mix, subnormal weights (below 2^-1022) as 0, into ``out``;
    True if some lane is not 0 (NaN counts). A subnormal costs a ~100-cycle assist on x86
    (20-30 % of the transition rules' loop); a dropped term is below 2^-1022 |P| in absolute
    terms. The forward prediction keeps them (docs/algorithm.md section 4)."""
    nz = False
    for b in range(w):
        v = h[k, b]
        v = 0.0 if v < _TINY else v  # NaN passes
        out[b] = v
        nz |= v != 0.0
    return nz


@njit(**_JIT)
def _column_max(a, w, m):
    """Each column's maximum, NaN if the column holds one."""
    for b in range(w):
        m[b] = a[0, b]
    for i in range(1, a.shape[0]):
        for b in range(w):
            x = a[i, b]
            m[b] = x if (x > m[b]) | (x != x) else m[b]


@njit(**_JIT)
def _prior(a, ln, log_p, w):
    """``log p_i + log N_i``: the gmm weights (``p`` the occupancies) and every rule's first
    step (``p`` the start probabilities)."""
    for i in range(a.shape[0]):
        for b in range(w):
            a[i, b] = log_p[i] + ln[i, b]


@njit(**_JIT)
def _calinon(a, ln, h, transmat, w):
    K = a.shape[0]
    for i in range(K):
        for b in range(w):
            a[i, b] = 0.0
    # sum_j h_j a_ji in the order j = 0..K-1; a zero h_j adds +0, which changes nothing, so
    # a state with weight 0 in every lane is skipped (half of them, on S)
    for j in range(K):
        if not _any_nonzero(h, j, w):
            continue
        for i in range(K):
            t = transmat[j, i]
            for b in range(w):
                a[i, b] += h[j, b] * t
    for i in range(K):
        # log(0) = -inf: the state recovers through its predecessors (activation._predict);
        # a state no lane can reach (a third of them, on S) needs no log
        if _any_nonzero(a, i, w):
            for b in range(w):
                a[i, b] = _log(a[i, b]) + ln[i, b]
        else:
            for b in range(w):
                a[i, b] = -math.inf + ln[i, b]


@njit(**_JIT)
def _from_state(a, ln, log_A, star, w):
    """``log a_{j i} + log N_i`` with ``j = star[b]``: the transitions out of one state
    (hmmr_fwdstar, hmmr_eq3)."""
    for i in range(a.shape[0]):
        for b in range(w):
            a[i, b] = log_A[star[b], i] + ln[i, b]


@njit(**_JIT)
def _maxproduct(a, ln, log_h, log_A, m, w):
    K = a.shape[0]
    for i in range(K):
        for b in range(w):
            m[b] = -math.inf
        for j in range(K):
            t = log_A[j, i]
            for b in range(w):
                v = log_h[j, b] + t
                m[b] = v if v > m[b] else m[b]
        for b in range(w):
            a[i, b] = m[b] + ln[i, b]


@njit(**_JIT)
def _bcf(a, ln, h, log_h, transmat, log_penalty, star, best, w):
    _calinon(a, ln, h, transmat, w)
    _argmax(log_h, w, star, best)
    for i in range(a.shape[0]):
        for b in range(w):
            a[i, b] += log_penalty[star[b], i]


@njit(**_JIT)
def _normalise(a, ln, log_w, h, log_h, m, s, w, bad):
    """``h``, ``log h`` from unnormalised log weights ``a`` by log-sum-exp (``a`` is
    overwritten); a column where every weight underflowed gets the gmm weights, and
    ``bad[b]`` says it did. ``m``, ``s`` are scratch."""
    K = a.shape[0]
    _column_max(a, w, m)
    any_bad = False
    for b in range(w):
        bad[b] = not (abs(m[b]) < math.inf)
        any_bad |= bad[b]
    if any_bad:  # rare: one branch per block, then the scalar fix-up
        for b in range(w):
            if bad[b]:
                mb = log_w[0] + ln[0, b]
                for i in range(K):
                    a[i, b] = log_w[i] + ln[i, b]
                    if a[i, b] > mb or a[i, b] != a[i, b]:
                        mb = a[i, b]
                m[b] = mb
    for b in range(w):
        s[b] = 0.0
    for i in range(K):
        live = False
        for b in range(w):
            a[i, b] -= m[b]
            live |= a[i, b] != -math.inf
        if live:
            for b in range(w):
                h[i, b] = _exp(a[i, b])
                s[b] += h[i, b]
        else:  # exp(-inf) = 0 in every lane, and s + 0 = s
            for b in range(w):
                h[i, b] = 0.0
    for i in range(K):
        for b in range(w):
            h[i, b] /= s[b]
    for b in range(w):
        s[b] = _log(s[b])
    for i in range(K):
        for b in range(w):
            log_h[i, b] = a[i, b] - s[b]


# --- the loop ---

def _make_run(W: int):
    """The loop for blocks of ``W`` starts, ``W`` a compile-time constant: with ``W = 1`` the
    lane loops vanish and a lone start runs as scalar code; with ``W = LANES`` they vectorise."""

    @njit(nogil=True, error_model="numpy")  # no cache of its own: compiled into _run / _run_one
    def run(code, forward, x0, tau, adaptive, current, KP, Q, P, log_w, log_pi, transmat, log_A, log_penalty,
             X, Xd, H, fallback, lanes):
        """Integrate every start of ``x0`` (N, D), shifted, from rest, writing ``X``, ``Xd``
        (N, T, D), ``H`` (N, T, K) when it has T rows, and the fallback counts (N,), ``W``
        starts at a time (the last block padded with copies of its first start).

        ``lanes`` is ``W`` again, as a run-time value: LLVM vectorises a loop of unknown trip
        count with run-time overlap checks, and one of a known 32 as poorly unrolled code
        (S, one thread: 6-7 M start-steps/s for gmm against 3.9)."""
        w = 1 if W == 1 else lanes  # W = 1: every lane loop folds away
        N, T, D = X.shape
        K = log_w.shape[0]
        record_h = H.shape[1] == T
        kv = 1.0 / tau  # K^V = 1 / tau (Eq. 7)
        L = P.shape[1]
        oA, oW = (D + 1) * D, 2 * (D + 1) * D  # offsets of [A; b] and W in a row of P
        x1 = np.empty((D + 1, w))
        xd = np.empty((D, w))
        ln = np.empty((K, w))
        a = np.empty((K, w))
        h = np.empty((K, w))
        log_h = np.empty((K, w))
        alpha = np.empty((K, w))
        log_alpha = np.empty((K, w))
        M = np.empty((L, w))
        v_hat = np.empty((D, w))
        x_hat = np.empty((D, w))
        d = np.empty((D, w))
        xdd = np.empty((D, w))
        c = np.empty(w)
        m = np.empty(w)
        s = np.empty(w)
        star = np.zeros(w, dtype=np.int64)
        star_prev = np.zeros(w, dtype=np.int64)
        bad = np.zeros(w, dtype=np.bool_)
        bad_alpha = np.zeros(w, dtype=np.bool_)
        for n0 in range(0, N, w):
            nb = min(w, N - n0)  # starts in this block; the other lanes compute and are not written
            for r in range(D):
                for b in range(w):
                    x1[r, b] = x0[n0 + (b if b < nb else 0), r]
                    xd[r, b] = 0.0
            for b in range(w):
                x1[D, b] = 1.0  # homogeneous: x1 = [x - origin, 1]
            for t in range(T):
                for b in range(nb):
                    for r in range(D):
                        X[n0 + b, t, r] = x1[r, b]
                        Xd[n0 + b, t, r] = xd[r, b]
                # log N_k(x) = vec(x1 x1^T) . Q[:, k] over the upper triangle (Q symmetric, see
                # integrate())
                for k in range(K):
                    for b in range(w):
                        ln[k, b] = Q[0, k]  # the constant term, x1[D]^2 = 1
                row = 0
                for p in range(D):  # (D, D) is the constant term above
                    for q in range(p, D + 1):
                        row += 1
                        for b in range(w):
                            c[b] = x1[p, b] * x1[q, b]
                        for k in range(K):
                            qk = Q[row, k]
                            for b in range(w):
                                ln[k, b] += c[b] * qk
                if forward:  # the forward variable, as calinon's weights
                    if t > 0:
                        _argmax(log_alpha, w, star_prev, m)
                        _calinon(a, ln, alpha, transmat, w)
                    else:
                        _prior(a, ln, log_pi, w)
                    _normalise(a, ln, log_w, alpha, log_alpha, m, s, w, bad_alpha)
                if code == _GMM:
                    _prior(a, ln, log_w, w)
                elif code == _HMMR:
                    pass  # the one-hot on argmax alpha_t, below
                elif t == 0:  # every other rule starts as the HMM does: pi_i N_i(x_1)
                    _prior(a, ln, log_pi, w)
                elif code == _CALINON:
                    _calinon(a, ln, h, transmat, w)
                elif code == _FWDSTAR:
                    _from_state(a, ln, log_A, star_prev, w)
                elif code == _EQ3:
                    _argmax(log_h, w, star, m)
                    _from_state(a, ln, log_A, star, w)
                elif code == _MAXPRODUCT:
                    _maxproduct(a, ln, log_h, log_A, m, w)
                else:
                    _bcf(a, ln, h, log_h, transmat, log_penalty, star, m, w)
                if code == _HMMR:  # one-hot on argmax alpha_t: nothing to normalise (no K exps)
                    _argmax(log_alpha, w, star, m)
                    for k in range(K):
                        for b in range(w):
                            h[k, b] = 0.0
                            log_h[k, b] = -math.inf
                    for b in range(w):
                        h[star[b], b] = 1.0
                        log_h[star[b], b] = 0.0
                    for b in range(nb):
                        if bad_alpha[b]:
                            fallback[n0 + b] += 1
                else:
                    _normalise(a, ln, log_w, h, log_h, m, s, w, bad)
                    for b in range(nb):  # one count per step, whichever fell back
                        if bad[b] or (forward and bad_alpha[b]):
                            fallback[n0 + b] += 1
                if record_h:
                    for b in range(nb):
                        for k in range(K):
                            H[n0 + b, t, k] = h[k, b]
                # GMR is linear in the per-state matrices: mix them first, M = sum_k h_k P_k,
                # then three small products. [B | A; b | W] per row of P, see integrate().
                if code == _HMMR:  # one state: M = 0 + 1 * P_j, as the sum would give
                    for b in range(w):
                        j = star[b]
                        for i in range(L):
                            M[i, b] = 0.0 + P[j, i]
                else:  # a zero weight adds +-0, which changes no sum: skip a state at 0 in every lane
                    for i in range(L):
                        for b in range(w):
                            M[i, b] = 0.0
                    for k in range(K):
                        if not _mix_weights(h, k, w, c):
                            continue
                        for i in range(L):
                            pk = P[k, i]
                            for b in range(w):
                                M[i, b] += c[b] * pk
                for e in range(D):  # v_hat = x1 @ B_mix
                    for b in range(w):
                        c[b] = 0.0
                    for r in range(D + 1):
                        for b in range(w):
                            c[b] += x1[r, b] * M[r * D + e, b]
                    for b in range(w):
                        v_hat[e, b] = c[b]
                for e in range(D):  # x_hat = [v, 1] @ [A; b]_mix, v = v_hat (this paper) or xdot
                    for b in range(w):
                        c[b] = M[oA + D * D + e, b]
                    for r in range(D):
                        for b in range(w):
                            c[b] += (xd[r, b] if current else v_hat[r, b]) * M[oA + r * D + e, b]
                    for b in range(w):
                        x_hat[e, b] = c[b]
                for r in range(D):
                    for b in range(w):
                        d[r, b] = x_hat[r, b] - x1[r, b]
                for e in range(D):  # xddot = (v_hat - xdot) K^V + K^P d, K^P = sum_k h_k W_k (adaptive) or constant
                    for b in range(w):
                        c[b] = 0.0
                    for r in range(D):
                        for b in range(w):
                            c[b] += d[r, b] * (M[oW + r * D + e, b] if adaptive else KP[r, e])
                    for b in range(w):
                        xdd[e, b] = (v_hat[e, b] - xd[e, b]) * kv + c[b]
                for r in range(D):  # semi-implicit Euler
                    for b in range(w):
                        xd[r, b] = xd[r, b] + tau * xdd[r, b]
                        x1[r, b] += tau * xd[r, b]

    return run


_block_build = _make_run(LANES)
_one_build = _make_run(1)


# The cached entry points, two top-level functions with an index file each: the two builds
# are closures of one function and would share an index, which numba rewrites without a
# lock, so two processes compiling at once could lose or swap an entry.
@njit(**_JIT)
def _run(*args):
    _block_build(*args)


@njit(**_JIT)
def _run_one(*args):
    _one_build(*args)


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

    def run(loop, lo, hi):
        loop(*args, x[lo:hi], *params, X[lo:hi], Xd[lo:hi], H[lo:hi], fallback[lo:hi], LANES)

    def chunk(lo, hi):
        # whole blocks, then the rest one start at a time, or as one padded block if that is cheaper
        full = hi if (hi - lo) % LANES >= PAD_FROM else lo + (hi - lo) // LANES * LANES
        if full > lo:
            run(_run, lo, full)
        if hi > full:
            run(_run_one, full, hi)

    threads = max(1, min(int(threads), N // 64))  # a thread per <64 starts costs more than it saves
    if threads == 1:
        chunk(0, N)
    else:
        # whole blocks per thread; a start's numbers do not depend on where it runs
        bounds = np.minimum(np.round(np.linspace(0, N, threads + 1) / LANES).astype(int) * LANES, N)
        bounds[-1] = N
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(chunk, bounds[:-1], bounds[1:]))
    return X, Xd, (H if record_h else None), fallback


def warm() -> float:
    """Compile (or load from the cache) both builds of the loop for every rule, and the
    distances of :mod:`hmmr_bullet.core.distance_kernel`; returns the seconds taken."""
    from . import distance_kernel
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
        # a block and one start: both builds of the loop
        integrate(rng.normal(size=(LANES + 1, D)), 3, gmr=gmr, rule=rule, tau=0.01, KP=None, current=False)
    distance_kernel.warm()
    return time.perf_counter() - t0


if __name__ == "__main__":  # `python -m hmmr_bullet.core.kernel`: fill the cache after an install
    print(f"hmmr_bullet: compiled rollout ready ({warm():.1f} s)", file=sys.stderr)
