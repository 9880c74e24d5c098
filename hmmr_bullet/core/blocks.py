"""Compiled building blocks of the rollout loop, on blocks of starts (docs/algorithm.md section 4).

Every array here is ``(rows, lanes)``: one column per start of a block, the innermost loop over
the first ``w`` lanes, so that LLVM turns it into SIMD instructions with one start per lane. No
sum crosses lanes and nothing is fused, so a start's numbers do not depend on its lane.

The activation rules' compiled twins (:mod:`hmmr_bullet.core.activation`) are written with the
rule blocks below (:func:`prior`, :func:`predict`, :func:`argmax`, :func:`from_state`,
:func:`max_product`, :func:`add_rows`); the loop itself is :mod:`hmmr_bullet.core.kernel`.

:func:`exp` and :func:`log` are written out because ``math.exp``/``math.log`` keep a loop
scalar: the llvmlite wheels have no SVML (``numba -s``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

# IEEE semantics as numpy's: x / 0 is inf, not an exception; no fast-math (no reassociation,
# no fused multiply-add), so a lane computes exactly what a scalar loop would
JIT = dict(nogil=True, error_model="numpy")

#: Decorator of a compiled block or rule twin (numba ``njit`` with the options above). Not
#: cached on disk by itself: numba would check only its own file, so a cached twin would keep
#: an old copy of a block it calls; the loop's cached entries hold them, under a salt of every
#: file (:mod:`hmmr_bullet.core.kernel`). Compiled without reference counting (the loop calls
#: them every step, see :mod:`hmmr_bullet.core.kernel`): a block or twin works in the arrays it
#: is given and creates none.
compiled = njit(**JIT, _nrt=False)


class RuleArrays(NamedTuple):
    """What a rule's compiled twin may read: log occupancy weights and log start
    probabilities ``(K,)``, the transitions and their logs ``(K, K)``, ``extra`` ``(K, K)``,
    the rule's own matrix (:meth:`~hmmr_bullet.core.activation.ActivationRule.kernel_extra`),
    ``types`` ``(K, n_types)``, the state-to-type shares of a rule that reads them
    (:meth:`~hmmr_bullet.core.activation.ActivationRule.kernel_types`; ``(K, 0)`` otherwise),
    and the decision mass (:data:`hmmr_bullet.core.metrics.DECISION_MASS`: passed, not read
    as a global, which the loop's cache would keep from another file)."""

    log_w: np.ndarray
    log_pi: np.ndarray
    transmat: np.ndarray
    log_A: np.ndarray
    extra: np.ndarray
    types: np.ndarray
    decision_mass: float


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
TINY = 2.0**-1022  # the smallest normal double
# Taylor coefficients 1/k!, k = 2..13: the remainder r^14/14! < 5e-18 for |r| <= ln(2)/2
_E2, _E3, _E4, _E5, _E6, _E7, _E8, _E9, _E10, _E11, _E12, _E13 = (1.0 / math.factorial(k) for k in range(2, 14))
# log(1 + f) = 2 atanh(s), s = f / (2 + f): 2 s + s R(s^2), R(z) = sum_k 2 z^k / (2k + 1);
# |s| <= 0.172 on [sqrt(1/2), sqrt(2)), so ten terms leave a remainder below 1e-18
_L1, _L2, _L3, _L4, _L5, _L6, _L7, _L8, _L9, _L10 = (2.0 / (2 * k + 1) for k in range(1, 11))


@njit(inline="always", **JIT)
def exp(x):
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


@njit(inline="always", **JIT)
def log(x):
    """``log(x)`` for any double, within 1.1 ulp of the C library's on sampled inputs,
    subnormals included; -inf at 0, NaN below 0 or for NaN, in straight-line code that
    vectorises."""
    tiny = x < TINY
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


# --- column-wise helpers ---

@compiled
def argmax(v, w, out, best):
    """``np.argmax`` of each column of ``v`` (K, lanes): the first maximum (a NaN counts as the
    maximum, as in numpy), into ``out`` (lanes,); ``best`` is scratch."""
    for b in range(w):
        out[b] = 0
        best[b] = v[0, b]
    for i in range(1, v.shape[0]):
        for b in range(w):
            x = v[i, b]
            if (x > best[b]) | ((x != x) & (best[b] == best[b])):  # a select, not a branch
                out[b] = i
                best[b] = x


@compiled
def any_nonzero(h, k, w):
    """True if row ``k`` of ``h`` is not 0 in some lane (NaN counts as not 0)."""
    nz = False
    for b in range(w):
        nz |= h[k, b] != 0.0
    return nz


@compiled
def column_max(a, w, m):
    """Each column's maximum into ``m``, NaN if the column holds one."""
    for b in range(w):
        m[b] = a[0, b]
    for i in range(1, a.shape[0]):
        for b in range(w):
            x = a[i, b]
            m[b] = x if (x > m[b]) | (x != x) else m[b]


# --- the blocks the rules are written with: unnormalised log weights ``a`` (K, lanes) ---

@compiled
def prior(a, ln, log_p, w):
    """``a_i = log p_i + log N_i``: the gmm weights (``p`` the occupancies) and the first step
    of the HMM rules (``p`` the start probabilities)."""
    for i in range(a.shape[0]):
        for b in range(w):
            a[i, b] = log_p[i] + ln[i, b]


@compiled
def predict(a, ln, h, transmat, w):
    """``a_i = log sum_j h_j a_ji + log N_i``: the HMM forward prediction (the numpy twin is
    :func:`hmmr_bullet.core.activation.predict`)."""
    K = a.shape[0]
    for i in range(K):
        for b in range(w):
            a[i, b] = 0.0
    # sum_j h_j a_ji in the order j = 0..K-1; a zero h_j adds +0, which changes nothing, so
    # a state with weight 0 in every lane is skipped
    for j in range(K):
        if not any_nonzero(h, j, w):
            continue
        for i in range(K):
            t = transmat[j, i]
            for b in range(w):
                a[i, b] += h[j, b] * t
    for i in range(K):
        # log(0) = -inf: the state recovers through its predecessors; a state no lane can
        # reach needs no log
        if any_nonzero(a, i, w):
            for b in range(w):
                a[i, b] = log(a[i, b]) + ln[i, b]
        else:
            for b in range(w):
                a[i, b] = -math.inf + ln[i, b]


@compiled
def from_state(a, ln, log_A, star, w):
    """``a_i = log a_{j i} + log N_i`` with ``j = star[b]`` in lane ``b``: the transitions out
    of one state."""
    for i in range(a.shape[0]):
        for b in range(w):
            a[i, b] = log_A[star[b], i] + ln[i, b]


@compiled
def max_product(a, ln, log_h, log_A, m, w):
    """``a_i = max_j (log h_j + log a_ji) + log N_i``; ``m`` (lanes,) is scratch."""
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


@compiled
def add_rows(a, table, star, w):
    """``a_i += table[star[b], i]`` in lane ``b``: a per-state term chosen by one state."""
    for i in range(a.shape[0]):
        for b in range(w):
            a[i, b] += table[star[b], i]
