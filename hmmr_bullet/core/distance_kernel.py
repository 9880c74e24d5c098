"""DTW (metric M2) and nearest-point distances (the type a run follows), compiled with numba.

The numpy and k-d tree versions in :mod:`hmmr_bullet.core.metrics` are the references the
tests compare these with. ``cache=True``: compiled at the first call after an install (the
Makefile's install step, :func:`hmmr_bullet.core.kernel.main`, warms this module too), then loaded.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# IEEE semantics as numpy's (no exceptions, no fast-math), as in the rollout loop
_JIT = dict(cache=True, nogil=True, error_model="numpy")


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
    transposed), whose columns are cut into chunks ``bounds[c]:bounds[c+1]`` of centre
    ``centres[c]`` and radius ``radii[c]``.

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


def warm() -> None:
    """Compile (or load from the cache) both functions."""
    a = np.arange(6.0).reshape(3, 2)
    dtw_rms(a, a)
    nearest_distance(a, a)
