"""The features a :class:`~hmmr_bullet.core.model.TrajectoryModel` is fitted on, and the
scale-aware learning around them (docs/algorithm.md section 2): the demonstrations checked and
stacked as ``[position, velocity]`` (:func:`prepare`), each feature's standardisation
(:func:`feature_scale`), the held directions of the positions (:func:`held_directions`) and the
floors and widening of the states' covariances (:func:`floor_covariances`, :func:`widen_along`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import DataError, shown
from ..limits import MAX_COORD, MAX_SAMPLES, MAX_STEPS, MIN_SAMPLES, MIN_TIME_STEP
from .controller import max_time_step
from .velocity import check_time_step, savgol_velocity, savgol_window


@dataclass
class Features:
    """The demonstrations as EM sees them (before standardisation), with how their velocities
    were obtained (``"given"`` or the Savitzky-Golay window)."""

    X: np.ndarray  # (n_samples, 2D)
    lengths: np.ndarray
    phase: np.ndarray  # (n_samples,) normalised time in [0, 1] within its demonstration
    labels: np.ndarray | None  # (n_samples,) type index per sample
    velocities: str


def check_samples(X, width: int, what: str, *, one_ok: bool = False, bound=MAX_COORD) -> np.ndarray:
    """``X`` as a float ``(n_samples, width)`` array, or a one-line :class:`DataError` naming
    ``what``: numbers, that shape (a ``(width,)`` array is one sample if ``one_ok``), at least
    one sample, all finite and within ``bound`` (a number, or one per column). A transposed or
    flattened array is refused, not reshaped."""
    try:
        x = np.array(X, dtype=float, ndmin=2 if one_ok else 0)
    except (TypeError, ValueError):
        raise DataError(f"{what}: expected numbers, got {shown(X)}") from None
    if x.ndim != 2 or x.shape[1] != width or len(x) == 0:
        want = f"({width},) or (N, {width})" if one_ok else f"(n_samples, {width})"
        raise DataError(f"{what}: expected shape {want}, got {np.shape(X)}")
    if not np.all(np.isfinite(x)):
        raise DataError(f"{what} contain NaN or inf")
    over = np.abs(x) > bound
    if over.any():  # past the bounds the densities overflow: -inf scores, states picked by rounding
        i, j = np.argwhere(over)[0]
        raise DataError(f"{what}: {x[i, j]:.3g} in sample {i}, column {j}; at most {np.broadcast_to(bound, (width,))[j]:g} "
                        f"(rescale your units)")
    return x


#: the largest |velocity| a bounded coordinate and time step give (units/s)
MAX_SPEED = MAX_COORD / MIN_TIME_STEP


def sample_bounds(D: int) -> np.ndarray:
    """The bound of each column of ``[x, xdot]`` samples: coordinates, then velocities."""
    return np.r_[np.full(D, MAX_COORD), np.full(D, MAX_SPEED)]


def _head(values: list, n: int) -> list:
    """The first ``n`` of ``values``, then ``"..."`` if there are more: a message's list."""
    return values if len(values) <= n else values[:n] + ["..."]


def check_lengths(lengths, what: str, n_samples: int | None = None) -> np.ndarray:
    """``lengths`` as an int array, or a one-line :class:`DataError` naming ``what``: a flat
    sequence of positive whole numbers (120.0 is one; 120.5 is not), summing to ``n_samples``
    when it is given."""
    raw = np.asarray(lengths) if not isinstance(lengths, (str, bytes)) else np.asarray(None)
    values = raw.astype(float) if raw.dtype.kind in "iuf" else None  # not strings, bools or objects
    if values is None or values.ndim != 1 or not len(values) or not np.all(np.isfinite(values)) \
            or np.any(values != np.round(values)):
        raise DataError(f"{what}: lengths must be a list of whole numbers of samples, got {shown(lengths)}")
    if np.any(values <= 0):
        raise DataError(f"{what}: lengths must be positive, got {_head(values.tolist(), 12)}")
    if values.max() > MAX_SAMPLES:  # before the integers, which would wrap
        raise DataError(f"{what}: lengths up to {values.max():.3g} samples; a demonstration has at most {MAX_SAMPLES:,}")
    out = values.astype(np.int64)
    if n_samples is not None and out.sum() != n_samples:
        raise DataError(f"{what}: lengths sum to {out.sum()}, but there are {n_samples} samples")
    return out


def as_list(X, lengths, what: str) -> list[np.ndarray]:
    """``X`` as a list of (T, D) arrays: one 2-D array split by ``lengths`` (or whole), a 3-D
    array by its first axis, or a sequence as given; ``what`` names it in errors."""
    if isinstance(X, np.ndarray) and X.ndim == 2 and lengths is not None:
        return np.split(X, np.cumsum(check_lengths(lengths, what, len(X)))[:-1])
    if isinstance(X, np.ndarray) and X.ndim == 2:
        return [X]
    if isinstance(X, np.ndarray) and X.ndim < 2:
        raise DataError(f"{what}: expected an (n_samples, D) array or a list of (T, D) arrays, got shape "
                        f"{X.shape} (one coordinate is one column: X.reshape(-1, 1))")
    try:
        out = list(X) if isinstance(X, np.ndarray) else [np.asarray(x) for x in X]
    except ValueError:  # numpy's "inhomogeneous shape": rows of different lengths within one array
        raise DataError(f"{what}: a demonstration's rows differ in length: each is a (T, D) array, "
                        "D coordinates on every row") from None
    except TypeError:  # not a sequence at all (None, a number)
        raise DataError(f"{what}: expected an (n_samples, D) array or a list of (T, D) arrays, got "
                        f"{shown(X)}") from None
    if lengths is not None:  # X is split already: lengths may only say what it holds
        given = check_lengths(lengths, what).tolist()
        held = [len(x) for x in out]
        if given != held:
            raise DataError(f"{what}: lengths {_head(given, 6)} disagree with the {len(out)} arrays given "
                            f"(lengths splits one (n_samples, D) array; leave it out for a list)")
    return out


def prepare(X, dt, velocities, labels, lengths, window) -> Features:
    """The arguments of :meth:`TrajectoryModel.fit <hmmr_bullet.core.model.TrajectoryModel.fit>`
    checked (a one-line :class:`~hmmr_bullet.errors.DataError` naming the demonstration and the
    value) and stacked as ``[position, velocity]``; velocities by Savitzky-Golay (``window``)
    unless given."""
    listed = as_list(X, lengths, "positions")
    try:
        pos = [np.asarray(x, dtype=float) for x in listed]
    except (TypeError, ValueError):
        raise DataError("positions: expected arrays of numbers, shape (T, D)") from None
    if not pos:
        raise DataError("no demonstrations given")
    check_time_step(dt)
    D = pos[0].shape[1] if pos[0].ndim == 2 else "D"
    if D == 0:
        raise DataError("demonstrations: no coordinates (shape (T, 0)): give at least one column")
    for n, x in enumerate(pos):
        if x.ndim != 2 or x.shape[1] != D:
            raise DataError(f"demonstration {n}: expected shape (T, {D}), got {x.shape}"
                            + (" (one coordinate is one column: x.reshape(-1, 1))" if x.ndim == 1 else ""))
        if len(x) < MIN_SAMPLES:
            raise DataError(f"demonstration {n}: {len(x)} samples, at least {MIN_SAMPLES} needed")
        if not np.all(np.isfinite(x)):
            raise DataError(f"demonstration {n}: positions contain NaN or inf")
        if np.abs(x).max() > MAX_COORD:
            raise DataError(f"demonstration {n}: positions up to {np.abs(x).max():.3g}; values are bounded by "
                            f"{MAX_COORD:g} (rescale your units)")
    if velocities is None:
        vel = [savgol_velocity(x, dt, window) for x in pos]
        used = sorted({savgol_window(len(x), window) for x in pos})  # a window is cut to a short demonstration
        how = f"savgol(window={'auto: ' if not window else ''}{used[0]}{f'-{used[-1]}' if len(used) > 1 else ''})"
    else:
        listed = as_list(velocities, lengths, "velocities")
        try:
            vel = [np.asarray(v, dtype=float) for v in listed]
        except (TypeError, ValueError):
            raise DataError("velocities: expected arrays of numbers, shape (T, D)") from None
        if len(vel) != len(pos):
            raise DataError(f"{len(vel)} velocity arrays for {len(pos)} demonstrations")
        for n, (x, v) in enumerate(zip(pos, vel)):
            if v.shape != x.shape:
                raise DataError(f"demonstration {n}: velocities have shape {v.shape}, positions {x.shape}")
            if not np.all(np.isfinite(v)):
                raise DataError(f"demonstration {n}: velocities contain NaN or inf")
            if np.abs(v).max() > MAX_SPEED:
                raise DataError(f"demonstration {n}: velocities up to {np.abs(v).max():.3g}; too large")
        how = "given"
    lens = np.array([len(x) for x in pos])
    phase = np.concatenate([np.linspace(0.0, 1.0, n) for n in lens])
    lab = None
    if labels is not None:
        labels = np.asarray(labels)
        if labels.shape != (len(pos),) or not np.issubdtype(labels.dtype, np.integer) or labels.min() < 0:
            raise DataError(f"labels: expected one integer >= 0 per demonstration ({len(pos)}), "
                            f"got {_head(labels.ravel().tolist(), 12)}")
        if labels.max() >= len(pos):  # types are numbered from 0, each with a demonstration at most
            raise DataError(f"labels: type {labels.max()} among {len(pos)} demonstrations; number the types "
                            f"0 to {len(pos) - 1} at most")
        lab = np.repeat(labels, lens)
    X = np.vstack([np.hstack([x, v]) for x, v in zip(pos, vel)]).astype(float)
    return Features(X, lens, phase, lab, how)


# Scale-aware learning (docs/algorithm.md section 2). Positions share units, and so do
# velocities: a share of the largest std of the block is a length (speed) in the data's own
# units, so these floors do not depend on the user's choice of metres or millimetres.
SCALE_FLOOR = 0.1  # an axis is standardised by at least this share of its block's largest std
COVAR_FLOOR = 0.02  # no state is narrower along an axis than this share of its block's largest std
# A direction along which the recordings move by at most this share of the largest spread of
# the motion within them (a height held by a controller, the normal of a planar task in 3-D)
# is "held": it says nothing of where along its motion a point is, so every state is made at
# least HELD_SPREAD times that spread wide along it, and the type is decided in the motion's own
# directions. Across recordings such an axis is often offset by a few mm (where each one was
# recorded); narrow states would make a start a few cm off the plane pick the type whose
# recordings happened to lie nearest.
HELD_RTOL = 0.05
HELD_SPREAD = 1.0


def block_max(spread: np.ndarray, D: int) -> np.ndarray:
    """The largest std of the position block and of the velocity block, per feature: (2D,)."""
    return np.repeat([spread[:D].max(), spread[D:].max()], D)


def feature_scale(spread: np.ndarray, D: int, held: np.ndarray) -> np.ndarray:
    """The standardisation of each feature: its std, but at least ``SCALE_FLOOR`` times the
    largest of its block, and the largest itself for a position axis that is a held direction
    (``held`` (D, h)). A held axis (a height kept by a controller, a planar task in 3-D) then
    keeps its small weight in EM instead of being blown up to that of the motion (its offsets
    between recordings would split the states), and a constant feature gets a scale in the
    data's units, not 1 in the user's."""
    top = block_max(spread, D)
    scale = np.where(top > 0, np.maximum(spread, SCALE_FLOOR * top), 1.0)
    axes = np.abs(held).max(axis=1) >= 0.999 if held.size else np.zeros(D, dtype=bool)
    scale[:D][axes] = np.maximum(scale[:D][axes], top[:D][axes])
    return scale


def floor_covariances(covars_z: np.ndarray, floor_z: np.ndarray) -> np.ndarray:
    """``C + diag(max(0, floor - diag C))`` for each state (K, F, F): a state narrower than the
    floor along an axis is widened there, one already wide enough keeps its bits."""
    need = np.maximum(0.0, floor_z[None, :] - np.diagonal(covars_z, axis1=1, axis2=2))
    if not need.any():
        return covars_z
    out = covars_z.copy()
    i = np.arange(covars_z.shape[1])
    out[:, i, i] += need
    return out


#: a recording moves if its positions spread more than this times their largest magnitude:
#: float32 recordings round at 6e-8 of it, and an arm held still jitters by tens of nanometres
#: at half a metre (2e-8), while 0.3 units of motion 10^5 units out spread by 9e-7 of it
STILL_RTOL = 1e-7


def held_directions(feats: Features) -> tuple[np.ndarray, float]:
    """The held directions (D, h), orthonormal, each signed so its largest component is
    positive, and the largest std of the motion within the recordings: eigen-pairs of the
    positions' scatter about each recording's own mean, pooled."""
    D = feats.X.shape[1] // 2
    parts = np.split(feats.X[:, :D], np.cumsum(feats.lengths)[:-1])
    within = np.vstack([x - x.mean(0) for x in parts])
    lam, V = np.linalg.eigh(within.T @ within / len(within))
    sd = np.sqrt(np.maximum(lam, 0.0))
    top = float(sd.max())
    # relative to where the recordings are: resampling still data leaves rounding, not motion
    if top <= STILL_RTOL * float(np.abs(feats.X[:, :D]).max()):
        raise DataError("the positions do not move within any demonstration: there is no motion to learn")
    U = V[:, sd <= HELD_RTOL * top]
    U = U * np.sign(U[np.abs(U).argmax(axis=0), np.arange(U.shape[1])])
    return U, top


def widen_along(covars_z: np.ndarray, U: np.ndarray, spread: float, std: np.ndarray) -> np.ndarray:
    """Each state (K, F, F), standardised by ``std``, at least ``spread`` (data units) wide
    along every direction of ``U`` (D, h) in position: ``C += max(0, spread^2 - u^T C u) u u^T``
    in data units (``U`` orthonormal, so one direction's addition leaves the others' variance)."""
    if U.shape[1] == 0:
        return covars_z
    D = U.shape[0]
    out = covars_z.copy()
    s = std[:D]
    for C in out:
        Cx = C[:D, :D] * np.outer(s, s)
        for u in U.T:
            need = spread**2 - u @ Cx @ u
            if need > 0:
                C[:D, :D] += need * np.outer(u / s, u / s)
    return out


def check_median_length(n_steps: int, dt: float) -> None:
    """One :class:`DataError` line if demonstrations whose median length is ``n_steps`` samples
    at ``dt`` s make a model no reproduction could run (more than ``MAX_STEPS`` steps by
    default), with the remedy: a coarser time step, if one integrates stably, else shorter
    demonstrations."""
    if n_steps <= MAX_STEPS:
        return
    coarser = _round_up(dt * n_steps / MAX_STEPS)
    fix = (f"resample them to a time step of at least {coarser:g} s" if coarser < max_time_step()
           else "cut them into shorter demonstrations")  # a coarser step would not integrate stably
    raise DataError(f"the demonstrations' median length is {n_steps:,} samples at dt = {dt:g} s, and a "
                    f"reproduction has at most {MAX_STEPS:,} steps: {fix}")


def _round_up(value: float) -> float:
    """``value`` > 0 rounded up to two significant digits (a time step to suggest)."""
    scale = 10.0 ** (np.floor(np.log10(value)) - 1)
    return float(f"{np.ceil(value / scale * (1 - 1e-12)) * scale:.2g}")
