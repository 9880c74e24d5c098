"""Gaussian Mixture Regression over the states of a fitted HMM (docs/algorithm.md section 4).

Per state k the joint Gaussian over ``[x, xdot]`` is conditioned both ways: the desired
velocity given the position, and the desired position given a velocity. Every per-state
matrix is precomputed once (:class:`GMR`, states side by side), so that one step of the
rollout is a handful of GEMMs over all states and points at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..errors import ModelError

KP_DEFAULT = 100.0  # constant K^P
KP_MIN_DEFAULT = 50.0  # adaptive K^P: stiffness of the least certain direction
KP_MAX_DEFAULT = 200.0  # ... and of the most certain (stiffer makes the rules stall at state centres)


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
    * ``log_norm_k``, ``mu_v_k``: for the saturation of the regression far from a state
      (:meth:`saturation`).
    """

    origin: np.ndarray  # (D,)
    Q: np.ndarray  # ((D+1)^2, K)
    B: np.ndarray  # (D+1, K D): [B_1 | ... | B_K]
    A: np.ndarray  # (D, K D)
    b: np.ndarray  # (K D,), in shifted coordinates
    W: np.ndarray  # (K, D, D)
    Wcat: np.ndarray  # (D, K D)
    log_norm: np.ndarray  # (K,): log N_k(mu_k), the density at the centre
    mu_v: np.ndarray  # (K, D): the states' mean velocities

    @classmethod
    def from_params(cls, means: np.ndarray, covars: np.ndarray, kp_min: float = KP_MIN_DEFAULT,
                    kp_max: float = KP_MAX_DEFAULT) -> "GMR":
        """Precompute the regression from ``means`` (K, 2D) and ``covars`` (K, 2D, 2D); the
        adaptive stiffness maps into [``kp_min``, ``kp_max``]."""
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
        # a regulariser relative to the states' spread: an absolute one is a millimetre in metres
        # and nothing in millimetres, and the gains would depend on the user's units
        reg = 1e-6 * np.trace(Sx, axis1=1, axis2=2).mean() / D
        lam, V = np.linalg.eigh(np.linalg.inv(Sx + reg * np.eye(D)))
        span = lam.max() - lam.min()
        k = kp_min + (kp_max - kp_min) * ((lam - lam.min()) / span if span > 0 else np.ones_like(lam))
        W = np.einsum("kij,kj,klj->kil", V, k, V)
        side = lambda M: np.ascontiguousarray(M.transpose(1, 0, 2).reshape(M.shape[1], -1))
        return cls(origin, Q, side(B), side(Ax), b.reshape(-1), W, side(W), log_norm, np.ascontiguousarray(mu_v))

    @cached_property
    def Q_upper(self) -> np.ndarray:
        """``Q`` folded onto the upper triangle of ``x1 x1^T`` for the compiled loop: the
        constant row (``x1[D]^2 = 1``) first, then ``(p, q)`` for ``p < D``, ``q >= p``, off-
        diagonal rows doubled; ``(D (D+3) / 2 + 1, K)`` -- 10 rows instead of 16 for D = 3."""
        D, K = len(self.origin), self.Q.shape[1]
        G = self.Q.reshape(D + 1, D + 1, K)
        rows = [G[D, D]] + [G[p, q] + G[q, p] if p != q else G[p, p] for p in range(D) for q in range(p, D + 1)]
        return np.ascontiguousarray(rows)

    @cached_property
    def per_state(self) -> np.ndarray:
        """One row per state for the compiled loop, ``(K, 2 (D+1) D + D^2)``: ``B_k``
        ((D+1) x D), ``[A_k; b_k]`` ((D+1) x D) and ``W_k`` (D x D), each flattened in C order.
        The regression is linear in them, so the loop mixes the rows by ``h`` first."""
        D, K = len(self.origin), self.W.shape[0]
        side = lambda M: M.reshape(len(M), K, D).transpose(1, 0, 2).reshape(K, -1)  # noqa: E731
        return np.ascontiguousarray(np.hstack([side(self.B), side(np.vstack([self.A, self.b[None]])),
                                               self.W.reshape(K, -1)]))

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

    def saturation(self, log_n: np.ndarray, radius: float) -> np.ndarray:
        """Per-state factors ``s_k = min(1, radius / m_k(x))`` (N, K), ``m_k`` the Mahalanobis
        distance of ``x`` from state k's position Gaussian, read off ``log_n = log N_k(x)``
        (:meth:`log_density_h`): ``m_k^2 = -2 (log N_k(x) - log N_k(mu_k))``. 1 within
        ``radius``; see :meth:`velocity_h`."""
        m2 = np.maximum(-2.0 * (log_n - self.log_norm), 0.0)
        with np.errstate(divide="ignore"):
            return np.minimum(1.0, radius / np.sqrt(m2))

    def velocity_h(self, h: np.ndarray, x1: np.ndarray, s: np.ndarray | None = None) -> np.ndarray:
        """Desired velocity ``v_hat`` (N, D): activations ``h`` (N, K), homogeneous ``x1``.

        With saturation factors ``s`` (N, K) (:meth:`saturation`), state k's regression term
        ``S_vx S_x^-1 (x - mu_x)`` is scaled by ``s_k``: ``v_k = mu_v + s_k (x1 B_k - mu_v)``.
        A Gaussian's regression is local; extrapolated far from its state, a state whose
        demonstrations spread apart is an unstable node that carries a point off exponentially
        (docs/algorithm.md section 4)."""
        if s is None:
            return self.mix(h, x1 @ self.B)
        return self.mix(h * s, x1 @ self.B) + (h * (1.0 - s)) @ self.mu_v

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
