"""`hmmr-bullet sim --model` on every arm (Baxter, Panda, iiwa) end to end: a model fitted from
CSV demonstrations runs on each, the exported joint trajectories are right by an independent
forward kinematics (yourdfpy), bad input is one line, and `hmmr-bullet robots` lists every arm."""

from __future__ import annotations

import csv
import json
import re

import numpy as np
import pytest
import yourdfpy

from hmmr_bullet import Scenario
from hmmr_bullet.cli import main
from hmmr_bullet.robot import ROBOTS, fk_independent, robot_names

ARMS = robot_names()


@pytest.fixture(scope="module")
def csv_model(tmp_path_factory):
    """A model fitted by `hmmr-bullet fit` from V-shape demonstrations written as CSV files."""
    folder = tmp_path_factory.mktemp("demos")
    sc = Scenario.load("v_shape")
    d = sc.demonstrations(0)
    for n, (x, lab) in enumerate(zip(d.positions, d.labels)):
        with open(folder / f"demo{n}.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["t", "x", "y", "type"])
            w.writerows([f"{k * d.dt:.4f}", f"{p[0]:.5f}", f"{p[1]:.5f}", d.type_names[lab]] for k, p in enumerate(x))
    model = folder / "model.npz"
    assert main(["fit", "--demos", str(folder), "--out", str(model), "--n-states", "10"]) == 0
    return model


@pytest.fixture(scope="module", params=ARMS)
def model_run(request, csv_model, tmp_path_factory):
    """`sim --model` on every arm, physics, two starts, one method."""
    out = tmp_path_factory.mktemp(f"sim_{request.param}")
    assert main(["sim", "--model", str(csv_model), "--start", "2", "1", "--start", "1.6", "1", "--method", "calinon",
                 "--robot", request.param, "--no-progress", "--out", str(out)]) == 0
    return request.param, out


def test_sim_model_notes_a_run_that_ends_off_the_states(csv_model, tmp_path, capsys):
    """The start on the demonstrations ends near a state; one far beyond their box stays there.
    The map into the arm's box is the model's (its data, not the starts): the run from the
    first start is the same, to the byte, with the far start beside it and without."""
    base = ["sim", "--model", str(csv_model), "--start", "2", "1", "--method", "calinon", "--kinematic",
            "--no-progress", "--scale", "0.005"]
    assert main([*base, "--start", "40", "40", "--out", str(tmp_path / "both")]) == 0
    shown = capsys.readouterr().out
    assert re.search(r"note: 1 run\(s\) ended more than 5 standard deviations from every HMM state "
                     r"\(e\.g\. calinon from start1: \d+\.\d\)", shown), shown
    assert main([*base, "--out", str(tmp_path / "one")]) == 0
    run = "trajectories/calinon__start0.csv"
    assert (tmp_path / "both" / run).read_bytes() == (tmp_path / "one" / run).read_bytes()
    maps = [json.loads((tmp_path / f / "sim.json").read_text())["workspace"] for f in ("both", "one")]
    assert maps[0] == maps[1]


def test_sim_whose_targets_are_out_of_reach_writes_its_results_and_exits_2(csv_model, tmp_path, capsys):
    """At 10 m per unit the paths leave every arm's reach: the files say where, the exit code
    and one line say that the arm did not follow them."""
    code = main(["sim", "--model", str(csv_model), "--start", "2", "1", "--method", "calinon", "--scale", "10",
                 "--robot", "panda", "--kinematic", "--no-progress", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert re.search(r"the arm could not reach \d+ targets in 1 of 1 runs \(e\.g\. calinon from start0 \(2, 1\): \d+\)", err)
    assert "look at paths that leave the arm's reach: move the box nearer the arm" in err and "push" not in err
    rows = list(csv.DictReader((tmp_path / "sim.csv").open()))
    assert int(rows[0]["ik_failures"]) > 0


def test_sim_model_writes_every_output(model_run):
    name, out = model_run
    for f in ("sim.csv", "sim.json", "sim.png", "trajectories.npz", "trajectories/calinon__start0.csv",
              "trajectories/calinon__start0.json", "trajectories/calinon__start1.json"):
        assert (out / f).is_file(), f
    meta = json.loads((out / "sim.json").read_text())
    assert meta["robot"] == name and meta["mode"] == "physics"
    rows = list(csv.DictReader((out / "sim.csv").open()))
    assert len(rows) == 2 and all(r["ik_failures"] == "0" for r in rows)
    # a model run has no expected trajectory: the columns measured against one are empty
    assert {(r["rms_expected_m"], r["rms_expected_coord_m"], r["max_error_m"]) for r in rows} == {("", "", "")}
    assert all(0 < float(r["rms_commanded_m"]) < 2e-3 for r in rows)
    # the type each run produced, by the model's own labelled states (as reproduce --model says)
    assert {r["intended"] for r in rows} == {"-"} and {r["followed"] for r in rows} <= {"left", "right"}
    with open(out / "trajectories" / "calinon__start0.csv", newline="") as f:
        header = next(csv.reader(f))
    assert header[-3:] == ["ee_x", "ee_y", "ee_z"] and not any(c.startswith("expected_") for c in header)


def test_exported_joints_give_the_recorded_and_commanded_paths_by_yourdfpy(model_run):
    name, out = model_run
    d = ROBOTS[name]
    z = np.load(out / "trajectories.npz")
    assert list(z["joint_names"]) == list(d.joints) and str(z["robot"]) == name
    urdf = yourdfpy.URDF.load(str(d.urdf_file()), build_scene_graph=True, load_meshes=False)
    for r in range(len(z["method"])):
        fk = np.array([fk_independent(urdf, d, q) for q in z["q"][r]])
        assert np.abs(fk - z["achieved"][r]).max() < 1e-3  # the measured end effector, to < 1 mm
        assert np.linalg.norm(fk - z["commanded"][r], axis=1).max() < 2e-3  # physics tracks the command


def test_joint_trajectory_json_is_a_valid_trajectory(model_run):
    name, out = model_run
    d = ROBOTS[name]
    urdf = yourdfpy.URDF.load(str(d.urdf_file()), build_scene_graph=True, load_meshes=False)
    limits = {j.name: (j.limit.lower, j.limit.upper) for j in urdf.robot.joints if j.name in d.joints}
    msg = json.loads((out / "trajectories" / "calinon__start0.json").read_text())
    assert msg["joint_names"] == list(d.joints)
    t = np.array([p["time_from_start"]["sec"] + p["time_from_start"]["nanosec"] * 1e-9 for p in msg["points"]])
    assert t[0] == 0.0 and np.all(np.diff(t) > 0)
    np.testing.assert_allclose(np.diff(t)[:-1], 0.01, atol=1e-9)  # 100 Hz
    z = np.load(out / "trajectories.npz")
    assert t[-1] == pytest.approx(z["t"][-1], abs=1e-9)
    q = np.array([p["positions"] for p in msg["points"]])
    lo, hi = np.array([limits[j][0] for j in d.joints]), np.array([limits[j][1] for j in d.joints])
    assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)
    assert np.array([p["velocities"] for p in msg["points"]]).shape == q.shape


@pytest.mark.parametrize("argv, message", [
    (["--robot", "ur5"], "invalid choice: 'ur5'"),
    (["--start", "2", "1", "0"], "--start 2 1 0: 3 coordinates, but"),
    (["--workspace-centre", "3", "3", "3"], "is out of reach"),
    (["--workspace-size", "0", "1", "1"], "--workspace-size: expected a number in (0, 10], got '0'"),
    (["--rate", "0"], "--rate: expected a number in [1, 10000], got '0'"),
    (["--time-scale", "0"], "--time-scale: expected a number in (0, 100], got '0'"),
    (["--seed", "3"], "--seed has no effect with --model"),
])
def test_bad_sim_model_input_is_one_line(csv_model, tmp_path, capsys, argv, message):
    base = ["sim", "--model", str(csv_model), "--method", "calinon", "--no-progress", "--out", str(tmp_path)]
    if "--start" not in argv:
        base += ["--start", "2", "1"]
    try:
        code = main(base + argv)
    except SystemExit as e:  # argparse's own errors
        code = e.code
    assert code == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err


def test_a_file_that_is_not_a_model_is_one_line(tmp_path, capsys):
    bad = tmp_path / "notes.npz"
    bad.write_text("not a model")
    assert main(["sim", "--model", str(bad), "--start", "2", "1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "notes.npz: not a model file" in err and err.count("\n") == 1


def test_an_unknown_robot_in_a_scenario_lists_the_known_ones(tmp_path, scenario_dir, capsys):
    text = (scenario_dir / "v_shape.toml").read_text().replace('model = "baxter"', 'model = "ur5"')
    (tmp_path / "v.toml").write_text(text)
    assert main(["sim", str(tmp_path / "v.toml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "[robot] model: expected one of 'baxter', 'panda', 'iiwa'" in err and err.count("\n") == 1


def test_robots_lists_every_arm(capsys):
    assert main(["robots"]) == 0
    out = capsys.readouterr().out
    for name in ARMS:
        assert name in out and ROBOTS[name].ee_link in out


def test_sim_model_of_four_coordinates_is_one_line(tmp_path, capsys):
    from hmmr_bullet import TrajectoryModel

    t = np.linspace(0, 1, 40)
    x = np.concatenate([np.stack([np.sin(3 * t + k) for k in range(4)], axis=1) for _ in range(3)])
    TrajectoryModel(4, random_state=0).fit(x, dt=t[1] - t[0], lengths=[40] * 3).save(tmp_path / "m4.npz")
    code = main(["sim", "--model", str(tmp_path / "m4.npz"), "--start", "0", "0", "0", "0", "--method", "hmmr",
                 "--kinematic", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "m4.npz: 4-D paths: an arm's workspace has 3 axes" in err, err


def test_sim_model_of_a_1khz_recording_steps_the_physics_once_per_point(tmp_path, capsys):
    """1 ms points at time scale 4 last 4 ms, under the 1/240 s physics step: the run raises
    the physics rate to one step per point, says so, and keeps to its time stamps."""
    from hmmr_bullet import TrajectoryModel

    t = np.arange(200) * 0.001
    x = np.concatenate([np.stack([np.sin(8 * t) + k * 0.01, np.cos(8 * t)], axis=1) for k in range(3)])
    TrajectoryModel(4, random_state=0).fit(x, dt=0.001, lengths=[200] * 3).save(tmp_path / "m1k.npz")
    out = tmp_path / "out"
    assert main(["sim", "--model", str(tmp_path / "m1k.npz"), "--start", "0", "1", "--method", "hmmr",
                 "--no-progress", "--out", str(out)]) == 0
    assert "note: physics at 250 Hz, not 240 Hz: one step per path point of 4 ms" in capsys.readouterr().out
    meta = json.loads((out / "sim.json").read_text())
    assert meta["physics_rate_hz"] == 250 and meta["dt_s"] == pytest.approx(0.004)
    with open(out / "trajectories" / "hmmr__start0.csv", newline="") as f:
        times = [float(r["t"]) for r in csv.DictReader(f)]
    assert times[-1] == pytest.approx(199 * 0.004)
