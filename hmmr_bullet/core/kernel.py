"""Compiled (numba) twin of the shared rollout loop and of DTW.

:func:`integrate_compiled` does what :func:`hmmr_bullet.core.rollout._integrate` does for
one rule without the acceleration model, one start at a time (K states, D <= 3
dimensions, loops written out, no temporaries in the inner loop), and
:func:`dtw_rms_compiled` what :func:`hmmr_bullet.core.metrics.dtw_rms` does. The numpy
code stays the reference and the fallback (:func:`supports` is False for a rule a user
registered).

Bit for bit
-----------
The kernel reproduces the reference's floating-point operations, not only its formulas:

* every product numpy hands to BLAS is summed in the order OpenBLAS's kernels sum it
  (``_vecmat``): an (N, k) @ (k, p) product with N >= 2 is a fused multiply-add chain
  along k (the small-matrix and regular GEMM kernels), except that the small kernel sums
  the last ``p % 8 <= 4`` columns in eight lanes when k >= 16; a single row (N = 1, numpy
  calls GEMV) follows dgemv_n or dgemv_t; the activation-weighted sum over states
  (``GMR.mix``) is one dgemv_n per point;
* ``np.sum`` is numpy's pairwise sum; ``np.exp`` and ``np.log`` are numpy's own: on an
  AVX-512 CPU numpy calls Intel SVML's ``__svml_exp8_ha`` / ``__svml_log8_ha``, which
  its extension module exports, and the kernel calls the same functions through their
  addresses (elsewhere numpy uses the C library, and so does the kernel; a check at the
  first call picks whichever matches ``np.exp`` / ``np.log``, see :func:`transcendentals`);
* everything else is the same IEEE operation in the same order (no fast-math, no
  contraction of a separate multiply and add into an FMA).

On this machine's numpy / OpenBLAS (SkylakeX kernels) the results are therefore
identical to the numpy loop, not merely close; on another BLAS build they agree to
rounding (the tests check 1e-9 relative). The block of starts matters for bit-identity
because numpy's BLAS calls depend on it (a block of one start is a GEMV): ``block``
states which blocks the reference was run in (:func:`hmmr_bullet.core.rollout.rollout`
uses blocks of 512); the default is one block, as ``_integrate(x, ...)``.

Rules
-----
Each shipped rule is one small compiled function computing the unnormalised log weights
of one start (``_gmm``, ``_calinon``, ``_hmmr``, ``_hmmr_fwdstar``, ``_hmmr_eq3``,
``_hmmr_maxproduct``, ``_bcf``), dispatched by an integer code from one shared loop
(``_run_start``), which also carries the forward variable for the ``forward_belief``
rules and normalises with log-sum-exp, falling back to the gmm weights, exactly as
``_RuleState`` does.
"""

from __future__ import annotations

import ctypes
import math
import threading

import numpy as np
from llvmlite import ir
from numba import get_num_threads, njit, prange
from numba import types as nbtypes
from numba.core import cgutils
from numba.extending import intrinsic

from ..errors import DataError, ModelError
from .activation import BCF, GMM, HMMR, Calinon, HMMREq3, HMMRFwdStar, HMMRMaxProduct

__all__ = ["supports", "integrate_compiled", "dtw_rms_compiled", "transcendentals", "RULE_CODES"]

#: The shipped rule classes and their codes in the compiled loop (exact classes: a
#: subclass may change ``step``, so it runs in numpy).
RULE_CODES: dict[type, int] = {GMM: 0, Calinon: 1, HMMR: 2, HMMRFwdStar: 3, HMMREq3: 4, HMMRMaxProduct: 5,
                               BCF: 6}
_GMM, _CALINON, _HMMR, _FWDSTAR, _EQ3, _MAXPRODUCT, _BCF = range(7)
_FORWARD = (_HMMR, _FWDSTAR)  # the rules with forward_belief = True

_JIT = dict(cache=True, error_model="numpy")  # IEEE division (no ZeroDivisionError), no fast-math
_SMALL_GEMM_MAX = 1_000_000.0  # OpenBLAS: the small-matrix GEMM kernel is used up to M N K = 100^3


def supports(rule) -> bool:
    """True if the compiled loop implements ``rule`` (an instance of one of the seven
    shipped rule classes); a rule registered by a user runs in numpy."""
    return type(rule) in RULE_CODES


# --------------------------------------------------------------------------------------
# primitives: fused multiply-add, numpy's exp/log, pairwise sum, max/argmax with NaN
# --------------------------------------------------------------------------------------

@intrinsic
def _fma(typingctx, a, b, c):
    """``a * b + c`` rounded once (``llvm.fma.f64``)."""
    sig = nbtypes.float64(nbtypes.float64, nbtypes.float64, nbtypes.float64)

    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(d, [d, d, d]), "llvm.fma.f64")
        return builder.call(fn, args)

    return sig, codegen


@intrinsic
def _vcall8(typingctx, fn, arr, off):
    """In place ``arr[off:off+8] = f(arr[off:off+8])`` for the function at address ``fn``
    taking and returning 8 doubles in one 512-bit register (SVML's calling convention).
    The address is a run-time argument, so cached machine code holds no address."""
    sig = nbtypes.void(nbtypes.intp, arr, nbtypes.intp)

    def codegen(context, builder, signature, args):
        fnaddr, a, o = args
        ary = context.make_array(signature.args[1])(context, builder, a)
        v8 = ir.VectorType(ir.DoubleType(), 8)
        ptr = builder.bitcast(builder.gep(ary.data, [o]), v8.as_pointer())
        f = builder.inttoptr(fnaddr, ir.FunctionType(v8, [v8]).as_pointer())
        builder.store(builder.call(f, [builder.load(ptr, align=8)]), ptr, align=8)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _unmanaged(typingctx, arr):
    """A view of ``arr`` without its memory-info pointer: numba's reference counting on it
    (an atomic operation per array per call) becomes a no-op. The caller keeps ``arr``
    alive for as long as the view is used."""

    def codegen(context, builder, signature, args):
        src = context.make_array(signature.args[0])(context, builder, args[0])
        dst = context.make_array(signature.return_type)(context, builder)
        for field in ("nitems", "itemsize", "data", "shape", "strides"):
            setattr(dst, field, getattr(src, field))
        dst.meminfo = cgutils.get_null_value(dst.meminfo.type)
        dst.parent = cgutils.get_null_value(dst.parent.type)
        return dst._getvalue()

    return arr(arr), codegen


_EXP_ZERO = -746.0  # exp(x) < 2^-1075 below: np.exp gives 0 (checked in transcendentals())


@njit(**_JIT)
def _vexp(src, dst, n, fexp):
    """``dst[:n] = exp(src[:n])`` as ``np.exp`` computes it (``fexp``: SVML address or 0).
    ``dst`` holds at least n rounded up to a multiple of 8; the 8-lane calls work on
    separate memory, so they can overlap. Lanes whose result is 0 skip SVML's slow path."""
    if fexp == 0:
        for i in range(n):
            dst[i] = math.exp(src[i])
        return
    pad = (n + 7) & ~7
    for i in range(n):
        v = src[i]
        dst[i] = 0.0 if v < _EXP_ZERO else v
    for i in range(n, pad):
        dst[i] = 0.0
    for c in range(0, pad, 8):
        _vcall8(fexp, dst, c)
    for i in range(n):
        if src[i] < _EXP_ZERO:
            dst[i] = 0.0


@njit(**_JIT)
def _vlog(src, dst, n, flog):
    """``dst[:n] = log(src[:n])`` as ``np.log`` computes it (log 0 = -inf); ``dst`` as in
    :func:`_vexp`."""
    if flog == 0:
        for i in range(n):
            v = src[i]
            dst[i] = math.log(v) if v > 0.0 else (-math.inf if v == 0.0 else math.nan)
        return
    pad = (n + 7) & ~7
    for i in range(n):
        dst[i] = src[i]
    for i in range(n, pad):
        dst[i] = 1.0
    for c in range(0, pad, 8):
        _vcall8(flog, dst, c)


@njit(**_JIT)
def _log1(v, buf, flog):
    """``np.log`` of one value."""
    if flog == 0:
        return math.log(v) if v > 0.0 else (-math.inf if v == 0.0 else math.nan)
    buf[0] = v
    for lane in range(1, 8):
        buf[lane] = 1.0
    _vcall8(flog, buf, 0)
    return buf[0]


@njit(**_JIT)
def _pairwise_leaf(a, off, n):
    """numpy's pairwise sum of ``a[off:off+n]`` for n <= 128 (one unrolled block)."""
    if n < 8:
        res = -0.0
        for i in range(n):
            res += a[off + i]
        return res
    r0, r1, r2, r3 = a[off], a[off + 1], a[off + 2], a[off + 3]
    r4, r5, r6, r7 = a[off + 4], a[off + 5], a[off + 6], a[off + 7]
    i = 8
    while i < n - (n % 8):
        r0 += a[off + i]
        r1 += a[off + i + 1]
        r2 += a[off + i + 2]
        r3 += a[off + i + 3]
        r4 += a[off + i + 4]
        r5 += a[off + i + 5]
        r6 += a[off + i + 6]
        r7 += a[off + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[off + i]
        i += 1
    return res


@njit(**_JIT)
def _pairwise(a, off, n):
    """numpy's pairwise sum of ``a[off:off+n]`` (``np.add.reduce`` along a contiguous axis):
    halves split at a multiple of 8 down to blocks of at most 128. numpy recurses; this
    walks the same tree with an explicit stack (a recursive function breaks numba's cache)."""
    if n <= 128:
        return _pairwise_leaf(a, off, n)
    so = np.empty(64, np.int64)
    sn = np.empty(64, np.int64)
    sv = np.empty(64)
    ss = np.zeros(64, np.int64)  # 0: waiting for the left half, 1: for the right half
    top = 0
    so[0] = off
    sn[0] = n
    v = 0.0
    while True:
        o, m = so[top], sn[top]
        if m > 128:  # first visit of a split: its left half first
            n2 = m // 2
            n2 -= n2 % 8
            ss[top] = 0
            top += 1
            so[top] = o
            sn[top] = n2
            continue
        v = _pairwise_leaf(a, o, m)
        top -= 1
        while top >= 0:  # hand the value up
            if ss[top] == 0:  # a left half: now the right one
                sv[top] = v
                ss[top] = 1
                n2 = sn[top] // 2
                n2 -= n2 % 8
                o2, m2 = so[top] + n2, sn[top] - n2
                top += 1
                so[top] = o2
                sn[top] = m2
                break
            v = sv[top] + v
            top -= 1
        if top < 0:
            return v


@njit(**_JIT)
def _nanmax(a, n):
    """``np.max`` of ``a[:n]``: NaN if any element is NaN."""
    m = a[0]
    for i in range(1, n):
        v = a[i]
        if v > m or v != v:
            m = v
    return m


@njit(**_JIT)
def _argmax(a, n):
    """``np.argmax`` of ``a[:n]``: the first maximum, or the first NaN."""
    best = 0
    vb = a[0]
    if vb != vb:
        return 0
    for i in range(1, n):
        v = a[i]
        if v != v:
            return i
        if v > vb:
            best = i
            vb = v
    return best


# --------------------------------------------------------------------------------------
# one row of a matrix product, summed as OpenBLAS sums it
# --------------------------------------------------------------------------------------
# Matrices are flat C-order (k, p) arrays: element [r, i] is M[r * p + i]. ``trans``: the
# reference's matrix is Fortran-ordered, so numpy asks BLAS for a transposed operand.

@njit(**_JIT)
def _fma_chain(x, M, k, p, out, hi):
    """``out[i] = sum_r x[r] M[r, i]`` for ``i < hi`` as one FMA chain along r from 0 (the
    GEMM kernels). Columns in blocks of 8 / 4 / 1 with the accumulators in registers: the
    same operations on each element as a plain loop, without a store and a load per term."""
    i = 0
    while i + 8 <= hi:
        c0 = c1 = c2 = c3 = c4 = c5 = c6 = c7 = 0.0
        for r in range(k):
            xr = x[r]
            b = r * p + i
            c0 = _fma(M[b], xr, c0)
            c1 = _fma(M[b + 1], xr, c1)
            c2 = _fma(M[b + 2], xr, c2)
            c3 = _fma(M[b + 3], xr, c3)
            c4 = _fma(M[b + 4], xr, c4)
            c5 = _fma(M[b + 5], xr, c5)
            c6 = _fma(M[b + 6], xr, c6)
            c7 = _fma(M[b + 7], xr, c7)
        out[i] = c0
        out[i + 1] = c1
        out[i + 2] = c2
        out[i + 3] = c3
        out[i + 4] = c4
        out[i + 5] = c5
        out[i + 6] = c6
        out[i + 7] = c7
        i += 8
    while i + 4 <= hi:
        c0 = c1 = c2 = c3 = 0.0
        for r in range(k):
            xr = x[r]
            b = r * p + i
            c0 = _fma(M[b], xr, c0)
            c1 = _fma(M[b + 1], xr, c1)
            c2 = _fma(M[b + 2], xr, c2)
            c3 = _fma(M[b + 3], xr, c3)
        out[i] = c0
        out[i + 1] = c1
        out[i + 2] = c2
        out[i + 3] = c3
        i += 4
    while i < hi:
        c0 = 0.0
        for r in range(k):
            c0 = _fma(M[r * p + i], x[r], c0)
        out[i] = c0
        i += 1


@njit(**_JIT)
def _gemv_n(x, M, k, p, out):
    """``out = x @ M`` as OpenBLAS dgemv_n (m = p rows, n = k columns, lda = p) sums it:
    numpy's path for one row times a C-ordered matrix, and for ``GMR.mix``."""
    m4 = p & ~3
    for i0 in range(0, m4, 4):  # rows four at a time, accumulators in registers
        y0 = y1 = y2 = y3 = 0.0
        r = 0
        while r + 4 <= k:  # the 4-column kernel: y += ((a0 x0 + a1 x1) + a2 x2) + a3 x3, contracted
            x0, x1, x2, x3 = x[r], x[r + 1], x[r + 2], x[r + 3]
            b0, b1, b2, b3 = r * p + i0, (r + 1) * p + i0, (r + 2) * p + i0, (r + 3) * p + i0
            y0 = y0 + _fma(M[b3], x3, _fma(M[b2], x2, _fma(M[b0], x0, M[b1] * x1)))
            y1 = y1 + _fma(M[b3 + 1], x3, _fma(M[b2 + 1], x2, _fma(M[b0 + 1], x0, M[b1 + 1] * x1)))
            y2 = y2 + _fma(M[b3 + 2], x3, _fma(M[b2 + 2], x2, _fma(M[b0 + 2], x0, M[b1 + 2] * x1)))
            y3 = y3 + _fma(M[b3 + 3], x3, _fma(M[b2 + 3], x2, _fma(M[b0 + 3], x0, M[b1 + 3] * x1)))
            r += 4
        if k - r >= 2:  # the 2-column kernel
            x0, x1 = x[r], x[r + 1]
            b0, b1 = r * p + i0, (r + 1) * p + i0
            y0 = y0 + _fma(M[b0], x0, M[b1] * x1)
            y1 = y1 + _fma(M[b0 + 1], x0, M[b1 + 1] * x1)
            y2 = y2 + _fma(M[b0 + 2], x0, M[b1 + 2] * x1)
            y3 = y3 + _fma(M[b0 + 3], x0, M[b1 + 3] * x1)
            r += 2
        if k - r >= 1:  # the 1-column kernel (multiply, then add)
            x0 = x[r]
            b0 = r * p + i0
            y0 = y0 + M[b0] * x0
            y1 = y1 + M[b0 + 1] * x0
            y2 = y2 + M[b0 + 2] * x0
            y3 = y3 + M[b0 + 3] * x0
        out[i0] = y0
        out[i0 + 1] = y1
        out[i0 + 2] = y2
        out[i0 + 3] = y3
    m3 = p - m4
    if m3 == 0:
        return
    if m3 == p and m3 >= 2:  # m = lda = 2 or 3: columns two by two
        for i in range(p):
            t = 0.0
            r = 0
            while r + 4 <= k:
                t = t + _fma(M[r * p + i], x[r], M[(r + 1) * p + i] * x[r + 1])
                t = t + _fma(M[(r + 2) * p + i], x[r + 2], M[(r + 3) * p + i] * x[r + 3])
                r += 4
            while r < k:
                t = _fma(M[r * p + i], x[r], t)
                r += 1
            out[i] = t
        return
    for i in range(m4, p):
        t = 0.0
        for r in range(k):
            t = _fma(M[r * p + i], x[r], t)
        out[i] = t


@njit(**_JIT)
def _gemv_t(x, M, k, p, out):
    """``out = x @ M`` as OpenBLAS dgemv_t (m = k rows, n = p columns) sums it: numpy's
    path for one row times a Fortran-ordered matrix."""
    nb = k & ~3
    n4 = p & ~3
    for i in range(p):
        if i < n4:  # 4 lanes of FMAs, then (l0 + l2) + (l1 + l3)
            l0 = l1 = l2 = l3 = 0.0
            for r in range(0, nb, 4):
                l0 = _fma(M[r * p + i], x[r], l0)
                l1 = _fma(M[(r + 1) * p + i], x[r + 1], l1)
                l2 = _fma(M[(r + 2) * p + i], x[r + 2], l2)
                l3 = _fma(M[(r + 3) * p + i], x[r + 3], l3)
            y = (l0 + l2) + (l1 + l3)
        elif i < (p & ~1):  # 2 lanes, multiply then add
            l0 = l1 = 0.0
            for r in range(0, nb, 2):
                l0 = l0 + M[r * p + i] * x[r]
                l1 = l1 + M[(r + 1) * p + i] * x[r + 1]
            y = l0 + l1
        else:  # 4 lanes, multiply then add
            l0 = l1 = l2 = l3 = 0.0
            for r in range(0, nb, 4):
                l0 = l0 + M[r * p + i] * x[r]
                l1 = l1 + M[(r + 1) * p + i] * x[r + 1]
                l2 = l2 + M[(r + 2) * p + i] * x[r + 2]
                l3 = l3 + M[(r + 3) * p + i] * x[r + 3]
            y = (l0 + l2) + (l1 + l3)
        y = 0.0 + y
        m3 = k - nb
        if m3 == 1:
            y = _fma(M[nb * p + i], x[nb], y)
        elif m3 == 2:
            y = y + _fma(M[nb * p + i], x[nb], M[(nb + 1) * p + i] * x[nb + 1])
        elif m3 == 3:
            y = y + _fma(M[(nb + 2) * p + i], x[nb + 2],
                         _fma(M[nb * p + i], x[nb], M[(nb + 1) * p + i] * x[nb + 1]))
        out[i] = y


@njit(**_JIT)
def _vecmat(x, M, k, p, out, trans, j, N):
    """Row ``j`` of an (N, k) @ (k, p) product, ``out[:p] = x[:k] @ M``, summed as numpy
    and OpenBLAS sum it for a block of N rows."""
    if N == 1:  # numpy: vector @ matrix is a GEMV
        if trans:
            _gemv_t(x, M, k, p, out)
        else:
            _gemv_n(x, M, k, p, out)
        return
    m8 = p & ~7
    mm = p - m8
    if trans or mm == 0 or mm > 4 or k < 16 or float(p) * float(N) * float(k) > _SMALL_GEMM_MAX:
        _fma_chain(x, M, k, p, out, p)
        return
    # the small NN kernel: the last mm <= 4 columns in 8 lanes along k, reduced two ways
    _fma_chain(x, M, k, p, out, m8)
    quad = mm == 4 or j < (N & ~3)
    for i in range(m8, p):
        l0 = l1 = l2 = l3 = l4 = l5 = l6 = l7 = 0.0
        r = 0
        while r + 8 <= k:
            l0 = _fma(M[r * p + i], x[r], l0)
            l1 = _fma(M[(r + 1) * p + i], x[r + 1], l1)
            l2 = _fma(M[(r + 2) * p + i], x[r + 2], l2)
            l3 = _fma(M[(r + 3) * p + i], x[r + 3], l3)
            l4 = _fma(M[(r + 4) * p + i], x[r + 4], l4)
            l5 = _fma(M[(r + 5) * p + i], x[r + 5], l5)
            l6 = _fma(M[(r + 6) * p + i], x[r + 6], l6)
            l7 = _fma(M[(r + 7) * p + i], x[r + 7], l7)
            r += 8
        rem = k - r
        if rem > 0:
            l0 = _fma(M[r * p + i], x[r], l0)
        if rem > 1:
            l1 = _fma(M[(r + 1) * p + i], x[r + 1], l1)
        if rem > 2:
            l2 = _fma(M[(r + 2) * p + i], x[r + 2], l2)
        if rem > 3:
            l3 = _fma(M[(r + 3) * p + i], x[r + 3], l3)
        if rem > 4:
            l4 = _fma(M[(r + 4) * p + i], x[r + 4], l4)
        if rem > 5:
            l5 = _fma(M[(r + 5) * p + i], x[r + 5], l5)
        if rem > 6:
            l6 = _fma(M[(r + 6) * p + i], x[r + 6], l6)
        if quad:
            out[i] = ((l0 + l1) + (l2 + l3)) + ((l4 + l5) + (l6 + l7))
        else:
            out[i] = ((l0 + l4) + (l2 + l6)) + ((l1 + l5) + (l3 + l7))


# --------------------------------------------------------------------------------------
# the rules: unnormalised log weights of one start (activation.py's first / step)
# --------------------------------------------------------------------------------------
# Common arguments: ``first`` (the first step), K, ``log_n`` (K,), ``st`` the start's state
# (rows: 0 h, 1 log h, 2 alpha, 3 log alpha; the previous step's), ``jprev`` argmax of the
# previous log alpha, ``prm`` (log_weights, log_startprob, transmat, log_transmat,
# log_penalty, transmat_trans), ``ctx`` (j, N, fexp, flog), ``wk`` scratch (K,) and ``buf``
# (8,), ``a`` (K,) the output. A rule returns True if ``a`` is an exact one-hot (0 / -inf),
# whose normalisation is itself.

@njit(**_JIT)
def _predict(p, K, prm, ctx, wk, buf, out):
    """``out = log(p @ transmat)``: the forward prediction (activation._predict)."""
    _vecmat(p, prm[2], K, K, wk, prm[5], ctx[0], ctx[1])
    _vlog(wk, out, K, ctx[3])


@njit(**_JIT)
def _start(K, log_n, prm, a):
    lsp = prm[1]
    for i in range(K):
        a[i] = lsp[i] + log_n[i]


@njit(**_JIT)
def _gmm(first, K, log_n, st, jprev, prm, ctx, wk, buf, a):
    lw = prm[0]
    for i in range(K):
        a[i] = lw[i] + log_n[i]
    return False


@njit(**_JIT)
def _calinon(first, K, log_n, st, jprev, prm, ctx, wk, buf, a):
    if first:
        _start(K, log_n, prm, a)
        return False
    _predict(st[0], K, prm, ctx, wk, buf, a)
    for i in range(K):
        a[i] = a[i] + log_n[i]
    return False


@njit(**_JIT)
def _hmmr(first, K, log_n, st, jprev, prm, ctx, wk, buf, a):
    star = _argmax(st[3], K)  # the forward variable, already updated this step
    for i in range(K):
        a[i] = -math.inf
    a[star] = 0.0
    return True


@njit(**_JIT)
def _hmmr_fwdstar(first, K, log_n, st, jprev, prm, ctx, wk, buf, a):
    if first:
        _start(K, log_n, prm, a)
        return False
    lt = prm[3]
    for i in range(K):
        a[i] = lt[jprev, i] + log_n[i]
    return False


@njit(**_JIT)
def _hmmr_eq3(first, K, log_n, st, jprev, prm, ctx, wk, buf, a):
    if first:
        _start(K, log_n, prm, a)
        return False
    star = _argmax(st[1], K)
    lt = prm[3]
    for i in range(K):
        a[i] = lt[star, i] + log_n[i]
    return False


@njit(**_JIT)
def _hmmr_maxproduct(first, K, log_n, st, jprev, prm, ctx, wk, buf, a):
    if first:
        _start(K, log_n, prm, a)
        return False
    tm, lt, log_h = prm[2], prm[3], st[1]
    for i in range(K):
        best = -math.inf  # a state no transition leads to
        seen = False
        for j in range(K):  # only transitions a_ji > 0 take part (np.maximum.reduceat)
            if tm[j * K + i] != 0.0:
                v = log_h[j] + lt[j, i]
                if not seen:
                    best = v
                    seen = True
                elif best == best and (v != v or v > best):  # np.maximum: NaN wins
                    best = v
        a[i] = best + log_n[i]
    return False


@njit(**_JIT)
def _bcf(first, K, log_n, st, jprev, prm, ctx, wk, buf, a):
    if first:
        _start(K, log_n, prm, a)
        return False
    _predict(st[0], K, prm, ctx, wk, buf, a)
    star = _argmax(st[1], K)
    pen = prm[4]
    for i in range(K):
        a[i] = (a[i] + log_n[i]) + pen[star, i]
    return False


@njit(**_JIT)
def _rule(code, first, K, log_n, st, jprev, prm, ctx, wk, buf, a):
    """Dispatch on the rule code (RULE_CODES)."""
    if code == _GMM:
        return _gmm(first, K, log_n, st, jprev, prm, ctx, wk, buf, a)
    if code == _CALINON:
        return _calinon(first, K, log_n, st, jprev, prm, ctx, wk, buf, a)
    if code == _HMMR:
        return _hmmr(first, K, log_n, st, jprev, prm, ctx, wk, buf, a)
    if code == _FWDSTAR:
        return _hmmr_fwdstar(first, K, log_n, st, jprev, prm, ctx, wk, buf, a)
    if code == _EQ3:
        return _hmmr_eq3(first, K, log_n, st, jprev, prm, ctx, wk, buf, a)
    if code == _MAXPRODUCT:
        return _hmmr_maxproduct(first, K, log_n, st, jprev, prm, ctx, wk, buf, a)
    return _bcf(first, K, log_n, st, jprev, prm, ctx, wk, buf, a)


@njit(**_JIT)
def _normalise(a, K, log_n, log_weights, h, log_h, e, buf, fexp, flog):
    """rollout._normalise for one start: ``h``, ``log h`` from ``a`` (overwritten); True
    if every weight underflowed and the gmm weights were used."""
    m = _nanmax(a, K)
    bad = not math.isfinite(m)
    if bad:
        for i in range(K):
            a[i] = log_weights[i] + log_n[i]
        m = _nanmax(a, K)
    for i in range(K):
        a[i] = a[i] - m
    _vexp(a, e, K, fexp)
    s = _pairwise(e, 0, K)
    ls = _log1(s, buf, flog)
    for i in range(K):
        h[i] = e[i] / s
        log_h[i] = a[i] - ls
    return bad


# --------------------------------------------------------------------------------------
# the shared loop
# --------------------------------------------------------------------------------------

@njit(**_JIT)
def _run_start(s, code, x0, T, tau, kv, current, use_kp, record_h, block, mats, prm, fexp, flog,
               X, Xd, H, fallback, S, wk, buf):
    """Integrate start ``s`` for T steps (rollout._integrate for one point of its block)."""
    Q, Qt, B, A, bvec, Wc, KP, KPt = mats
    D = x0.shape[1]
    E = D + 1
    K = prm[0].shape[0]
    KD = K * D
    n = x0.shape[0]
    blk0 = (s // block) * block
    j = s - blk0
    N = min(block, n - blk0)
    ctx = (j, N, fexp, flog)
    st = S[0:4]
    h, log_h, alpha, log_alpha = S[0], S[1], S[2], S[3]
    log_n, a, e = S[4], S[5], S[6]
    x1, xdot, vhat, vin, dd, pull, xx, Y = wk[0], wk[1], wk[2], wk[3], wk[4], wk[5], wk[6], wk[7]
    forward = code == _HMMR or code == _FWDSTAR
    for d in range(D):
        x1[d] = x0[s, d]
        xdot[d] = 0.0
    x1[D] = 1.0
    count = 0
    jprev = 0
    for t in range(T):
        for d in range(D):
            X[t, s, d] = x1[d]
            Xd[t, s, d] = xdot[d]
        # log N_i(x): vec(x1 x1^T) @ Q
        for p in range(E):
            for q in range(E):
                xx[p * E + q] = x1[p] * x1[q]
        _vecmat(xx, Q, E * E, K, log_n, Qt, j, N)
        first = t == 0
        bad_alpha = False
        if forward:
            if first:
                _start(K, log_n, prm, a)
            else:
                jprev = _argmax(log_alpha, K)
                _predict(alpha, K, prm, ctx, e, buf, a)
                for i in range(K):
                    a[i] = a[i] + log_n[i]
            bad_alpha = _normalise(a, K, log_n, prm[0], alpha, log_alpha, e, buf, fexp, flog)
        onehot = _rule(code, first, K, log_n, st, jprev, prm, ctx, e, buf, a)
        if onehot:  # exp(0) = 1, exp(-inf) = 0, log 1 = 0: the normalisation is the identity
            for i in range(K):
                h[i] = 1.0 if a[i] == 0.0 else 0.0
                log_h[i] = a[i]
            bad = False
        else:
            bad = _normalise(a, K, log_n, prm[0], h, log_h, e, buf, fexp, flog)
        if bad or bad_alpha:
            count += 1
        if record_h:
            for i in range(K):
                H[t, s, i] = h[i]
        # v_hat = mix(h, x1 @ B)
        _vecmat(x1, B, E, KD, Y, False, j, N)
        _gemv_n(h, Y, K, D, vhat)
        for d in range(D):
            vin[d] = xdot[d] if current else vhat[d]
        # d = mix(h, v @ A + b) - x
        _vecmat(vin, A, D, KD, Y, False, j, N)
        for i in range(KD):
            Y[i] = Y[i] + bvec[i]
        _gemv_n(h, Y, K, D, dd)
        for d in range(D):
            dd[d] = dd[d] - x1[d]
        if use_kp:
            _vecmat(dd, KP, D, D, pull, KPt, j, N)
        else:
            _vecmat(dd, Wc, D, KD, Y, False, j, N)
            _gemv_n(h, Y, K, D, pull)
        for d in range(D):
            xdd = (vhat[d] - xdot[d]) * kv + pull[d]
            xdot[d] = xdot[d] + tau * xdd
            x1[d] += tau * xdot[d]
    fallback[s] += count


@njit(**_JIT)
def _run_chunk(c0, c1, code, x0, T, tau, kv, current, use_kp, record_h, block, mats, prm, fexp, flog,
               X, Xd, H, fallback):
    D = x0.shape[1]
    K = prm[0].shape[0]
    L = max(8 * ((K + 7) // 8), (D + 1) * (D + 1), K * D, 8)
    S0 = np.zeros((7, L))
    wk0 = np.zeros((8, L))
    buf0 = np.zeros(8)
    S, wk, buf = _unmanaged(S0), _unmanaged(wk0), _unmanaged(buf0)
    Q, Qt, B, A, bvec, Wc, KP, KPt = mats
    um = (_unmanaged(Q), Qt, _unmanaged(B), _unmanaged(A), _unmanaged(bvec), _unmanaged(Wc), _unmanaged(KP), KPt)
    up = (_unmanaged(prm[0]), _unmanaged(prm[1]), _unmanaged(prm[2]), _unmanaged(prm[3]), _unmanaged(prm[4]),
          prm[5])
    x0u, Xu, Xdu, Hu, fbu = _unmanaged(x0), _unmanaged(X), _unmanaged(Xd), _unmanaged(H), _unmanaged(fallback)
    for s in range(c0, c1):
        _run_start(s, code, x0u, T, tau, kv, current, use_kp, record_h, block, um, up, fexp, flog,
                   Xu, Xdu, Hu, fbu, S, wk, buf)


@njit(**_JIT)
def _run_serial(code, x0, T, tau, kv, current, use_kp, record_h, block, mats, prm, fexp, flog, X, Xd, H, fallback):
    _run_chunk(0, x0.shape[0], code, x0, T, tau, kv, current, use_kp, record_h, block, mats, prm, fexp, flog,
               X, Xd, H, fallback)


@njit(parallel=True, **_JIT)
def _run_parallel(code, x0, T, tau, kv, current, use_kp, record_h, block, mats, prm, fexp, flog, X, Xd, H,
                  fallback, n_chunks):
    n = x0.shape[0]
    for c in prange(n_chunks):  # starts are independent: the result does not depend on the split
        _run_chunk(c * n // n_chunks, (c + 1) * n // n_chunks, code, x0, T, tau, kv, current, use_kp, record_h,
                   block, mats, prm, fexp, flog, X, Xd, H, fallback)


# --------------------------------------------------------------------------------------
# numpy's exp / log: SVML through numpy's exports, or the C library
# --------------------------------------------------------------------------------------

@njit(**_JIT)
def _apply(x, fn, is_exp):
    n = x.shape[0]
    out = np.empty((n + 7) & ~7)
    if is_exp:
        _vexp(x, out, n, fn)
    else:
        _vlog(x, out, n, fn)
    return out[:n]


_TRANS: tuple[int, int, str] | None = None
_TRANS_LOCK = threading.Lock()


def _svml_addresses() -> tuple[int, int]:
    """Addresses of ``__svml_exp8_ha`` / ``__svml_log8_ha`` in numpy's extension module,
    if numpy dispatches exp / log to them on this CPU (else 0, 0)."""
    try:
        from numpy._core import _multiarray_umath as mu
        if not mu.__cpu_features__.get("AVX512_SKX", False):
            return 0, 0
        lib = ctypes.CDLL(mu.__file__)
        return (ctypes.cast(lib.__svml_exp8_ha, ctypes.c_void_p).value or 0,
                ctypes.cast(lib.__svml_log8_ha, ctypes.c_void_p).value or 0)
    except (ImportError, OSError, AttributeError):
        return 0, 0


def _probe_values() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(12345)
    ex = np.concatenate([-rng.exponential(40.0, 4000), rng.uniform(-1, 1, 1000), -np.logspace(-300, 2.9, 200),
                         [0.0, -0.0, -np.inf, -708.4, -745.2, -800.0, 1.0, 700.0]])
    lg = np.concatenate([rng.exponential(1.0, 4000), rng.uniform(0.9, 1.1, 1000), np.logspace(-320, 300, 300),
                         [0.0, 1.0, 5e-324, 2.2e-308, 1e-310]])
    return ex, lg


def transcendentals() -> tuple[int, int, str]:
    """``(exp address, log address, source)`` used by the kernel: ``"svml"`` (numpy's own
    SVML functions, identical to ``np.exp`` / ``np.log``), ``"libm"`` if the C library
    matches numpy, or ``"libm (differs from numpy)"``. Checked once, at the first use."""
    global _TRANS
    if _TRANS is None:
        with _TRANS_LOCK:
            if _TRANS is None:
                ex, lg = _probe_values()
                with np.errstate(all="ignore"):
                    ref_e, ref_l = np.exp(ex), np.log(lg)

                def same(fe, fl):
                    return (np.array_equal(_apply(ex, fe, True), ref_e, equal_nan=True)
                            and np.array_equal(_apply(lg, fl, False), ref_l, equal_nan=True))

                fe, fl = _svml_addresses()
                if fe and fl and same(fe, fl):
                    _TRANS = (fe, fl, "svml")
                elif same(0, 0):
                    _TRANS = (0, 0, "libm")
                else:
                    _TRANS = (0, 0, "libm (differs from numpy)")
    return _TRANS


# --------------------------------------------------------------------------------------
# public entry points
# --------------------------------------------------------------------------------------

def _canonical(M: np.ndarray) -> tuple[np.ndarray, bool]:
    """A matrix as a flat C-order copy and whether numpy hands it to BLAS transposed
    (Fortran order)."""
    M = np.asarray(M, dtype=float)
    trans = bool(M.flags.f_contiguous and not M.flags.c_contiguous)
    return np.ascontiguousarray(M).ravel(), trans


def integrate_compiled(gmr, rule, x, n_steps, tau, KP, current, record_h, *, block: int | None = None,
                       parallel: bool = False):
    """``rollout._integrate`` for one rule without the acceleration model, compiled.

    Parameters
    ----------
    gmr : GMR
        The regression (``model.regression(kp_min, kp_max)``).
    rule : ActivationRule
        An instance of one of the shipped rule classes (:func:`supports`).
    x : ndarray, shape (n, D)
        Start points (unshifted).
    n_steps : int
    tau : float
    KP : ndarray (D, D) or None
        Constant stiffness, or None for the adaptive one.
    current : bool
        Condition the desired position on the current velocity (else the estimated one).
    record_h : bool
    block : int, optional
        The reference's blocks of starts (numpy's BLAS calls depend on the block; 512 for
        ``rollout``); default: one block, as ``_integrate(x, ...)``. The numbers are the
        same to rounding whatever the block, identical for the reference's block.
    parallel : bool
        Spread the starts over numba's threads (each start is independent, so the result
        is the same).

    Returns
    -------
    X, Xd : ndarray (T, n, D)
        Positions (minus ``gmr.origin``) and velocities, as ``_integrate`` writes them.
    H : ndarray (T, n, K) or None
    fallback : ndarray (n,) int64
        Steps where the weights or the forward variable fell back to the gmm weights.
    """
    if not supports(rule):
        raise ModelError(f"integrate_compiled: rule {type(rule).__name__} is not compiled; use the numpy loop")
    x = np.asarray(x, dtype=float)
    D = len(gmr.origin)
    if x.ndim != 2 or x.shape[1] != D:
        raise DataError(f"start points: expected shape (n, {D}), got {x.shape}")
    if isinstance(n_steps, bool) or not isinstance(n_steps, (int, np.integer)) or n_steps < 1:
        raise DataError(f"n_steps must be an integer >= 1, got {n_steps!r}")
    n, T = len(x), int(n_steps)
    K = len(rule.log_weights)
    block = n if block is None else int(block)
    if block < 1:
        raise DataError(f"block must be >= 1, got {block}")
    tau = float(tau)
    kv = 1.0 / tau
    Qf, Qt = _canonical(gmr.Q)
    Bf, _ = _canonical(gmr.B)
    Af, _ = _canonical(gmr.A)
    Wf, _ = _canonical(gmr.Wcat)
    bf = np.ascontiguousarray(gmr.b, dtype=float).ravel()
    use_kp = KP is not None
    KPf, KPt = _canonical(KP) if use_kp else (np.zeros(D * D), False)
    if use_kp and KPf.size != D * D:
        raise DataError(f"KP: expected shape ({D}, {D}), got {np.shape(KP)}")
    mats = (Qf, Qt, Bf, Af, bf, Wf, KPf, KPt)
    tm, tm_t = _canonical(rule.transmat)
    pen = getattr(rule, "log_penalty", None)
    prm = (np.ascontiguousarray(rule.log_weights, dtype=float),
           np.ascontiguousarray(rule.log_startprob, dtype=float),
           tm,
           np.ascontiguousarray(rule.log_transmat, dtype=float),
           np.ascontiguousarray(pen if pen is not None else np.zeros((K, K)), dtype=float),
           tm_t)
    fexp, flog, _ = transcendentals()
    x0 = np.ascontiguousarray(x - gmr.origin)
    X = np.empty((T, n, D))
    Xd = np.empty((T, n, D))
    H = np.empty((T, n, K)) if record_h else np.empty((1, 1, 1))
    fallback = np.zeros(n, dtype=np.int64)
    args = (RULE_CODES[type(rule)], x0, T, tau, kv, bool(current), use_kp, bool(record_h), block, mats, prm,
            fexp, flog, X, Xd, H, fallback)
    if parallel and n > 1:
        _run_parallel(*args, min(n, 8 * get_num_threads()))
    else:
        _run_serial(*args)
    return X, Xd, (H if record_h else None), fallback


@njit(**_JIT)
def _dtw(a, b):
    n, D = a.shape
    m = b.shape[0]
    prev = np.full(m + 1, np.inf)  # acc row i-1; acc[0, 0] = 0
    plen = np.zeros(m + 1)
    cur = np.empty(m + 1)
    clen = np.empty(m + 1)
    sq = np.empty(D)
    prev[0] = 0.0
    for i in range(1, n + 1):
        cur[0] = np.inf
        clen[0] = 0.0
        for j in range(1, m + 1):
            for d in range(D):
                diff = a[i - 1, d] - b[j - 1, d]
                sq[d] = diff * diff
            c = _pairwise(sq, 0, D)
            d0, d1, d2 = prev[j - 1], prev[j], cur[j - 1]  # diagonal, up, left
            # np.argmin over [diag, up, left]: the first NaN, else the first minimum
            if d0 != d0:
                k = 0
            elif d1 != d1:
                k = 1
            elif d2 != d2:
                k = 2
            else:
                k = 0
                v = d0
                if d1 < v:
                    k = 1
                    v = d1
                if d2 < v:
                    k = 2
            if k == 0:
                cur[j] = c + d0
                clen[j] = plen[j - 1] + 1.0
            elif k == 1:
                cur[j] = c + d1
                clen[j] = plen[j] + 1.0
            else:
                cur[j] = c + d2
                clen[j] = clen[j - 1] + 1.0
        prev, cur = cur, prev
        plen, clen = clen, plen
    return math.sqrt(prev[m] / plen[m])


def dtw_rms_compiled(a, b) -> float:
    """:func:`hmmr_bullet.core.metrics.dtw_rms`, compiled: the RMS error along the DTW
    alignment of ``a`` (n, D) and ``b`` (m, D), the same number (same cost, same ties:
    diagonal, then up, then left)."""
    a = np.ascontiguousarray(a, dtype=float)
    b = np.ascontiguousarray(b, dtype=float)
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1]:
        raise ValueError(f"dtw_rms_compiled: expected (n, D) and (m, D), got {a.shape} and {b.shape}")
    if len(a) == 0 or len(b) == 0:
        raise ValueError("dtw_rms_compiled: empty trajectory")
    return float(_dtw(a, b))
