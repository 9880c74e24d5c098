import logging
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"

# hmmlearn logs numerically tiny likelihood decreases; the fit report covers convergence.
logging.getLogger("hmmlearn").setLevel(logging.ERROR)


@pytest.fixture(scope="session")
def scenario_dir() -> Path:
    return SCENARIOS
