"""The map from scenario units into the workspace box (pure numpy)."""

import numpy as np
import pytest

from hmmr_bullet import Scenario
from hmmr_bullet.experiments.sim import workspace_map
from hmmr_bullet.scenario import shipped_scenarios


@pytest.mark.parametrize("name", [p.stem for p in shipped_scenarios()])
def test_workspace_map_keeps_aspect_ratio_and_fits_the_box(scenario_dir, name):
    sc = Scenario.load(scenario_dir / f"{name}.toml")
    w = workspace_map(sc)
    paths = [t.dense(300) for t in sc.types]
    for p in paths:
        mapped = w.to_world(p)
        assert not w.outside(mapped).any()
        # distances scale by one factor in every direction: the shape is not distorted
        d_src = np.linalg.norm(np.diff(p, axis=0), axis=1)
        d_dst = np.linalg.norm(np.diff(mapped, axis=0), axis=1)
        np.testing.assert_allclose(d_dst, w.scale * d_src, rtol=1e-9, atol=1e-12)
    if sc.dim == 2:  # drawn on the y-z plane: x stays at the box centre
        np.testing.assert_allclose(w.to_world(paths[0])[:, 0], w.centre[0])
    if name == "s_shape":
        assert w.scale == pytest.approx(0.12)


def test_a_path_leaving_the_box_is_reported(scenario_dir):
    w = workspace_map(Scenario.load(scenario_dir / "v_shape.toml"))
    far = w.to_world(np.array([[2.0, 1.0], [2.0, 40.0]]))
    assert w.outside(far).tolist() == [False, True]
