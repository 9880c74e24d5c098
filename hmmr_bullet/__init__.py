"""hmmr_bullet: learn several kinds of trajectory from a few demonstrations and reproduce the
right kind, chosen by where it starts (HMM + modified GMR, Calinon et al. 2010, GMM-GMR),
then execute it on a simulated Baxter arm in PyBullet.

The math core (scenario, learning, activation, rollout, metrics) imports neither PyBullet
nor matplotlib.
"""

from .activation import RULES
from .dataio import load_demonstrations
from .errors import DataError, HmmrError, ModelError, ScenarioError
from .learning import FitReport, TrajectoryModel, savgol_velocity
from .rollout import GMR, Rollout, gaussian_condition
from .scenario import Demonstrations, Scenario

METHODS = tuple(RULES)
__version__ = "0.1.0"
__all__ = ["Scenario", "Demonstrations", "TrajectoryModel", "FitReport", "Rollout", "GMR", "RULES", "METHODS",
           "gaussian_condition", "savgol_velocity", "load_demonstrations", "HmmrError", "ScenarioError", "DataError",
           "ModelError"]
