"""The stages of one step of the compiled rollout loop, for a block of ``w`` starts, and the
arrays they work in (docs/algorithm.md section 4): the log densities of the position
(:func:`log_density`), the forward variable for rules that carry one (:func:`forward_variable`),
the normalisation of weights with the ``gmm`` fallback (:func:`normalise`), the GMR mix of the
per-state matrices (:func:`mix`, :func:`mix_saturated`), the regression (:func:`regress`) and the
controller with its semi-implicit Euler step (:func:`control_step`).

:mod:`hmmr_bullet.core.kernel` assembles them into the loop. They are compiled into the loop's
cached entries, not cached on their own: numba would check only this file's time stamp, so a
cached stage would keep an old copy of a block it calls (the kernel's cache salt covers this
file).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from . import blocks
from .blocks import JIT, TINY, argmax, column_max, exp, log, predict, prior

# The stages, the rule calls and the loop over steps only read and write arrays they are handed,
# so they are compiled without numba's reference counting: with it, each call increfs and
# decrefs every array it passes (an atomic operation each, on every call of every step), which
# numba's pruning pass does not remove across calls. Only the allocation of the scratch
# (:func:`new_scratch`, called by ``run``) and the entries keep it. The stages are not inlined by
# numba (``inline="always"``): that copies a stage's IR into every call site, once per build,
# which lengthened the compile far more than it sped up a step (docs/performance.md has both);
# the small blocks they call (exp, log) still are.
STAGE = dict(JIT, _nrt=False)


class Control(NamedTuple):
    """The controller: time step, adaptive or constant stiffness ``KP`` (D, D), which
    velocity the desired position is conditioned on, and the box ``[lo, hi]`` (shifted) the
    path may not leave (``bounded``)."""

    tau: float
    adaptive: bool
    current: bool
    KP: np.ndarray
    bounded: bool
    lo: np.ndarray
    hi: np.ndarray


class Model(NamedTuple):
    """The fitted states as the loop reads them: ``Q`` the quadratic forms of the log
    densities over the upper triangle of ``x1 x1^T`` (``GMR.Q_upper``), ``P`` the per-state
    regression matrices ``[B | A; b | W]`` (``GMR.per_state``), the rule's arrays, and for the
    saturation of the regression the states' ``log N_k(mu_k)`` (K,), mean velocities (K, D)
    and the radius."""

    Q: np.ndarray
    P: np.ndarray
    R: blocks.RuleArrays
    log_norm: np.ndarray
    mu_v: np.ndarray
    radius: float


class Rule(NamedTuple):
    """A rule as the loop runs it: the dispatch codes of its two twins and its flags."""

    first: int
    step: int
    forward: bool
    one_hot: bool


class Out(NamedTuple):
    """What the loop writes: positions and velocities (N, T, D), weights (N, T, K) when
    ``H`` has T rows, the fallback counts and the steps stopped on the bound (N,)."""

    X: np.ndarray
    Xd: np.ndarray
    H: np.ndarray
    fallback: np.ndarray
    stopped: np.ndarray


# --- the stages of one step, for a block of w starts ---

@njit(**STAGE)
def log_density(x1, Q, ln, c, w):
    """``ln[k] = log N_k(x)`` = vec(x1 x1^T) . Q[:, k] over the upper triangle (Q symmetric)."""
    D = x1.shape[0] - 1
    K = ln.shape[0]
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


@njit(**STAGE)
def normalise(a, ln, log_w, h, log_h, m, s, w, bad):
    """``h``, ``log h`` from unnormalised log weights ``a`` by log-sum-exp (``a`` is
    overwritten); a column where every weight underflowed gets the gmm weights, and
    ``bad[b]`` says it did. ``m``, ``s`` are scratch."""
    K = a.shape[0]
    column_max(a, w, m)
    any_bad = False
    for b in range(w):
        bad[b] = not (abs(m[b]) < np.inf)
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
            live |= a[i, b] != -np.inf
        if live:
            for b in range(w):
                h[i, b] = exp(a[i, b])
                s[b] += h[i, b]
        else:  # exp(-inf) = 0 in every lane, and s + 0 = s
            for b in range(w):
                h[i, b] = 0.0
    for i in range(K):
        for b in range(w):
            h[i, b] /= s[b]
    for b in range(w):
        s[b] = log(s[b])
    for i in range(K):
        for b in range(w):
            log_h[i, b] = a[i, b] - s[b]


@njit(**STAGE)
def forward_variable(t, ln, R, a, alpha, log_alpha, star_prev, m, s, bad_alpha, w):
    """The forward variable ``alpha_t ~ (alpha_{t-1} A) N(x_t)`` (``pi N(x_1)`` at the first
    step), normalised with the fallback into ``bad_alpha``; ``star_prev`` is the argmax of the
    previous one. (Stages take the arrays they use, not the scratch tuple: a tuple of twenty
    arrays passed to every call is hundreds of scalars.)"""
    if t > 0:
        argmax(log_alpha, w, star_prev, m)
        predict(a, ln, alpha, R.transmat, w)
    else:
        prior(a, ln, R.log_pi, w)
    normalise(a, ln, R.log_w, alpha, log_alpha, m, s, w, bad_alpha)


@njit(**STAGE)
def set_one_hot(star, h, log_h, w):
    """``h`` one-hot on ``star[b]`` in each lane, with its exact logs: no K exps to take."""
    for k in range(h.shape[0]):
        for b in range(w):
            h[k, b] = 0.0
            log_h[k, b] = -np.inf
    for b in range(w):
        h[star[b], b] = 1.0
        log_h[star[b], b] = 0.0


@njit(**STAGE)
def live_weights(h, k, c, w):
    """``c[b]`` = state k's weight in lane b, subnormal weights as 0 (see :func:`mix`); True if
    any lane's is nonzero."""
    nz = False
    for b in range(w):
        v = h[k, b]
        v = 0.0 if v < TINY else v  # NaN passes
        c[b] = v
        nz |= v != 0.0
    return nz


@njit(**STAGE)
def mix(h, P, M, one_hot, star, c, w):
    """``M = sum_k h_k P_k`` (GMR is linear in the per-state matrices: mix first, then
    multiply once). A one-hot rule copies one state's matrices (``0 + 1 * P_j``, as the sum
    would give). Otherwise a state at weight 0 in every lane is skipped (a zero adds +-0,
    which changes no sum), and subnormal weights count as 0: a subnormal operand costs a
    microcode assist on x86, and a dropped term is below 2^-1022 |P| in absolute terms."""
    L = P.shape[1]
    if one_hot:
        for b in range(w):
            j = star[b]
            for i in range(L):
                M[i, b] = 0.0 + P[j, i]
        return
    for i in range(L):
        for b in range(w):
            M[i, b] = 0.0
    for k in range(h.shape[0]):
        if not live_weights(h, k, c, w):
            continue
        for i in range(L):
            pk = P[k, i]
            for b in range(w):
                M[i, b] += c[b] * pk


@njit(**STAGE)
def saturation(ln, h, log_norm, radius, sat, w):
    """``sat[k, b] = min(1, radius / m)``, ``m`` the Mahalanobis distance of lane b from state
    k (``m^2 = -2 (ln - log_norm)``), for the states the mix uses (weight >= TINY; 1 for the
    others, whose terms the mix drops). True if any factor is below 1."""
    r2 = radius * radius
    any_sat = False
    for k in range(ln.shape[0]):
        for b in range(w):
            m2 = -2.0 * (ln[k, b] - log_norm[k])
            if m2 > r2 and h[k, b] >= TINY:
                sat[k, b] = radius / np.sqrt(m2)
                any_sat = True
            else:
                sat[k, b] = 1.0
    return any_sat


@njit(**STAGE)
def mix_saturated(h, sat, P, mu_v, M, one_hot, star, c, c2, w):
    """:func:`mix` with each state's regression term scaled by ``sat``: the rows of ``B`` are
    mixed by ``h sat``, the others by ``h``, and ``h (1 - sat) mu_v`` is added to the constant
    row of ``B`` (``v_k = mu_v + s_k (x1 B_k - mu_v)``, :meth:`GMR.velocity_h`)."""
    L = P.shape[1]
    D = mu_v.shape[1]
    LB = (D + 1) * D  # the rows of B; its constant row starts at D * D
    if one_hot:
        for b in range(w):
            j = star[b]
            sj = sat[j, b]
            for i in range(LB):
                M[i, b] = 0.0 + sj * P[j, i]
            for i in range(LB, L):
                M[i, b] = 0.0 + P[j, i]
            for e in range(D):
                M[D * D + e, b] += (1.0 - sj) * mu_v[j, e]
        return
    for i in range(L):
        for b in range(w):
            M[i, b] = 0.0
    for k in range(h.shape[0]):
        if not live_weights(h, k, c, w):
            continue
        for b in range(w):
            c2[b] = c[b] * sat[k, b]
        for i in range(LB):
            pk = P[k, i]
            for b in range(w):
                M[i, b] += c2[b] * pk
        for i in range(LB, L):
            pk = P[k, i]
            for b in range(w):
                M[i, b] += c[b] * pk
        for e in range(D):
            mv = mu_v[k, e]
            for b in range(w):
                M[D * D + e, b] += (c[b] - c2[b]) * mv


@njit(**STAGE)
def regress(x1, xd, M, current, v_hat, x_hat, c, w):
    """``v_hat = x1 B_mix``; ``x_hat = [v, 1] [A; b]mix`` with ``v = v_hat`` (this paper) or
    the current velocity (Calinon 2010). Rows of ``M``: ``B`` (D+1, D), then ``[A; b]``."""
    D = xd.shape[0]
    oA = (D + 1) * D
    for e in range(D):
        for b in range(w):
            c[b] = 0.0
        for r in range(D + 1):
            for b in range(w):
                c[b] += x1[r, b] * M[r * D + e, b]
        for b in range(w):
            v_hat[e, b] = c[b]
    for e in range(D):
        for b in range(w):
            c[b] = M[oA + D * D + e, b]
        for r in range(D):
            for b in range(w):
                c[b] += (xd[r, b] if current else v_hat[r, b]) * M[oA + r * D + e, b]
        for b in range(w):
            x_hat[e, b] = c[b]


@njit(**STAGE)
def control_step(x1, xd, M, C, v_hat, x_hat, d, xdd, c, stopped, w):
    """``xddot = (v_hat - xdot) K^V + K^P (x_hat - x)``, ``K^V = 1 / tau``, with ``K^P`` the
    mixed ``W`` (adaptive) or the constant; then ``xdot += tau xddot``, ``x += tau xdot``,
    stopped on the box when ``C.bounded`` (:func:`stop_at_bound`; ``stopped`` says where)."""
    D = xd.shape[0]
    oW = 2 * (D + 1) * D  # the offset of W in a row of P
    kv = 1.0 / C.tau
    for r in range(D):
        for b in range(w):
            d[r, b] = x_hat[r, b] - x1[r, b]
    for e in range(D):
        for b in range(w):
            c[b] = 0.0
        for r in range(D):
            for b in range(w):
                c[b] += d[r, b] * (M[oW + r * D + e, b] if C.adaptive else C.KP[r, e])
        for b in range(w):
            xdd[e, b] = (v_hat[e, b] - xd[e, b]) * kv + c[b]
    if not C.bounded:
        for r in range(D):
            for b in range(w):
                xd[r, b] = xd[r, b] + C.tau * xdd[r, b]
                x1[r, b] += C.tau * xd[r, b]
        return
    for r in range(D):
        for b in range(w):
            xd[r, b] = xd[r, b] + C.tau * xdd[r, b]
            d[r, b] = x1[r, b] + C.tau * xd[r, b]  # the position after the step
    stop_at_bound(x1, xd, d, C.lo, C.hi, stopped, w)


@njit(**STAGE)
def stop_at_bound(x1, xd, new, lo, hi, stopped, w):
    """``x1 = new`` in every lane, unless the step takes the lane farther from the box
    ``[lo, hi]``: then from inside it stops on the box and the velocity across it is dropped;
    from outside (a start beyond it) it stays, its velocity dropped; ``stopped[b]`` says it did
    (:func:`hmmr_bullet.core.rollout._stop_at_bound`)."""
    D = xd.shape[0]
    out = False
    for r in range(D):
        for b in range(w):
            out |= (new[r, b] < lo[r]) | (new[r, b] > hi[r])
    if not out:  # the common case: no lane leaves the box
        for r in range(D):
            for b in range(w):
                x1[r, b] = new[r, b]
        for b in range(w):
            stopped[b] = False
        return
    for b in range(w):
        gone_new = 0.0
        gone_old = 0.0
        for r in range(D):
            g = new[r, b] - min(max(new[r, b], lo[r]), hi[r])
            gone_new += g * g
            g = x1[r, b] - min(max(x1[r, b], lo[r]), hi[r])
            gone_old += g * g
        stopped[b] = gone_new > gone_old
        if not stopped[b]:
            for r in range(D):
                x1[r, b] = new[r, b]
        elif gone_old == 0.0:  # inside: onto the box, the velocity across it dropped
            for r in range(D):
                kept = min(max(new[r, b], lo[r]), hi[r])
                if kept != new[r, b]:
                    xd[r, b] = 0.0
                x1[r, b] = kept
        else:  # outside: a step may not take it farther
            for r in range(D):
                xd[r, b] = 0.0


class Scratch(NamedTuple):
    """Per-block working arrays, ``(rows, lanes)`` (see :func:`new_scratch`)."""

    x1: np.ndarray
    xd: np.ndarray
    ln: np.ndarray
    a: np.ndarray
    h: np.ndarray
    log_h: np.ndarray
    alpha: np.ndarray
    log_alpha: np.ndarray
    M: np.ndarray
    v_hat: np.ndarray
    x_hat: np.ndarray
    d: np.ndarray
    xdd: np.ndarray
    c: np.ndarray
    m: np.ndarray
    s: np.ndarray
    star: np.ndarray
    star_prev: np.ndarray
    bad: np.ndarray
    bad_alpha: np.ndarray
    sat: np.ndarray
    c2: np.ndarray
    stopped: np.ndarray


@njit(**JIT)
def new_scratch(D, K, L, w):
    e2 = lambda r: np.empty((r, w))  # noqa: E731
    return Scratch(e2(D + 1), e2(D), e2(K), e2(K), e2(K), e2(K), e2(K), e2(K), e2(L), e2(D), e2(D), e2(D), e2(D),
                    np.empty(w), np.empty(w), np.empty(w), np.zeros(w, dtype=np.int64),
                    np.zeros(w, dtype=np.int64), np.zeros(w, dtype=np.bool_), np.zeros(w, dtype=np.bool_),
                    e2(K), np.empty(w), np.zeros(w, dtype=np.bool_))


def tick_sizes(D: int, K: int, L: int) -> tuple[int, int, int]:
    """How many floats, ints and bools the one-lane scratch of :func:`new_scratch` holds."""
    return 6 * D + 7 * K + L + 5, 2, 3


@njit(**STAGE)
def scratch_views(f, i, b, D, K, L):
    """The one-lane scratch of :func:`new_scratch` as views into three flat buffers (floats,
    ints, bools; sizes :func:`tick_sizes`), in its fields' order: a tick's call then unboxes
    three arrays, not the scratch's two dozen."""
    o = 0
    x1 = f[o:o + D + 1].reshape((D + 1, 1))
    o += D + 1
    xd = f[o:o + D].reshape((D, 1))
    o += D
    ln = f[o:o + K].reshape((K, 1))
    o += K
    a = f[o:o + K].reshape((K, 1))
    o += K
    h = f[o:o + K].reshape((K, 1))
    o += K
    log_h = f[o:o + K].reshape((K, 1))
    o += K
    alpha = f[o:o + K].reshape((K, 1))
    o += K
    log_alpha = f[o:o + K].reshape((K, 1))
    o += K
    M = f[o:o + L].reshape((L, 1))
    o += L
    v_hat = f[o:o + D].reshape((D, 1))
    o += D
    x_hat = f[o:o + D].reshape((D, 1))
    o += D
    d = f[o:o + D].reshape((D, 1))
    o += D
    xdd = f[o:o + D].reshape((D, 1))
    o += D
    c, m, s = f[o:o + 1], f[o + 1:o + 2], f[o + 2:o + 3]
    o += 3
    sat = f[o:o + K].reshape((K, 1))
    o += K
    c2 = f[o:o + 1]
    return Scratch(x1, xd, ln, a, h, log_h, alpha, log_alpha, M, v_hat, x_hat, d, xdd, c, m, s, i[0:1], i[1:2],
                    b[0:1], b[1:2], sat, c2, b[2:3])
