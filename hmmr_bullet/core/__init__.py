"""The math core: fit an HMM on ``[x, xdot]``, activate its states, regress and integrate.

numpy, scipy, scikit-learn and hmmlearn only: no PyBullet, no matplotlib (a test checks),
so the core runs in a notebook or on a real robot's computer.
"""

from .activation import METHODS, RULES, ActivationRule
from .gmr import GMR, gaussian_condition
from .model import FitReport, TrajectoryModel
from .rollout import Rollout, rollout
from .velocity import savgol_velocity

__all__ = ["METHODS", "RULES", "ActivationRule", "GMR", "gaussian_condition", "FitReport", "TrajectoryModel",
           "Rollout", "rollout", "savgol_velocity"]
