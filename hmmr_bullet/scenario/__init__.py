"""Scenario files: the schema, the typed configuration, the trajectory types, and loading."""

from .config import (DemonstrationConfig, ExperimentsConfig, ModelConfig, ReproductionConfig, RobotConfig,
                     ScoringConfig, SweepConfig)
from .scenario import Scenario, Start, find_scenario, shadowing, shadowing_note, shipped_scenarios
from .types import DemonstratedType, TrajectoryType

__all__ = ["Scenario", "Start", "find_scenario", "shadowing", "shadowing_note", "shipped_scenarios", "TrajectoryType", "DemonstratedType",
           "DemonstrationConfig", "ModelConfig", "ReproductionConfig", "ScoringConfig", "SweepConfig",
           "ExperimentsConfig", "RobotConfig"]
