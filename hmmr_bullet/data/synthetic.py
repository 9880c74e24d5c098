"""Demonstrations as plain arrays, and seeded synthetic ones made from noise-free trajectories.

A synthetic demonstration is the expected (noise-free) trajectory of its type plus noise
(docs/algorithm.md section 1). Velocities are ``np.gradient`` of the clean positions; the
noise model then says what is perturbed:

* ``iid_xv``: N(0, variance) on every position and every velocity sample;
* ``iid_x``: the same on positions, velocities by finite differences of the noisy positions;
* ``smooth``: a random low-frequency deformation (``harmonics`` sine/cosine terms) of the
  same variance at every time, with its exact derivative added to the velocity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

NOISE_MODELS = ("iid_xv", "iid_x", "smooth")


@dataclass
class Demonstrations:
    """Demonstrations, one entry per demonstration.

    Attributes
    ----------
    positions, velocities : list of ndarray, shape (T_n, D)
        Positions (user or scenario units) and velocities (units/s).
    labels : ndarray of int, shape (n,)
        Index of each demonstration's type in ``type_names``.
    type_names : tuple of str
    dt : float
        Time step (s).
    columns : tuple of str, optional
        Names of the position coordinates (a CSV's columns), if known.
    """

    positions: list[np.ndarray]
    velocities: list[np.ndarray]
    labels: np.ndarray
    type_names: tuple[str, ...]
    dt: float
    columns: tuple[str, ...] | None = None

    @property
    def features(self) -> list[np.ndarray]:
        """``[x, xdot]`` arrays, ``(T, 2D)`` each, as the HMM sees them."""
        return [np.hstack([x, v]) for x, v in zip(self.positions, self.velocities)]


def synthesise(clean: Sequence[np.ndarray], type_names: Sequence[str], dt: float, *, per_type: int, noise: str,
               variance: float, harmonics: int, seed: int) -> Demonstrations:
    """``per_type`` noisy demonstrations of each noise-free trajectory in ``clean``.

    Parameters
    ----------
    clean : sequence of ndarray, shape (T, D)
        The expected trajectory of each type, sampled every ``dt`` seconds.
    type_names : sequence of str
        One name per entry of ``clean``.
    dt : float
        Time step (s).
    per_type : int
        Demonstrations per type.
    noise : {"iid_xv", "iid_x", "smooth"}
        The noise model (module docstring).
    variance : float
        Noise variance (units^2).
    harmonics : int
        Number of harmonics of the ``smooth`` model.
    seed : int
        Seed of the noise; the same seed gives the same demonstrations.

    Returns
    -------
    Demonstrations
    """
    rng = np.random.default_rng(seed)
    sd = math.sqrt(variance)
    pos, vel, labels = [], [], []
    for k, x_clean in enumerate(clean):
        T, D = x_clean.shape
        u = np.linspace(0.0, 1.0, T)
        v_clean = np.gradient(x_clean, dt, axis=0)
        for _ in range(per_type):
            if noise == "iid_xv":
                x = x_clean + rng.normal(0.0, sd, x_clean.shape)
                v = v_clean + rng.normal(0.0, sd, x_clean.shape)
            elif noise == "iid_x":
                x = x_clean + rng.normal(0.0, sd, x_clean.shape)
                v = np.gradient(x, dt, axis=0)
            elif noise == "smooth":  # sum of M random harmonics with total variance `variance` at every u
                m = np.arange(1, harmonics + 1)
                a, b = (rng.normal(0.0, sd / math.sqrt(m.size), (m.size, D)) for _ in range(2))
                ph = np.pi * np.outer(u, m)  # (T, M)
                x = x_clean + np.sin(ph) @ a + np.cos(ph) @ b
                dph = np.pi * m / ((T - 1) * dt)
                v = v_clean + (np.cos(ph) * dph) @ a - (np.sin(ph) * dph) @ b
            else:
                raise ValueError(f"noise: expected one of {', '.join(NOISE_MODELS)}, got {noise!r}")
            pos.append(x)
            vel.append(v)
            labels.append(k)
    return Demonstrations(pos, vel, np.asarray(labels), tuple(type_names), dt)
