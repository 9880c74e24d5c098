"""ROS bags end to end: fit on a Panda's /joint_states bags, run the model on the same arm
without restating it, write the run as a ROS 2 bag and read every number back."""

import json
import os

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from hmmr_bullet import TrajectoryModel
from hmmr_bullet.cli import main
from hmmr_bullet.robot import ROBOTS


def test_fit_on_bags_then_sim_on_the_same_arm_and_a_bag_out(ros_bags, tmp_path, capsys):
    model_file = tmp_path / "m.npz"
    assert main(["fit", "--demos", str(ros_bags.panda_types), "--topic", "/joint_states", "--robot", "panda",
                 "--n-states", "6", "--out", str(model_file)]) == 0
    model = TrajectoryModel.load(model_file)
    assert model.robot_ == "panda" and model.columns_ == ("x", "y", "z")
    start = model.means_[int(np.argmin(model.phase_)), :3]  # the recordings' start, in the Panda's base frame
    out, bag = tmp_path / "sim", tmp_path / "run_bag"
    args = ["sim", "--model", str(model_file), "--start", *map(str, start), "--method", "hmmr", "--kinematic",
            "--workers", "1", "--out", str(out), "--bag", str(bag), "--no-progress"]
    assert main(args) == 0
    assert "panda" in capsys.readouterr().out
    assert sorted(os.listdir(tmp_path)) == ["m.npz", "run_bag", "sim"]  # the bag's lock file beside it is gone
    assert json.loads((out / "sim.json").read_text())["robot"] == "panda"
    tr = np.load(out / "trajectories.npz")
    # metres in the arm's base frame: the model's path is commanded as it is (no map into a box)
    roll = model.reproduce(start, method="hmmr")
    np.testing.assert_allclose(tr["commanded"][0], roll.x[0], atol=1e-12)

    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        topics = {c.topic: c for c in reader.connections}
        assert set(topics) == {"/panda/joint_trajectory", "/joint_states", "/panda/ee_path"}
        msgs = {t: [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=[topics[t]])]
                for t in topics}
    states = msgs["/joint_states"]
    assert len(states) == tr["q"].shape[1]
    np.testing.assert_allclose([m.position for m in states], tr["q"][0], rtol=0, atol=0)
    np.testing.assert_allclose([m.velocity for m in states], tr["qd"][0], rtol=0, atol=0)
    assert list(states[0].name) == list(tr["joint_names"])
    stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in states])
    np.testing.assert_allclose(stamps - stamps[0], tr["t"], atol=1e-9)
    (traj,) = msgs["/panda/joint_trajectory"]
    exported = json.loads(next((out / "trajectories").glob("*.json")).read_text())
    assert list(traj.joint_names) == exported["joint_names"]
    np.testing.assert_allclose([p.positions for p in traj.points], [p["positions"] for p in exported["points"]],
                               rtol=0, atol=0)
    (path,) = msgs["/panda/ee_path"]
    np.testing.assert_allclose([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in path.poses],
                               tr["achieved"][0], rtol=0, atol=0)
    assert path.header.frame_id == "panda_link0"

    # --scale 1, the default said out loud, is the same run: the identity map on its own arm
    assert main([*args[:-5], "--scale", "1", "--out", str(tmp_path / "scale1")]) == 0
    np.testing.assert_array_equal(np.load(tmp_path / "scale1" / "trajectories.npz")["commanded"], tr["commanded"])

    # recorded metres and seconds stay so on another arm, centred in its box; --time-scale slows it
    assert main([*args[:-5], "--robot", "iiwa", "--time-scale", "2", "--out", str(tmp_path / "iiwa")]) == 0
    meta = json.loads((tmp_path / "iiwa" / "sim.json").read_text())
    assert meta["robot"] == "iiwa" and meta["workspace"]["scale_m_per_unit"] == 1.0
    assert meta["dt_s"] == 2 * model.dt_
    assert meta["workspace"]["centre_m"] == list(ROBOTS["iiwa"].workspace_centre)
    shift = np.load(tmp_path / "iiwa" / "trajectories.npz")["commanded"][0] - roll.x[0]
    np.testing.assert_allclose(shift, np.subtract(meta["workspace"]["centre_m"],
                                                  meta["workspace"]["scenario_origin"])[None].repeat(len(shift), 0),
                               atol=1e-12)


def test_sim_refuses_a_bag_path_it_would_remove_before_running(tmp_path, capsys):
    """A --bag folder holding the run's --out folder, or something other than a bag: one line
    at once (no run), and nothing removed."""
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "n.txt").write_text("precious")
    for bag, out, message in ((tmp_path / "notes", tmp_path / "o", f"--bag {tmp_path / 'notes'}: exists and is not a "
                                                                     "ROS 2 bag folder"),
                              (tmp_path / "up", tmp_path / "up" / "res", "holds the output folder"),
                              (tmp_path / "o2" / "trajectories" / "bag", tmp_path / "o2",
                               "lies in one of the run's own entries")):
        code = main(["sim", "v_shape", "--method", "hmmr", "--kinematic", "--no-progress", "--out", str(out),
                     "--bag", str(bag)])
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1 and message in err, err
        assert not (out / "sim.csv").exists()
    assert (tmp_path / "notes" / "n.txt").read_text() == "precious"


def test_sim_model_checks_the_bag_against_the_folder_it_names(tmp_path, monkeypatch, capsys):
    """Without --out a model run writes results/model-<arm>: a --bag there is refused before
    the arm moves."""
    monkeypatch.chdir(tmp_path)
    t = np.linspace(0, 1, 40)
    TrajectoryModel(3, random_state=0).fit([np.column_stack([t, t ** 2])], dt=0.025).save(tmp_path / "m.npz")
    code = main(["sim", "--model", "m.npz", "--start", "0", "0", "--method", "gmm", "--kinematic", "--no-progress",
                 "--bag", "results/model-baxter"])
    err = capsys.readouterr().err
    assert code == 2 and "--bag results/model-baxter: holds the output folder results/model-baxter" in err, err
    assert not (tmp_path / "results" / "model-baxter" / "sim.csv").exists()


def test_a_bag_model_of_an_unnamed_arm_keeps_its_metres_and_seconds(ros_bags, tmp_path, capsys):
    """Fitted from bags through the arm's own URDF (no --robot: the arm is not one we know) or
    from poses, a model is still metres and seconds: on the arm it runs on (Baxter by default)
    its path is moved into that arm's box, not scaled, and keeps its time step (it was scaled by
    1.47 and slowed 4 times)."""
    model_file = tmp_path / "m.npz"
    urdf = ROBOTS["panda"].urdf_file()
    assert main(["fit", "--demos", str(ros_bags.panda_types), "--topic", "/joint_states", "--urdf", str(urdf),
                 "--ee-link", ROBOTS["panda"].ee_link, "--n-states", "6", "--out", str(model_file)]) == 0
    model = TrajectoryModel.load(model_file)
    assert model.robot_ is None and model.units_ == "m"
    start = model.means_[int(np.argmin(model.phase_)), :3]
    out = tmp_path / "sim"
    assert main(["sim", "--model", str(model_file), "--start", *map(str, start), "--method", "hmmr", "--kinematic",
                 "--workers", "1", "--out", str(out), "--no-progress"]) == 0
    capsys.readouterr()
    meta = json.loads((out / "sim.json").read_text())
    assert meta["robot"] == "baxter" and meta["workspace"]["scale_m_per_unit"] == 1.0
    assert meta["dt_s"] == model.dt_
    shift = np.load(out / "trajectories.npz")["commanded"][0] - model.reproduce(start, method="hmmr").x[0]
    np.testing.assert_allclose(shift, shift[:1].repeat(len(shift), 0), atol=1e-12)  # moved, not scaled


def test_baxter_s_right_arm_fits_and_runs_where_it_was_taught(ros_bags, tmp_path, capsys):
    """Bags of Baxter's right arm (its joints only): `--arm right` reads that arm, the model
    keeps the side, and `sim --model` runs it there, the recorded metres as they are. Without
    `--arm`, the left arm's joints are not in the bags: one line."""
    right = ROBOTS["baxter_right"]
    q0 = np.asarray(right.home)
    demos = tmp_path / "demos" / "reach"
    for k, dq in enumerate((0.3, 0.35)):
        t, q = ros_bags.joint_path(q0, q0 + np.array([dq, 0.2, 0.0, -0.3, 0.0, 0.2, 0.0]))
        ros_bags.write(demos / f"rec{k}", "/robot/joint_states", "sensor_msgs/msg/JointState",
                       ros_bags.joint_states(t, q, names=list(right.joints)))
    model_file = tmp_path / "m.npz"
    fit = ["fit", "--demos", str(tmp_path / "demos"), "--topic", "/robot/joint_states", "--robot", "baxter",
           "--n-states", "4", "--out", str(model_file)]
    assert main(fit) == 2
    assert "names a joint of Baxter (left arm), link left_gripper (left_s0," in capsys.readouterr().err
    assert main([*fit, "--arm", "right"]) == 0
    model = TrajectoryModel.load(model_file)
    assert (model.robot_, model.arm_, model.units_) == ("baxter", "right", "m")
    start = model.means_[int(np.argmin(model.phase_)), :3]
    out = tmp_path / "sim"
    capsys.readouterr()
    assert main(["sim", "--model", str(model_file), "--start", *map(str, start), "--method", "hmmr", "--kinematic",
                 "--workers", "1", "--out", str(out), "--no-progress"]) == 0
    assert "Baxter (right arm)" in capsys.readouterr().out
    commanded = np.load(out / "trajectories.npz")["commanded"][0]
    np.testing.assert_allclose(commanded, model.reproduce(start, method="hmmr").x[0], atol=1e-12)  # the identity map
    # on the other side (--arm left) it runs as on another arm: moved into that arm's box, not scaled
    assert main(["sim", "--model", str(model_file), "--start", *map(str, start), "--method", "hmmr", "--kinematic",
                 "--arm", "left", "--workers", "1", "--out", str(tmp_path / "left"), "--no-progress"]) == 0
    assert "Baxter (left arm)" in capsys.readouterr().out
    shift = np.load(tmp_path / "left" / "trajectories.npz")["commanded"][0] - model.reproduce(start, method="hmmr").x[0]
    np.testing.assert_allclose(shift, shift[:1].repeat(len(shift), 0), atol=1e-12)
    assert shift[0, 1] > 0.3  # from in front of the right arm to in front of the left
    assert main(["sim", "--model", str(model_file), "--start", *map(str, start), "--robot", "panda", "--arm", "left",
                 "--out", str(tmp_path / "panda"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err == ("hmmr-bullet: error: --arm left picks Baxter's side, and the arm here is panda: give --robot "
                   "baxter with it, or leave --arm out\n")
