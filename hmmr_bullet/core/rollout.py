"""The PD dynamical system that reproduces a trajectory, batched over start points.

One loop serves every method (docs/algorithm.md section 4); a method is only its
activation rule (:mod:`hmmr_bullet.core.activation`). Per step, for N points and K states:

    v_hat = sum_i h_i [mu_i^v + S_i^{vx} (S_i^x)^-1 (x - mu_i^x)]
    x_hat = sum_i h_i [mu_i^x + S_i^{xv} (S_i^v)^-1 (v_hat - mu_i^v)]
    xddot = (v_hat - xdot) / tau + K^P (x_hat - x)
    xdot += tau xddot;  x += tau xdot            (semi-implicit Euler)

The regression matrices come from :class:`~hmmr_bullet.core.gmr.GMR`; a step is a handful
of GEMMs over all states and points at once, with no Python loop over either.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import NOT_FITTED, DataError, ModelError, NotFittedError, shown
from ..limits import MAX_STARTS, check_allocation
from . import kernel
from .activation import ActivationRule, Forward, predict
from .controller import Controller, make_controller
from .features import check_samples
from .threads import one_blas_thread


@dataclass
class Rollout:
    """A batch of reproductions: ``x`` and ``xdot`` (N, T, D), activations ``h`` (N, T, K),
    ``fallback_steps`` (N,) steps where every weight underflowed and ``gmm`` weights were used
    (``h`` is None when the rollout was run with ``record_h=False``); ``fallback_steps_acc``
    the same for the second HMM of an ``acceleration_model`` rollout (else None);
    ``bound_steps`` (N,) steps that would have left
    :func:`~hmmr_bullet.core.controller.bound` and were stopped on it."""

    method: str
    tau: float
    x: np.ndarray
    xdot: np.ndarray
    h: np.ndarray | None
    fallback_steps: np.ndarray
    fallback_steps_acc: np.ndarray | None = None
    bound_steps: np.ndarray | None = None

    @property
    def t(self) -> np.ndarray:
        """Time of each step (s), ``(T,)``."""
        return np.arange(self.x.shape[1]) * self.tau


_BLOCK = 512


def _normalise(a: np.ndarray, log_n: np.ndarray, log_weights: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                                   np.ndarray | None]:
    """Normalise unnormalised log weights ``a`` (N, K) with log-sum-exp; a row where every
    weight underflowed gets the ``gmm`` weights. Returns ``(h, log h, rows that fell back)``
    (None when none did)."""
    m = a.max(axis=1, keepdims=True)
    bad = None
    if not np.isfinite(m).all():  # every weight underflowed: gmm weights this step, counted
        bad = ~np.isfinite(m[:, 0])
        a[bad] = log_weights + log_n[bad]
        m[bad] = a[bad].max(axis=1, keepdims=True)
    a -= m
    e = np.exp(a)
    s = e.sum(axis=1, keepdims=True)
    return e / s, a - np.log(s), bad


class _RuleState:
    """One rule's state along a rollout: its last GMR weights and, for a rule with
    ``forward_belief``, the forward variable (docs/algorithm.md section 3)."""

    def __init__(self, rule: ActivationRule, fallback: np.ndarray):
        self.rule, self.fallback = rule, fallback
        self.h = self.log_h = self.alpha = self.log_alpha = None

    def __call__(self, log_n: np.ndarray) -> np.ndarray:
        """The normalised GMR weights ``h`` (N, K) at this step, given ``log N_i(x_t)``."""
        rule, belief, bad_alpha = self.rule, None, None
        if rule.forward_belief:
            la = (rule.log_startprob + log_n if self.alpha is None
                  else predict(self.alpha, rule.transmat) + log_n)
            prev = self.log_alpha
            self.alpha, self.log_alpha, bad_alpha = _normalise(la, log_n, rule.log_weights)
            belief = Forward(self.alpha, self.log_alpha, prev)
        a = rule.first(log_n, belief) if self.h is None else rule.step(self.h, self.log_h, log_n, belief)
        self.h, self.log_h, bad = _normalise(a, log_n, rule.log_weights)
        if bad is not None or bad_alpha is not None:  # one count per step, whichever fell back
            self.fallback += (bad if bad is not None else False) | (bad_alpha if bad_alpha is not None else False)
        return self.h


def _stop_at_bound(xs: np.ndarray, new: np.ndarray, xdot: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                   stopped: np.ndarray) -> np.ndarray:
    """The positions after a step from ``xs`` to ``new`` (n, D) that may not take a point farther
    from the box ``[lo, hi]``: from inside, it stops on the box and the velocity across it is
    dropped; from outside (a start beyond it), the point stays and its velocity is dropped.
    ``xdot`` is updated in place and the points stopped are counted in ``stopped`` (n,)."""
    kept = np.clip(new, lo, hi)
    away = np.linalg.norm(new - kept, axis=1) > np.linalg.norm(xs - np.clip(xs, lo, hi), axis=1)
    if not away.any():
        return new
    stopped += away
    inside = ((xs >= lo) & (xs <= hi)).all(axis=1, keepdims=True)
    xdot[away[:, None] & (~inside | (kept != new))] = 0.0
    return np.where(away[:, None], np.where(inside, kept, xs), new)


def _integrate(x, X, Xd, H, fallback, fallback_acc, bound_steps, ctl: Controller, acc: tuple | None = None) -> None:
    """The shared loop: integrate from rest at ``x`` (n, D), writing the (T, n, ...) views
    ``X``, ``Xd``, ``H`` and counting fallback steps in ``fallback`` (n,).

    A step that would leave the controller's box is stopped on it (:func:`_stop_at_bound`) and
    counted in ``bound_steps``. ``acc``: ``(GMR, rule)`` of a second HMM on ``[xdot, xddot]``
    whose regressed acceleration is added as a feedforward term (the paper's two-HMM variant),
    its fallback steps counted in ``fallback_acc``.
    """
    D = x.shape[1]
    x1 = ctl.gmr.homogeneous(x)  # the state, shifted and homogeneous; x1[:, D] stays 1
    xs = x1[:, :D]  # a view: updating xs updates x1
    xdot = np.zeros_like(xs)
    weights = _RuleState(ctl.rule, fallback)
    weights_acc = _RuleState(acc[1], fallback_acc) if acc is not None else None
    for t in range(len(X)):
        X[t] = xs
        Xd[t] = xdot
        xdot, h = _step(x1, xdot, weights, bound_steps, ctl, ctl.tau, None if acc is None else (acc[0], weights_acc))
        if H is not None:
            H[t] = h


def _step(x1, xdot, weights: _RuleState, bound_steps, ctl: Controller, tau: float,
          acc: tuple | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One step of the controller ``ctl``, over ``tau`` s, from the homogeneous shifted
    positions ``x1`` (n, D+1) (updated in place) and velocities ``xdot`` (n, D): returns the new
    velocities and the GMR weights ``h`` (n, K) the step used. ``acc``: ``(GMR, rule state)`` of
    the second HMM. Shared by the loop (:func:`_integrate`) and
    :class:`~hmmr_bullet.core.policy.Policy` (whose ``tau`` may change from tick to tick)."""
    D = xdot.shape[1]
    xs = x1[:, :D]
    gmr, box = ctl.gmr, ctl.box
    log_n = gmr.log_density_h(x1)
    h = weights(log_n)
    v_hat = gmr.velocity_h(h, x1, gmr.saturation(log_n, ctl.radius))
    d = gmr.position(h, xdot if ctl.current else v_hat) - xs
    pull = gmr.stiffness_pull(h, d) if ctl.KP is None else d @ ctl.KP
    xddot = (v_hat - xdot) * (1.0 / tau) + pull  # K^V = 1 / tau (Eq. 7)
    if acc is not None:
        v1 = acc[0].homogeneous(xdot)
        xddot += acc[0].velocity_h(acc[1](acc[0].log_density_h(v1)), v1)
    xdot = xdot + tau * xddot
    if box is None:
        xs += tau * xdot
    else:
        xs[:] = _stop_at_bound(xs, xs + tau * xdot, xdot, box[0], box[1], bound_steps)
    return xdot, h


ENGINES = ("compiled", "numpy")


def check_engine(engine) -> None:
    """One :class:`ModelError` line unless ``engine`` is one of :data:`ENGINES`."""
    if engine not in ENGINES:
        raise ModelError(f"unknown engine {shown(engine)} (known: {', '.join(ENGINES)})")


def _check_finite(X: np.ndarray, x: np.ndarray) -> None:
    """A clear error for a rollout that overflowed, naming the first start and step."""
    if not np.isfinite(X).all():
        n, t = np.argwhere(~np.isfinite(X).all(axis=2))[0]
        raise ModelError(f"rollout diverged: start {n} {x[n].tolist()} became non-finite at step {t}; "
                         f"it may be too far from the data for float64, or the gains too high")


def _check_starts(model, start) -> np.ndarray:
    """The start points as an (N, D) float array, or a one-line :class:`DataError`."""
    if not hasattr(model, "means_"):
        raise NotFittedError(NOT_FITTED)
    x = check_samples(start, model.n_dim_, "start points", one_ok=True)
    if len(x) > MAX_STARTS:
        raise DataError(f"start points: {len(x):,}; at most {MAX_STARTS:,} in one rollout")
    return x


def rollout(model, start: np.ndarray, method: str = "hmmr", *, record_h: bool = True, acceleration_model=None,
            engine: str = "compiled", threads: int = 1, **options) -> Rollout:
    """Integrate the dynamical system from rest at ``start`` for ``n_steps``.

    Parameters
    ----------
    model : TrajectoryModel
        A fitted model.
    start : array_like, shape (D,) or (N, D)
        Start points, in the model's units.
    method : str
        A rule of :data:`~hmmr_bullet.core.activation.RULES`.
    record_h : bool
        Keep the activations ``h`` (N, T, K) in the result.
    acceleration_model : TrajectoryModel, optional
        A second model fitted on ``[xdot, xddot]`` (positions := velocities, see
        :func:`hmmr_bullet.experiments.reproduce.fit_acceleration_model`); its regressed
        acceleration, activated by the same rule on the current velocity, is added to the
        controller: ``xddot = a_hat(xdot) + (v_hat - xdot) / tau + K^P (x_hat - x)``.
    engine : {"compiled", "numpy"}
        The compiled loop (:mod:`hmmr_bullet.core.kernel`, for rules with compiled twins and no
        acceleration model; anything else runs in numpy) or the numpy reference loop.
    threads : int
        Threads of the compiled loop over the starts (1 inside worker processes).
    **options
        The rows of :data:`hmmr_bullet.core.params.ROLLOUT_PARAMS`: ``n_steps`` and ``tau``
        (required), ``gain`` (``"adaptive"``: K^P from the state covariances in
        [kp_min, kp_max]; ``"constant"``: ``kp``), ``position_given`` (condition the desired
        position on the estimated velocity, this paper, or the current one, Calinon 2010),
        ``bcf_gamma``, ``bcf_threshold``.

    Returns
    -------
    Rollout
    """
    check_engine(engine)
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise ModelError(f"threads must be a positive integer, got {threads!r}")
    if not isinstance(record_h, (bool, np.bool_)):
        raise ModelError(f"record_h must be True or False, got {shown(record_h)}")
    o, ctl, acc = make_controller(model, method, acceleration_model, **options)
    x = _check_starts(model, start)
    tau, gmr, rule = o.tau, ctl.gmr, ctl.rule
    N, K, T, D = len(x), len(model.weights_), o.n_steps, model.n_dim_
    check_allocation((T, N, 2 * D + (K if record_h else 0)), "rollout (steps x starts x values)")
    if engine == "compiled" and kernel.supports(rule, acc):
        X, Xd, H, fallback, stopped = kernel.integrate(x - gmr.origin, T, ctl, record_h=record_h, threads=threads)
        _check_finite(X, x)  # compiled code raises no floating-point warnings: divergence shows here
        X += gmr.origin  # in place: a second (N, T, D) array costs its page faults
        return Rollout(method, tau, X, Xd, H, fallback, None, stopped)
    X = np.empty((T, N, D))
    Xd = np.empty((T, N, D))
    H = np.empty((T, N, K)) if record_h else None
    fallback = np.zeros(N, dtype=int)
    fallback_acc = np.zeros(N, dtype=int)
    stopped = np.zeros(N, dtype=int)
    # log(0) = -inf is a legitimate weight; overflow far from the data is detected below and
    # reported as an error, not a warning
    with one_blas_thread(), np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        # blocks of starts keep each step's working set in cache (docs/performance.md)
        for b in range(0, N, _BLOCK):
            sl = slice(b, min(b + _BLOCK, N))
            _integrate(x[sl], X[:, sl], Xd[:, sl], None if H is None else H[:, sl], fallback[sl], fallback_acc[sl],
                       stopped[sl], ctl, acc)
    # recorded time-major (contiguous writes); hand out (N, T, ...) like every other array
    X = np.ascontiguousarray(X.transpose(1, 0, 2))
    _check_finite(X, x)
    X = X + gmr.origin
    Xd = np.ascontiguousarray(Xd.transpose(1, 0, 2))
    H = np.ascontiguousarray(H.transpose(1, 0, 2)) if H is not None else None
    return Rollout(method, tau, X, Xd, H, fallback, fallback_acc if acc is not None else None, stopped)
