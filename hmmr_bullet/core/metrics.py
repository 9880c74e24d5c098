"""Metrics as plain functions on arrays (docs/algorithm.md section 5).

Calinon 2010's M1-M5 (M4, learning time, and M5, time per step, are measured by the
caller), plus the mode metrics: type followed, switches, decision time, completion and
overcommitting. Trajectories are ``(T, D)`` arrays; noise-free paths ``(M, D)``.
"""

from __future__ import annotations

import numpy as np


def rms(a: np.ndarray, b: np.ndarray) -> float:
    """M1: RMS of the point-wise Euclidean error between two ``(T, D)`` trajectories."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape != b.shape:
        raise ValueError(f"rms: shapes differ, {a.shape} vs {b.shape}")
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=-1))))


def rms_per_coordinate(a: np.ndarray, b: np.ndarray) -> float:
    """RMS over steps *and* coordinates, ``sqrt(mean_t mean_d (a - b)^2)``: :func:`rms` over
    ``sqrt(D)``. The paper's Table 1 (0.0137 m) matches this norm (docs/algorithm.md section 6)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape != b.shape:
        raise ValueError(f"rms_per_coordinate: shapes differ, {a.shape} vs {b.shape}")
    return float(np.sqrt(np.mean((a - b) ** 2)))


def dtw_rms(a: np.ndarray, b: np.ndarray) -> float:
    """M2: RMS error along the dynamic-time-warping alignment of ``a`` (n, D) and ``b`` (m, D).

    Cost is the squared Euclidean distance; the result is ``sqrt(total cost / path length)``,
    so it is comparable with :func:`rms` but free of timing lag. Compiled
    (:func:`hmmr_bullet.core.distance_kernel.dtw_rms`): the recurrence is a chain of
    dependent cells, which numpy can only sweep one anti-diagonal per call; the numpy
    :func:`dtw_rms_reference` is what the tests compare it with.
    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1] or not len(a) or not len(b):
        raise ValueError(f"dtw_rms: expected (n, D) and (m, D) arrays, got {a.shape} and {b.shape}")
    from . import distance_kernel  # numba: imported on first use

    return distance_kernel.dtw_rms(a, b)


def dtw_rms_reference(a: np.ndarray, b: np.ndarray) -> float:
    """:func:`dtw_rms` in numpy (the reference for the compiled one)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    cost = ((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)
    n, m = cost.shape
    acc = np.full((n + 1, m + 1), np.inf)
    length = np.zeros((n + 1, m + 1))
    acc[0, 0] = 0.0
    # Anti-diagonal sweep: cells on one diagonal are independent, so each is one numpy op.
    for d in range(2, n + m + 1):
        i = np.arange(max(1, d - m), min(n, d - 1) + 1)
        j = d - i
        prev = np.stack([acc[i - 1, j - 1], acc[i - 1, j], acc[i, j - 1]])
        plen = np.stack([length[i - 1, j - 1], length[i - 1, j], length[i, j - 1]])
        k = prev.argmin(0)
        cols = np.arange(i.size)
        acc[i, j] = cost[i - 1, j - 1] + prev[k, cols]
        length[i, j] = plen[k, cols] + 1
    return float(np.sqrt(acc[n, m] / length[n, m]))


def mean_jerk(x: np.ndarray, dt: float) -> float:
    """M3: mean norm of the jerk (third finite difference / dt^3) of a ``(T, D)`` trajectory."""
    x = np.asarray(x, float)
    if len(x) < 4:
        return 0.0
    return float(np.linalg.norm(np.diff(x, n=3, axis=0), axis=1).mean() / dt**3)


def nearest_distance(x: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Distance from each point of ``x`` (..., D) to the nearest point of ``path`` (M, D): (...,).

    A decision map queries ~10^5-10^6 points against 1000-point paths: compiled
    (:func:`hmmr_bullet.core.distance_kernel.nearest_distance`, chunks of the path bound the
    search), faster than the k-d tree of :func:`nearest_distance_reference`, which the tests
    compare it with (docs/performance.md).
    """
    from . import distance_kernel  # numba: imported on first use

    x = np.asarray(x, float)
    path = np.asarray(path, float)
    if path.ndim != 2 or not len(path) or x.shape[-1] != path.shape[1]:
        raise ValueError(f"nearest_distance: expected (..., D) points and an (M, D) path, got {x.shape} and "
                         f"{path.shape}")
    return distance_kernel.nearest_distance(x.reshape(-1, x.shape[-1]), path).reshape(x.shape[:-1])


def nearest_distance_reference(x: np.ndarray, path: np.ndarray) -> np.ndarray:
    """:func:`nearest_distance` with a k-d tree (scipy)."""
    from scipy.spatial import cKDTree  # the reference only: the measure itself needs no scipy.spatial

    x = np.asarray(x, float)
    tree = cKDTree(np.asarray(path, float))
    return tree.query(x.reshape(-1, x.shape[-1]))[0].reshape(x.shape[:-1])


def type_distances(x: np.ndarray, paths: list[np.ndarray]) -> np.ndarray:
    """Per-step nearest-point distance to each type's noise-free path: ``(T, n_types)``."""
    return np.stack([nearest_distance(x, p) for p in paths], axis=1)


def types_followed(X: np.ndarray, paths: list[np.ndarray]) -> np.ndarray:
    """:func:`type_followed` for a batch of reproductions ``X`` (N, T, D): (N,) type indices."""
    return mean_distances(X, paths).argmin(axis=1)


def mean_distances(X: np.ndarray, paths: list[np.ndarray]) -> np.ndarray:
    """Mean nearest-point distance of each reproduction ``X`` (N, T, D) to each path: (N, n_types)."""
    return np.stack([nearest_distance(X, p).mean(axis=1) for p in paths], axis=1)


def type_followed(x: np.ndarray, paths: list[np.ndarray], *, distances: np.ndarray | None = None) -> int:
    """Index of the type whose path has the smallest mean nearest-point distance (timing-free).

    ``distances``: :func:`type_distances` of ``x``, if already computed."""
    d = type_distances(x, paths) if distances is None else distances
    return int(d.mean(axis=0).argmin())


def closer_runs(x: np.ndarray, paths: list[np.ndarray], margin: float, min_run: int = 5, *,
                distances: np.ndarray | None = None) -> list[int]:
    """The sequence of types that ``x`` stays closer to, by at least ``margin``, for runs of
    at least ``min_run`` steps.

    Steps within the margin (undecided) are skipped, and blips shorter than ``min_run`` are
    dropped shortest first, merging their neighbours: a long run with a one-step flicker in
    it stays one run, and a short excursion near a crossing does not count as a type.
    """
    d = type_distances(x, paths) if distances is None else distances
    order = np.sort(d, axis=1)
    decided = (order[:, 1] - order[:, 0]) >= margin if d.shape[1] > 1 else np.ones(len(d), bool)
    labels = d.argmin(axis=1)[decided]
    if labels.size == 0:
        return []
    cut = np.flatnonzero(np.diff(labels)) + 1
    runs = [[int(seg[0]), len(seg)] for seg in np.split(labels, cut)]  # [type, length]
    while runs:
        k = min(range(len(runs)), key=lambda i: runs[i][1])
        if runs[k][1] >= min_run:
            break
        del runs[k]
        if 0 < k < len(runs) and runs[k - 1][0] == runs[k][0]:  # neighbours of the blip merge
            runs[k - 1][1] += runs.pop(k)[1]
    return [t for t, _ in runs]


def n_switches(x: np.ndarray, paths: list[np.ndarray], margin: float, min_run: int = 5, *,
               distances: np.ndarray | None = None) -> int:
    """Number of changes of type: runs of ``min_run`` steps closer to one type, then another."""
    return max(len(closer_runs(x, paths, margin, min_run, distances=distances)) - 1, 0)


def type_mass(h: np.ndarray, state_types: np.ndarray) -> np.ndarray:
    """Activation mass per type: ``h`` (T, K) times the state-to-type shares (K, n_types)."""
    return np.asarray(h) @ np.asarray(state_types)


#: The share of the activation one type must hold for the reproduction to have decided
#: (:func:`decision_time`; the ``hmmr_delayed`` rule commits when its forward variable reaches it).
DECISION_MASS = 0.9


def decision_time(h: np.ndarray, state_types: np.ndarray, mass: float = DECISION_MASS) -> int | None:
    """Steps until one type first holds at least ``mass`` of the activation (0 = at once);
    ``None`` if it never does."""
    hit = np.flatnonzero(type_mass(h, state_types).max(axis=1) >= mass)
    return int(hit[0]) if hit.size else None


def completion(x: np.ndarray, goal: np.ndarray) -> float:
    """Distance from the final point of ``x`` to ``goal``."""
    return float(np.linalg.norm(np.asarray(x)[-1] - np.asarray(goal)))


def velocity_jumps(xdot: np.ndarray, mean_speed: float) -> np.ndarray:
    """Per-step velocity change ``|xdot_{t+1} - xdot_t|`` over the mean demo speed: (T-1,)."""
    return np.linalg.norm(np.diff(np.asarray(xdot), axis=0), axis=1) / mean_speed


#: steps from rest not counted by :func:`overcommit`: every method's velocity jumps there, as it leaves the start
OVERCOMMIT_SKIP = 5


def overcommit(xdot: np.ndarray, mean_speed: float, skip: int = OVERCOMMIT_SKIP) -> float:
    """Peak per-step velocity jump after the first ``skip`` steps, over the mean demo speed."""
    if mean_speed <= 0:
        return 0.0
    jumps = velocity_jumps(xdot, mean_speed)[skip:]
    return float(jumps.max()) if jumps.size else 0.0
