"""The map from scenario units into a robot's workspace box (pure numpy, no PyBullet)."""

import numpy as np
import pytest

from hmmr_bullet.errors import ScenarioError
from hmmr_bullet.robot import ROBOTS, WorkspaceMap

PLANES = {"xy": (0, 1), "yz": (1, 2), "xz": (0, 2)}


def v_paths() -> list[np.ndarray]:
    """Two 2-D straight arms from a common start (scenario units), wider than tall."""
    s = np.linspace(0, 1, 50)[:, None]
    return [np.array([2.0, 1.0]) + s * [-3.5, 7.0], np.array([2.0, 1.0]) + s * [3.5, 7.0]]


def s_paths() -> list[np.ndarray]:
    """Two crossing 3-D S curves (scenario units)."""
    u = np.linspace(0, 1, 80)
    return [np.stack([0.6 * u + a * 0.5 * np.sin(2 * np.pi * u), a * 1.8 * np.sin(2 * np.pi * u), 4.5 * u], axis=1)
            for a in (1.0, -1.0)]


def assert_undistorted(w: WorkspaceMap, p: np.ndarray) -> None:
    """Distances scale by ``w.scale`` in every direction: the shape is not distorted."""
    mapped = w.to_world(p)
    d_src = np.linalg.norm(p[:, None] - p[None], axis=-1)
    d_dst = np.linalg.norm(mapped[:, None] - mapped[None], axis=-1)
    np.testing.assert_allclose(d_dst, w.scale * d_src, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("robot", sorted(ROBOTS))
@pytest.mark.parametrize("plane", sorted(PLANES))
def test_a_2d_map_fills_80_percent_of_the_box_on_its_plane(robot, plane):
    d = ROBOTS[robot]
    paths = v_paths()
    w = WorkspaceMap.fit(paths, centre=d.workspace_centre, size=d.workspace_size, plane=plane)
    axes, size = PLANES[plane], np.array(d.workspace_size)
    assert w.axes == axes
    pts = np.vstack(paths)
    mapped = w.to_world(pts)
    assert not w.outside(mapped).any()
    # the tighter of the two axes is filled to 80 %, the other at most
    fill = (mapped.max(0) - mapped.min(0))[list(axes)] / size[list(axes)]
    assert fill.max() == pytest.approx(0.8, rel=1e-12) and fill.min() <= 0.8
    # centred in the box, and off the plane every point sits at the box centre
    np.testing.assert_allclose((mapped.max(0) + mapped.min(0)) / 2, d.workspace_centre, atol=1e-12)
    off = ({0, 1, 2} - set(axes)).pop()
    np.testing.assert_array_equal(mapped[:, off], d.workspace_centre[off])
    for p in paths:
        assert_undistorted(w, p)


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_a_3d_map_keeps_the_aspect_ratio(robot):
    d = ROBOTS[robot]
    paths = s_paths()
    w = WorkspaceMap.fit(paths, centre=d.workspace_centre, size=d.workspace_size)
    assert w.axes == (0, 1, 2)
    mapped = w.to_world(np.vstack(paths))
    assert not w.outside(mapped).any()
    fill = (mapped.max(0) - mapped.min(0)) / np.array(d.workspace_size)
    assert fill.max() == pytest.approx(0.8, rel=1e-12)
    for p in paths:
        assert_undistorted(w, p)


def test_a_given_scale_is_kept_and_a_path_leaving_the_box_is_reported():
    d = ROBOTS["baxter"]
    w = WorkspaceMap.fit(v_paths(), centre=d.workspace_centre, size=d.workspace_size, plane="yz", scale=0.05)
    assert w.scale == 0.05
    # 0.05 m per unit: 1 unit above the data's centre is 5 cm above the box centre
    top = w.to_world(w.origin + np.array([0.0, 1.0]))
    np.testing.assert_allclose(top - d.workspace_centre, [0.0, 0.0, 0.05], atol=1e-15)
    far = w.to_world(np.array([[2.0, 1.0], [2.0, 40.0]]))
    assert w.outside(far).tolist() == [False, True]
    edge = np.array(d.workspace_centre) + np.array(d.workspace_size) / 2
    assert w.outside(np.vstack([edge, edge + 1e-6])).tolist() == [False, True]  # the box's faces are in it


def test_paths_of_zero_extent_cannot_be_fitted():
    d = ROBOTS["baxter"]
    with pytest.raises(ScenarioError, match=r"^my\.toml: \[robot\] scale: cannot fit paths of zero extent"):
        WorkspaceMap.fit([np.ones((5, 2))], centre=d.workspace_centre, size=d.workspace_size, source="my.toml")


def test_paths_too_wide_for_the_smallest_scale_are_refused():
    """Paths 1e6 units wide would shrink a 2-unit motion to about a micrometre on the arm."""
    d = ROBOTS["baxter"]
    paths = [np.array([[0.0, 0.0], [2.0, 1.0]]), np.array([[1e6, 1e6]])]
    with pytest.raises(ScenarioError, match=r"^m\.npz: \[robot\] scale: the paths span 1e\+06 units, "
                                            r"which fill the box at 4\.\de-07 m per unit, below 1e-06"):
        WorkspaceMap.fit(paths, centre=d.workspace_centre, size=d.workspace_size, source="m.npz")
    w = WorkspaceMap.fit(paths, centre=d.workspace_centre, size=d.workspace_size, scale=1e-6, source="m.npz")
    assert w.scale == 1e-6  # a scale given is the user's


@pytest.mark.parametrize("plane", sorted(PLANES))
def test_to_scenario_inverts_to_world_and_projects_onto_the_plane(plane):
    c, z = np.array([0.6, 0.2, 0.1]), np.array([0.4, 0.4, 0.4])
    for paths in (v_paths(), s_paths()):
        w = WorkspaceMap.fit(paths, centre=c, size=z, plane=plane)
        p = np.vstack(paths)
        np.testing.assert_allclose(w.to_scenario(w.to_world(p)), p, rtol=0, atol=1e-12)
    off = w.to_world(p)  # 3-D paths: every axis is the scenario's
    w2 = WorkspaceMap.fit(v_paths(), centre=c, size=z, plane=plane)
    q = w2.to_world(v_paths()[0])
    normal = [a for a in range(3) if a not in PLANES[plane]][0]
    q[:, normal] += 0.05  # off the plane: projected back onto it
    np.testing.assert_allclose(w2.to_scenario(q), v_paths()[0], rtol=0, atol=1e-12)
    assert off.shape[1] == 3


def test_a_1d_path_runs_along_the_planes_first_axis_and_4d_is_one_line():
    c, z = np.array([0.6, 0.2, 0.1]), np.array([0.4, 0.4, 0.4])
    line = np.linspace(-1.0, 2.0, 30)[:, None]
    w = WorkspaceMap.fit([line], centre=c, size=z, plane="yz")
    world = w.to_world(line)
    np.testing.assert_allclose(world[:, [0, 2]], np.tile(c[[0, 2]], (30, 1)), rtol=0, atol=0)  # only y moves
    np.testing.assert_allclose(np.ptp(world[:, 1]), 0.8 * z[1])
    np.testing.assert_allclose(w.to_scenario(world), line, rtol=0, atol=1e-12)
    with pytest.raises(ScenarioError, match=r"^m4\.npz: 4-D paths: an arm's workspace has 3 axes"):
        WorkspaceMap.fit([np.zeros((5, 4)) + np.arange(5)[:, None]], centre=c, size=z, source="m4.npz")
