import logging
from pathlib import Path

import pytest

from hmmr_bullet.experiments.table import TableConfig

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"

# hmmlearn logs numerically tiny likelihood decreases; the fit report covers convergence.
logging.getLogger("hmmlearn").setLevel(logging.ERROR)


def pytest_collection_modifyitems(items):
    # `make test` runs on every core (pytest-xdist, --dist loadgroup): the tests that read the
    # session's table go to one worker, so that it is built once, not once per worker
    for item in items:
        if "tables" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.xdist_group("tables"))


@pytest.fixture(scope="session")
def scenario_dir() -> Path:
    return SCENARIOS


#: the small table every table test shares (the `tables` fixture): the paper's three
#: scenarios, four methods (gmm for the crossing, calinon and hmmr for the verdicts)
SMALL_TABLE = TableConfig(scenarios=("v_shape", "s_shape", "m_shape"), methods=("gmm", "calinon", "hmmr", "bcf"),
                          seeds=(0, 1), grid=7, sweep_step=0.25, sim="kinematic")


@pytest.fixture(scope="session")
def fitted():
    """``fitted(scenario, seed=None)`` -> ``(Scenario, Demonstrations, TrajectoryModel)``, each
    (scenario, seed) fitted once per session. Tests must not modify what they get (copy it)."""
    from hmmr_bullet import Scenario
    from hmmr_bullet.experiments.reproduce import fit_scenario

    cache = {}

    def fit(name: str, seed: int | None = None):
        if (name, seed) not in cache:
            sc = Scenario.load(SCENARIOS / f"{name}.toml")
            cache[name, seed] = (sc, *fit_scenario(sc, seed))
        return cache[name, seed]

    return fit


@pytest.fixture(scope="session")
def tables(tmp_path_factory):
    """The small table with 1 worker (with figures) and with 2 worker processes (without),
    computed once per session: ``{workers: (TableResult, output folder)}``."""
    from hmmr_bullet.experiments.table import run_table
    from hmmr_bullet.output.report_set import write_table

    out = {}
    for workers in (1, 2):
        d = tmp_path_factory.mktemp(f"table{workers}")
        res = run_table(SMALL_TABLE, workers=workers, progress=False)
        out[workers] = (res, write_table(res, d, figures=workers == 1)[0].parent)
    return out
