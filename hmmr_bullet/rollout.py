"""Gaussian Mixture Regression and the PD dynamical system, batched over start points.

One loop serves every method (ALGORITHM.md section 4); a method is only its activation
rule (:mod:`hmmr_bullet.activation`). Per step, for N points and K states:

    v_hat = sum_i h_i [mu_i^v + S_i^{vx} (S_i^x)^-1 (x - mu_i^x)]
    x_hat = sum_i h_i [mu_i^x + S_i^{xv} (S_i^v)^-1 (v_hat - mu_i^v)]
    xddot = (v_hat - xdot) / tau + K^P (x_hat - x)
    xdot += tau xddot;  x += tau xdot            (semi-implicit Euler)

Every per-state matrix is precomputed once (:class:`GMR`, states side by side); a step is a
handful of GEMMs over all states and points at once, with no Python loop over either.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from .activation import RULES
from .errors import DataError, ModelError


def gaussian_condition(mean: np.ndarray, cov: np.ndarray, given: np.ndarray, value: np.ndarray):
    """Condition one Gaussian on ``x[given] = value``: returns the mean and covariance of the rest.

    Closed form: ``mu_o + S_og S_gg^-1 (value - mu_g)`` and ``S_oo - S_og S_gg^-1 S_go``.
    """
    given = np.asarray(given)
    out = np.setdiff1d(np.arange(len(mean)), given)
    S_gg = cov[np.ix_(given, given)]
    S_og = cov[np.ix_(out, given)]
    gain = np.linalg.solve(S_gg, S_og.T).T
    return mean[out] + gain @ (np.asarray(value) - mean[given]), cov[np.ix_(out, out)] - gain @ S_og.T


@dataclass(frozen=True)
class GMR:
    """Per-state matrices of the regression, precomputed from ``means`` (K, 2D) and
    ``covars`` (K, 2D, 2D), laid out so that one step is a few GEMMs over all states.

    Positions are shifted by ``origin`` (the mean state centre) and written homogeneously,
    ``x1 = [x - origin, 1]``. Every per-state quantity is then a GEMM of ``x1`` (or of its
    outer product) with the states' matrices side by side, and the activation-weighted sum
    over states is one batched ``(1, K) @ (K, D)`` product per point:

    * ``log N_k(x) = vec(x1 x1^T) . Q[:, k]`` (a quadratic form);
    * ``v_k(x) = x1 @ B_k``: velocity regression ``mu_v + S_vx S_x^-1 (x - mu_x)``;
    * ``x_k(v) = v @ A_k + b_k``: position regression ``mu_x + S_xv S_v^-1 (v - mu_v)``;
    * ``W_k`` the adaptive stiffness (symmetric, so ``d @ W_k = W_k d``).
    """

    origin: np.ndarray  # (D,)
    Q: np.ndarray  # ((D+1)^2, K)
    B: np.ndarray  # (D+1, K D): [B_1 | ... | B_K]
    A: np.ndarray  # (D, K D)
    b: np.ndarray  # (K D,), in shifted coordinates
    W: np.ndarray  # (K, D, D)
    Wcat: np.ndarray  # (D, K D)

    @classmethod
    def from_params(cls, means: np.ndarray, covars: np.ndarray, kp_min: float = 50.0,
                    kp_max: float = 200.0) -> "GMR":
        K, F = means.shape
        D = F // 2
        origin = means[:, :D].mean(0)
        mu_x, mu_v = means[:, :D] - origin, means[:, D:]
        Sx, Sv = covars[:, :D, :D], covars[:, D:, D:]
        Sxv = covars[:, :D, D:]
        try:
            L = np.linalg.cholesky(Sx)
            np.linalg.cholesky(Sv)
        except np.linalg.LinAlgError:
            raise ModelError("a state covariance is not positive definite; refit with a larger covars_prior") from None
        P = np.linalg.inv(Sx)
        log_norm = -np.log(np.diagonal(L, axis1=1, axis2=2)).sum(1) - 0.5 * D * math.log(2 * math.pi)
        Pm = np.einsum("kij,kj->ki", P, mu_x)
        G = np.zeros((K, D + 1, D + 1))
        G[:, :D, :D] = -0.5 * P
        G[:, :D, D] = G[:, D, :D] = 0.5 * Pm
        G[:, D, D] = -0.5 * np.einsum("ki,ki->k", mu_x, Pm) + log_norm
        Q = G.reshape(K, -1).T
        Av = np.linalg.solve(Sx, Sxv)  # (S_vx S_x^-1)^T, (K, D, D): row-vector form
        B = np.concatenate([Av, (mu_v - np.einsum("kd,kde->ke", mu_x, Av))[:, None, :]], axis=1)
        Ax = np.linalg.solve(Sv, Sxv.transpose(0, 2, 1))  # (S_xv S_v^-1)^T
        b = mu_x - np.einsum("kd,kde->ke", mu_v, Ax)
        # Stiff where demonstrations agree, soft where they vary: eigen-pairs of S_x^-1
        # rescaled linearly from [lambda_min, lambda_max] over all states to [kp_min, kp_max]
        # (all equal eigenvalues leave the map undefined: every direction then gets kp_max).
        lam, V = np.linalg.eigh(np.linalg.inv(Sx + 1e-6 * np.eye(D)))
        span = lam.max() - lam.min()
        k = kp_min + (kp_max - kp_min) * ((lam - lam.min()) / span if span > 0 else np.ones_like(lam))
        W = np.einsum("kij,kj,klj->kil", V, k, V)
        side = lambda M: np.ascontiguousarray(M.transpose(1, 0, 2).reshape(M.shape[1], -1))
        return cls(origin, Q, side(B), side(Ax), b.reshape(-1), W, side(W))

    def homogeneous(self, x: np.ndarray) -> np.ndarray:
        """``[x - origin, 1]`` for ``x`` (N, D): (N, D+1)."""
        return np.hstack([x - self.origin, np.ones((len(x), 1))])

    def mix(self, h: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """``sum_k h_k Y[:, k]`` for activations ``h`` (N, K) and per-state values
        ``Y`` (N, K D) laid side by side: (N, D)."""
        return np.matmul(h[:, None, :], Y.reshape(len(h), h.shape[1], -1))[:, 0]

    def log_density_h(self, x1: np.ndarray) -> np.ndarray:
        """``log N(x; mu_k^x, S_k^x)`` from homogeneous ``x1`` (N, D+1): (N, K)."""
        return (x1[:, :, None] * x1[:, None, :]).reshape(len(x1), -1) @ self.Q

    def log_density(self, x: np.ndarray) -> np.ndarray:
        """``log N(x; mu_k^x, S_k^x)`` for ``x`` (N, D): (N, K)."""
        return self.log_density_h(self.homogeneous(x))

    def velocity_h(self, h: np.ndarray, x1: np.ndarray) -> np.ndarray:
        """Desired velocity ``v_hat`` (N, D): activations ``h`` (N, K), homogeneous ``x1``."""
        return self.mix(h, x1 @ self.B)

    def position(self, h: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Desired position (shifted by ``origin``) given velocity ``v`` (N, D)."""
        return self.mix(h, v @ self.A + self.b)

    def stiffness_pull(self, h: np.ndarray, d: np.ndarray) -> np.ndarray:
        """``K^P d`` with the adaptive ``K^P = sum_k h_k W_k``, for errors ``d`` (N, D)."""
        return self.mix(h, d @ self.Wcat)

    def predict(self, x: np.ndarray, h: np.ndarray, velocity: np.ndarray | None = None):
        """GMR: desired velocity ``v_hat`` (N, D) at positions ``x`` with activations ``h``
        (N, K), and desired position ``x_hat`` given ``velocity`` (default: ``v_hat``)."""
        v_hat = self.velocity_h(h, self.homogeneous(x))
        return v_hat, self.position(h, v_hat if velocity is None else velocity) + self.origin


@dataclass
class Rollout:
    """A batch of reproductions: ``x`` and ``xdot`` (N, T, D), activations ``h`` (N, T, K),
    ``fallback_steps`` (N,) steps where every weight underflowed and ``gmm`` weights were used
    (``h`` is None when the rollout was run with ``record_h=False``); ``fallback_steps_acc``
    the same for the second HMM of an ``acceleration_model`` rollout (else None)."""

    method: str
    tau: float
    x: np.ndarray
    xdot: np.ndarray
    h: np.ndarray | None
    fallback_steps: np.ndarray
    fallback_steps_acc: np.ndarray | None = None

    @property
    def t(self) -> np.ndarray:
        """Time of each step (s), ``(T,)``."""
        return np.arange(self.x.shape[1]) * self.tau


def gmr_for(model, kp_min: float = 50.0, kp_max: float = 200.0) -> GMR:
    """The fitted model's regression matrices for these gains, built once and cached."""
    cache = getattr(model, "_gmr", None)
    key = (kp_min, kp_max)
    if cache is None or cache[0] != key:
        model._gmr = (key, GMR.from_params(model.means_, model.covars_, kp_min, kp_max))
    return model._gmr[1]


_BLOCK = 512


def _activate(rule, h, log_h, log_n, fallback):
    """One step of an activation rule, normalised in log space: returns ``(h, log h)``."""
    a = rule.first(log_n) if h is None else rule.step(h, log_h, log_n)
    m = a.max(axis=1, keepdims=True)
    if not np.isfinite(m).all():  # every weight underflowed: gmm weights this step, counted
        bad = ~np.isfinite(m[:, 0])
        a[bad] = rule.log_weights + log_n[bad]
        m[bad] = a[bad].max(axis=1, keepdims=True)
        fallback += bad
    a -= m
    e = np.exp(a)
    s = e.sum(axis=1, keepdims=True)
    return e / s, a - np.log(s)


def _integrate(x, X, Xd, H, fallback, fallback_acc, *, gmr: GMR, rule, tau: float, KP: np.ndarray | None,
               current: bool, acc: tuple | None = None) -> None:
    """The shared loop: integrate from rest at ``x`` (n, D), writing the (T, n, ...) views
    ``X``, ``Xd``, ``H`` and counting fallback steps in ``fallback`` (n,).

    ``acc``: ``(GMR, rule)`` of a second HMM on ``[xdot, xddot]`` whose regressed
    acceleration is added as a feedforward term (the paper's two-HMM variant).
    """
    D = x.shape[1]
    kv = 1.0 / tau  # K^V = 1 / tau (Eq. 7)
    x1 = gmr.homogeneous(x)  # the state, shifted and homogeneous; x1[:, D] stays 1
    xs = x1[:, :D]  # a view: updating xs updates x1
    xdot = np.zeros_like(xs)
    log_h = h = h2 = log_h2 = None
    for t in range(len(X)):
        X[t] = xs
        Xd[t] = xdot
        h, log_h = _activate(rule, h, log_h, gmr.log_density_h(x1), fallback)
        if H is not None:
            H[t] = h
        v_hat = gmr.velocity_h(h, x1)
        d = gmr.position(h, xdot if current else v_hat) - xs
        pull = gmr.stiffness_pull(h, d) if KP is None else d @ KP
        xddot = (v_hat - xdot) * kv + pull
        if acc is not None:
            v1 = acc[0].homogeneous(xdot)
            h2, log_h2 = _activate(acc[1], h2, log_h2, acc[0].log_density_h(v1), fallback_acc)
            xddot += acc[0].velocity_h(h2, v1)
        xdot = xdot + tau * xddot
        xs += tau * xdot


def rollout(model, start: np.ndarray, method: str = "hmmr", n_steps: int = 100, *, tau: float,
            gain: str = "adaptive", kp: float = 100.0, kp_min: float = 50.0, kp_max: float = 200.0,
            position_given: str = "estimated_velocity", bcf_gamma: float = 0.5,
            bcf_threshold: float = 0.01, record_h: bool = True, acceleration_model=None) -> Rollout:
    """Integrate the dynamical system from rest at ``start`` ((D,) or (N, D)) for ``n_steps``.

    ``gain``: ``"adaptive"`` (K^P from the state covariances, in [kp_min, kp_max]) or
    ``"constant"`` (``kp``). ``position_given``: condition the desired position on the
    estimated velocity (this paper) or on the current velocity (Calinon 2010).
    ``acceleration_model``: a second model fitted on ``[xdot, xddot]`` (positions :=
    velocities, see :func:`hmmr_bullet.experiments.fit_acceleration_model`); its regressed
    acceleration, activated by the same rule on the current velocity, is added to the
    controller: ``xddot = a_hat(xdot) + (v_hat - xdot) / tau + K^P (x_hat - x)``.
    """
    if method not in RULES:
        raise ModelError(f"unknown method '{method}' (known: {', '.join(RULES)})")
    if gain not in ("adaptive", "constant"):
        raise ModelError(f"unknown gain '{gain}' (known: adaptive, constant)")
    if position_given not in ("estimated_velocity", "current_velocity"):
        raise ModelError(f"unknown position_given '{position_given}' (known: estimated_velocity, current_velocity)")
    if isinstance(n_steps, bool) or not isinstance(n_steps, (int, np.integer)) or n_steps < 1:
        raise DataError(f"n_steps must be an integer >= 1, got {n_steps!r}")
    for name, v in (("tau", tau), ("kp", kp), ("kp_min", kp_min), ("kp_max", kp_max)):
        if not (isinstance(v, (int, float, np.number)) and np.isfinite(v) and v >= 0) or (name == "tau" and v == 0):
            raise ModelError(f"{name} must be a finite number {'> 0' if name == 'tau' else '>= 0'}, got {v!r}")
    if kp_min > kp_max:
        raise ModelError(f"kp_min = {kp_min} exceeds kp_max = {kp_max}")
    k_top = kp_max if gain == "adaptive" else kp
    if tau**2 * k_top >= 2.0:
        # x_{t+1} - x_hat ~ (1 - tau^2 K^P)(x_t - x_hat): semi-implicit Euler diverges past 2
        raise ModelError(f"unstable gains: tau^2 * K^P = {tau**2 * k_top:.3g} >= 2 "
                         f"(tau = {tau}, K^P up to {k_top}); lower the gain or the time step")
    if not hasattr(model, "means_"):
        raise ModelError("this TrajectoryModel is not fitted yet; call fit() first")
    try:
        x = np.array(start, dtype=float, ndmin=2)
    except (TypeError, ValueError):
        raise DataError(f"start points: expected numbers, got {start!r}") from None
    D = model.n_dim_
    if x.ndim != 2 or x.shape[1] != D:
        raise DataError(f"start points: expected shape ({D},) or (N, {D}), got {np.shape(start)}")
    if not np.all(np.isfinite(x)):
        raise DataError("start points contain NaN or inf")
    gmr = gmr_for(model, kp_min, kp_max)
    rule = RULES[method](np.log(model.weights_), model.startprob_, model.transmat_,
                         bcf_gamma=bcf_gamma, bcf_threshold=bcf_threshold)
    N, K, T = len(x), len(model.weights_), int(n_steps)
    X = np.empty((T, N, D))
    Xd = np.empty((T, N, D))
    H = np.empty((T, N, K)) if record_h else None
    fallback = np.zeros(N, dtype=int)
    fallback_acc = np.zeros(N, dtype=int)
    acc = None
    if acceleration_model is not None:
        if getattr(acceleration_model, "n_dim_", None) != D:
            raise ModelError(f"acceleration_model: expected a fitted {D}-D model on [xdot, xddot]")
        acc = (gmr_for(acceleration_model, kp_min, kp_max),
               RULES[method](np.log(acceleration_model.weights_), acceleration_model.startprob_,
                             acceleration_model.transmat_, bcf_gamma=bcf_gamma, bcf_threshold=bcf_threshold))
    step = dict(gmr=gmr, rule=rule, tau=tau, KP=None if gain == "adaptive" else np.eye(D) * kp,
                current=position_given == "current_velocity", acc=acc)
    # log(0) = -inf is a legitimate weight; overflow far from the data is detected below and
    # reported as an error, not a warning
    with threadpool_limits(limits=1, user_api="blas"), np.errstate(divide="ignore", over="ignore",
                                                                    invalid="ignore"):
        # Blocks of starts keep each step's working set in cache: 10,000 S starts at once ran
        # at 1.0-1.4 M start-steps/s, in blocks of 512 at 1.4-1.9 M (gmm, calinon, hmmr).
        for b in range(0, N, _BLOCK):
            sl = slice(b, min(b + _BLOCK, N))
            _integrate(x[sl], X[:, sl], Xd[:, sl], None if H is None else H[:, sl], fallback[sl], fallback_acc[sl],
                       **step)
    if not np.isfinite(X).all():
        t, n = np.argwhere(~np.isfinite(X).all(axis=2))[0]
        raise ModelError(f"rollout diverged: start {n} {x[n].tolist()} became non-finite at step {t}; "
                         f"it may be too far from the data for float64, or the gains too high")
    # recorded time-major (contiguous writes); hand out (N, T, ...) like every other array
    X = np.ascontiguousarray(X.transpose(1, 0, 2)) + gmr.origin
    Xd = np.ascontiguousarray(Xd.transpose(1, 0, 2))
    H = np.ascontiguousarray(H.transpose(1, 0, 2)) if H is not None else None
    return Rollout(method, tau, X, Xd, H, fallback, fallback_acc if acc is not None else None)
