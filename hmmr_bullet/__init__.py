"""hmmr_bullet: learn several kinds of trajectory from a few demonstrations and reproduce the
right kind, chosen by where it starts (HMM + modified GMR, Calinon et al. 2010, GMM-GMR),
then execute it on a simulated arm in PyBullet.

Layout (imports run one way: cli -> output -> experiments -> scenario/data -> core; robot
beside core): ``core`` (model, activation rules, GMR, rollout, metrics; no PyBullet, no
matplotlib), ``data``, ``scenario``, ``robot``, ``experiments``, ``output``, ``cli``.
"""

from ._version import __version__
from .core import GMR, METHODS, RULES, FitReport, Rollout, TrajectoryModel, gaussian_condition, savgol_velocity
from .data import Demonstrations, load_demonstrations
from .errors import DataError, FitWarning, HmmrError, ModelError, NotFittedError, ScenarioError
from .scenario import Scenario

__all__ = ["Scenario", "Demonstrations", "TrajectoryModel", "FitReport", "Rollout", "GMR", "RULES", "METHODS",
           "gaussian_condition", "savgol_velocity", "load_demonstrations", "HmmrError", "ScenarioError", "DataError",
           "ModelError", "NotFittedError", "FitWarning", "__version__"]
