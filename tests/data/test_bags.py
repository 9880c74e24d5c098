"""Demonstrations from ROS bags (hmmr_bullet.data.bags): ROS 1 and ROS 2 (mcap, sqlite3),
JointState through the arm's forward kinematics, poses as they are, type folders, pauses."""

import numpy as np
import pytest

from hmmr_bullet.data.bags import still_steps
from hmmr_bullet.data.files import load_demonstrations
from hmmr_bullet.errors import DataError, RobotError
from hmmr_bullet.experiments.fit import FitRequest, fit_files
from hmmr_bullet.robot.kinematics import arm_kinematics


def test_joint_states_become_end_effector_positions_by_name(ros_bags):
    res = fit_files(FitRequest(str(ros_bags.panda_types), n_states=6, topic="/joint_states", robot="panda"))
    d, arm = res.demos, ros_bags.panda
    assert d.type_names == ("left", "right") and d.labels.tolist() == [0, 0, 0, 1, 1, 1]
    assert d.dt == pytest.approx(1 / ros_bags.RATE) and d.columns == ("x", "y", "z")
    _, fk = arm_kinematics(arm.urdf_file(), arm.ee_link, arm.joints)
    np.testing.assert_allclose(d.positions[0][0], fk(ros_bags.home[None])[0], atol=1e-9)  # at home first
    ends = np.array([x[-1] for x in d.positions])
    assert np.linalg.norm(ends[:3].mean(0) - fk(ros_bags.left[None])[0]) < 0.03
    assert np.linalg.norm(ends[3:].mean(0) - fk(ros_bags.right[None])[0]) < 0.03
    assert res.model.robot_ == "panda"


def _ros1_pose_bag(ros_bags, path, frame):
    """A ROS 1 bag of 40 PoseStamped messages in ``frame``, and their positions."""
    st = ros_bags.ros1
    PS, P, Q, Pt = (st.types[f"geometry_msgs/msg/{k}"] for k in ("PoseStamped", "Pose", "Quaternion", "Point"))
    t = np.arange(40) / ros_bags.RATE
    xyz = np.stack([0.5 + 0.1 * t, 0.2 * t**2, 0.3 + 0 * t], axis=1)
    msgs = [(1.0 + tk, PS(header=ros_bags.header(st, 1.0 + tk, frame),
                          pose=P(position=Pt(x=a, y=b, z=c), orientation=Q(x=0, y=0, z=0, w=1))))
            for tk, (a, b, c) in zip(t, xyz)]
    return ros_bags.write(path, "/ee_pose", "geometry_msgs/msg/PoseStamped", msgs, ros1=True), xyz


def test_poses_from_a_ros1_bag_and_the_frame_check(ros_bags, tmp_path):
    bag, xyz = _ros1_pose_bag(ros_bags, tmp_path / "pose.bag", "world")
    d = load_demonstrations(bag, bags=FitRequest(str(bag), topic="/ee_pose", frame="world").bag_topic())
    np.testing.assert_allclose(d.positions[0], xyz, atol=1e-9)
    with pytest.raises(DataError, match=r"pose.bag: message 0 on /ee_pose: frame 'world', expected 'base' \(--frame\)"):
        load_demonstrations(bag, bags=FitRequest(str(bag), topic="/ee_pose", frame="base").bag_topic())


def test_poses_for_an_arm_are_in_its_base_frame_or_named_by_frame(ros_bags, tmp_path):
    """With --robot the poses run on that arm as positions in its base frame (the URDF root):
    poses in another named frame are refused unless --frame names it; an empty frame_id
    claims nothing and is read."""
    def read(frame, given=None):
        bag, _ = _ros1_pose_bag(ros_bags, tmp_path / f"{frame.strip('/') or 'none'}-{given}-{len(frame)}.bag", frame)
        return load_demonstrations(bag, bags=FitRequest(str(bag), topic="/ee_pose", robot="panda",
                                                        frame=given).bag_topic())

    with pytest.raises(DataError, match=r"camera-None-6.bag: message 0 on /ee_pose: frame 'camera', not the base frame "
                                        r"'panda_link0' of the arm the poses will run on \(Franka Panda, link "
                                        r"panda_grasptarget\); give --frame camera if the two are the same$"):
        read("camera")
    for frame, given in (("camera", "camera"), ("panda_link0", None), ("/panda_link0", None), ("", None),
                         ("/camera", "camera")):  # ROS 1's tf named frames with a leading slash
        assert len(read(frame, given).positions) == 1
    with pytest.raises(DataError, match=r"frame 'camera', not the base frame 'base' of the arm the poses will run on \(Baxter \(right arm\)"):
        bag, _ = _ros1_pose_bag(ros_bags, tmp_path / "b.bag", "camera")
        load_demonstrations(bag, bags=FitRequest(str(bag), topic="/ee_pose", robot="baxter", arm="right").bag_topic())


def _pose_bag(ros_bags, path, t, xyz, epoch=0):
    """A ROS 2 bag of PoseStamped messages stamped ``epoch + 1 + t`` s (exact nanoseconds)."""
    st = ros_bags.ros2
    PS, P, Q, Pt = (st.types[f"geometry_msgs/msg/{k}"] for k in ("PoseStamped", "Pose", "Quaternion", "Point"))
    msgs = []
    for tk, (a, b, c) in zip(t, xyz):
        h = ros_bags.header(st, 1.0 + tk, "world")
        h.stamp.sec += epoch
        msgs.append((epoch + 1.0 + tk, PS(header=h, pose=P(position=Pt(x=a, y=b, z=c), orientation=Q(x=0, y=0, z=0, w=1)))))
    return ros_bags.write(path, "/ee_pose", "geometry_msgs/msg/PoseStamped", msgs)


def test_bags_stamped_in_unix_time_read_as_from_zero(ros_bags, tmp_path):
    """Recorders stamp Unix time (1.7e9 s, beyond the bound of positions): a demonstration's
    time counts from its first message, taken from the exact nanoseconds."""
    t = np.arange(40) / ros_bags.RATE
    xyz = np.stack([0.5 + 0.1 * t, 0.2 * t**2, 0.3 + 0 * t], axis=1)
    read = [load_demonstrations(bag, bags=FitRequest(str(bag), topic="/ee_pose").bag_topic())
            for bag in (_pose_bag(ros_bags, tmp_path / "small", t, xyz),
                        _pose_bag(ros_bags, tmp_path / "unix", t, xyz, epoch=1_700_000_000))]
    assert read[1].dt == read[0].dt == pytest.approx(1 / ros_bags.RATE, rel=1e-12)
    np.testing.assert_array_equal(read[1].positions[0], read[0].positions[0])
    np.testing.assert_allclose(read[1].positions[0], xyz, atol=1e-9)


def test_a_long_recording_is_cut_at_its_pauses(ros_bags, tmp_path):
    t1, q1 = ros_bags.joint_path(ros_bags.home, ros_bags.left)
    t2, q2 = ros_bags.joint_path(ros_bags.left, ros_bags.home)
    t = np.concatenate([t1, t1[-1] + 1.0 + t2])  # 1 s still between the two motions
    bag = ros_bags.write(tmp_path / "long", "/joint_states", "sensor_msgs/msg/JointState",
                         ros_bags.joint_states(t, np.vstack([q1, q2])))
    cut = load_demonstrations(bag, bags=FitRequest(str(bag), topic="/joint_states", robot="panda",
                                                   split_gap=0.5).bag_topic())
    whole = load_demonstrations(bag, bags=FitRequest(str(bag), topic="/joint_states", robot="panda").bag_topic())
    assert len(cut.positions) == 2 and len(whole.positions) == 1  # the 1 s without messages is a pause: bridged
    np.testing.assert_allclose(cut.positions[0][0], whole.positions[0][0])


def test_a_noisy_still_sensor_still_pauses(ros_bags, tmp_path):
    """A 500 Hz pose with 2 um of noise on every sample: over one 2 ms step the noise alone is a
    speed of about 1 mm/s, beyond 2 % of the motion's top speed, so a pause judged step by step
    never lasts the gap (one piece, read without a word); judged over 0.1 s it is a pause."""
    rate, rng = 500.0, np.random.default_rng(0)
    t = np.arange(int(7 * rate)) / rate
    s = np.clip(t - 0.5, 0, 2) / 2 - np.clip(t - 4.5, 0, 2) / 2  # still, 2 s out, still 2 s, 2 s back, still
    s = s * s * (3 - 2 * s)
    xyz = np.array([0.5, 0.0, 0.35]) + s[:, None] * np.array([0.0, 0.15, -0.1]) + rng.normal(0, 2e-6, (len(t), 3))
    bag = _pose_bag(ros_bags, tmp_path / "noisy", t, xyz)
    cut = load_demonstrations(bag, bags=FitRequest(str(bag), topic="/ee_pose", split_gap=1.0).bag_topic())
    assert len(cut.positions) == 2
    assert abs(len(cut.positions[0]) / rate - 3.5) < 0.05  # cut in the middle of the pause, 2.5-4.5 s


def test_a_pause_keeps_its_length_when_the_arm_stops_at_speed(ros_bags, tmp_path):
    """At constant speed into and out of a 1.0 s pause (500 Hz, 5 um of noise), the pause
    is 1.0 s long, not the 0.9 s left once the 0.1 s windows at its edges, which reach into
    the motion, are taken off: a --split-gap just under 1 s cuts there, one just over does not."""
    rate, rng = 500.0, np.random.default_rng(1)
    t = np.arange(int(6 * rate)) / rate
    s = np.clip((t - 0.5) / 1.5, 0, 1) - np.clip((t - 3.0) / 1.5, 0, 1)  # out by 2.0 s, still to 3.0 s, back
    xyz = np.array([0.5, 0.0, 0.35]) + s[:, None] * np.array([0.0, 0.15, -0.1]) + rng.normal(0, 5e-6, (len(t), 3))
    bag = _pose_bag(ros_bags, tmp_path / "stop", t, xyz)
    pieces = {gap: len(load_demonstrations(bag, bags=FitRequest(str(bag), topic="/ee_pose", split_gap=gap)
                                           .bag_topic()).positions) for gap in (0.97, 1.03)}
    assert pieces == {0.97: 2, 1.03: 1}


def test_a_turn_at_full_speed_is_no_pause_and_a_gap_below_two_windows_is_refused():
    """Across a V's turn at 0.2 m/s the displacement over 0.1 s nets out, but no step of it is
    slow: 2 ms of it is still, not the 0.1 s of the windows around it. A pause shorter than
    two windows cannot be told from such a turn: --split-gap refuses it."""
    rate = 500.0
    t = np.arange(0, 2, 1 / rate)
    x = np.abs(t - 1.0)[:, None] * np.array([[0.2, 0.0, 0.0]])
    assert still_steps(t, x).sum() / rate <= 0.004
    with pytest.raises(DataError, match=r"^--split-gap 0.1: give a pause in \[0.2, 1000\] s"):
        FitRequest("demos", topic="/ee_pose", split_gap=0.1).bag_topic()


def test_joint_states_of_an_arm_that_does_not_move_are_refused(ros_bags, tmp_path):
    """Joint states of a still arm (here micro-radians of noise on the Panda's home pose): the
    arm read is not the one that was taught (Baxter's left arm read from a recording of its
    right one gave a model of 5 um of noise, with exit 0)."""
    t = np.arange(60) / ros_bags.RATE
    q = np.asarray(ros_bags.home)[None] + np.random.default_rng(0).normal(0, 1e-6, (len(t), 7))
    bag = ros_bags.write(tmp_path / "still", "/joint_states", "sensor_msgs/msg/JointState", ros_bags.joint_states(t, q))
    with pytest.raises(DataError, match=r"still: on /joint_states the end effector of Franka Panda, link "
                                        r"panda_grasptarget moves 0.00\d+ mm in all: is it the arm that was recorded"):
        fit_files(FitRequest(str(bag), topic="/joint_states", robot="panda", n_states=3))


def test_a_ros2_bag_without_its_metadata_is_one_line_not_a_bag_skipped(ros_bags, tmp_path):
    import shutil

    demos = shutil.copytree(ros_bags.panda_types, tmp_path / "demos")
    (demos / "left" / "rec1" / "metadata.yaml").unlink()  # a recorder killed before it wrote it
    with pytest.raises(DataError, match=r"left/rec1: holds rec1\.\w+ but no metadata.yaml: not a complete ROS 2 bag "
                                        r"\(`ros2 bag reindex .*left/rec1` rebuilds it\)"):
        fit_files(FitRequest(str(demos), topic="/joint_states", robot="panda", n_states=3))


def test_bags_that_cannot_be_read_are_one_line(ros_bags, tmp_path):
    rec = ros_bags.panda_types / "left" / "rec0"
    with pytest.raises(DataError, match=r"rec0: no topic /tf \(topics: /joint_states\)"):
        fit_files(FitRequest(str(rec), topic="/tf", robot="panda"))
    with pytest.raises(DataError, match="is a JointState topic: give the arm"):
        fit_files(FitRequest(str(rec), topic="/joint_states"))
    with pytest.raises(DataError, match=r"rec0: --frame checks the frame of poses .* /joint_states carries joint states"):
        fit_files(FitRequest(str(rec), topic="/joint_states", robot="panda", frame="panda_link0"))
    with pytest.raises(DataError, match="^--robot reads ROS bags: give --topic too$"):  # the flags given, only
        fit_files(FitRequest(str(rec), robot="panda"))
    with pytest.raises(RobotError, match="^--arm right picks Baxter's side, and the arm here is panda: give --robot baxter with it"):
        fit_files(FitRequest(str(rec), topic="/joint_states", robot="panda", arm="right"))
    with pytest.raises(DataError, match="--urdf and --ee-link go together"):
        fit_files(FitRequest(str(rec), topic="/joint_states", urdf="x.urdf"))
    storage = next(f for f in rec.iterdir() if f.suffix in (".db3", ".mcap"))
    with pytest.raises(DataError, match=rf"{storage.name}: the storage file of a ROS 2 bag: give the bag's folder"):
        fit_files(FitRequest(str(storage), topic="/joint_states", robot="panda"))
    (tmp_path / "junk.bag").write_bytes(b"not a bag at all")
    with pytest.raises(DataError, match=r"junk.bag: not a readable ROS bag"):
        fit_files(FitRequest(str(tmp_path / "junk.bag"), topic="/joint_states", robot="panda"))
    # another arm's joint states: the Panda's joints are not in them
    bag = ros_bags.write(tmp_path / "other", "/joint_states", "sensor_msgs/msg/JointState",
                         ros_bags.joint_states(np.arange(10) / ros_bags.RATE, np.zeros((10, 2)), names=["a1", "a2"]))
    with pytest.raises(DataError, match=r"other: none of the 10 messages on /joint_states names a joint of Franka "
                                        r"Panda, link panda_grasptarget \(panda_joint1, .*panda_joint7\)"):
        fit_files(FitRequest(str(bag), topic="/joint_states", robot="panda"))
    # some of the arm's joints but not all: the message is broken, not another publisher's
    q = np.zeros((10, 2))
    bag = ros_bags.write(tmp_path / "part", "/joint_states", "sensor_msgs/msg/JointState",
                         ros_bags.joint_states(np.arange(10) / ros_bags.RATE, q, names=["panda_joint1", "a2"]))
    with pytest.raises(DataError, match=r"part: message 0 on /joint_states: no joint panda_joint2"):
        fit_files(FitRequest(str(bag), topic="/joint_states", robot="panda"))


def test_what_is_named_a_bag_but_is_none_is_one_line_never_skipped(ros_bags, tmp_path, fifo):
    """A pipe, a link to nothing or a folder without metadata named ``*.bag`` beside the bags,
    and a pipe for a bag's storage file (read, it would wait forever): each said by name."""
    import shutil

    def refused(make, message):
        demos = shutil.copytree(ros_bags.panda_types, tmp_path / "demos")
        make(demos / "left")
        with pytest.raises(DataError, match=message) as e:
            fit_files(FitRequest(str(demos), topic="/joint_states", robot="panda", n_states=3))
        assert "\n" not in str(e.value)
        shutil.rmtree(demos)

    refused(lambda d: fifo(str((d / "rec9.bag").relative_to(tmp_path))),
            r"left/rec9\.bag: a named pipe \(FIFO\), not a ROS bag .*; move it out of .*left$")
    refused(lambda d: (d / "gone.bag").symlink_to(d / "nowhere"), r"left/gone\.bag: a link to nothing, not a ROS bag")
    refused(lambda d: (d / "rec7.bag").mkdir(), r"left/rec7\.bag: a folder, not a ROS bag")
    refused(lambda d: fifo(str((d / "notes.csv").relative_to(tmp_path))),
            r"left/notes\.csv: a named pipe \(FIFO\), not a demonstration file")

    def storage_pipe(d):
        storage = next(f for f in (d / "rec0").iterdir() if f.suffix in (".db3", ".mcap"))
        storage.unlink()
        fifo(str(storage.relative_to(tmp_path)))

    refused(storage_pipe, r"left/rec0/rec0\.\w+: a named pipe \(FIFO\), not a file of a ROS bag$")


def test_a_gripper_s_own_joint_states_on_the_topic_are_skipped(ros_bags, tmp_path):
    """A gripper publishing its fingers' joint states on /joint_states between the arm's (two
    broadcasters on one topic): the arm's messages read as they would alone."""
    t, q = ros_bags.joint_path(ros_bags.home, ros_bags.left)
    arm = ros_bags.joint_states(t, q)
    fingers = ros_bags.joint_states(t + 0.5 / ros_bags.RATE, np.full((len(t), 2), 0.04),
                                    names=["panda_finger_joint1", "panda_finger_joint2"])
    both = ros_bags.write(tmp_path / "both", "/joint_states", "sensor_msgs/msg/JointState",
                          sorted(arm + fingers, key=lambda m: m[0]))
    alone = ros_bags.write(tmp_path / "alone", "/joint_states", "sensor_msgs/msg/JointState", arm)
    read = [load_demonstrations(b, bags=FitRequest(str(b), topic="/joint_states", robot="panda").bag_topic())
            for b in (both, alone)]
    np.testing.assert_array_equal(read[0].positions[0], read[1].positions[0])
    # a message named by its place among all the topic's: the arm's 5th is the bag's 9th
    q = q.copy()
    q[4, 2] = np.nan
    bad = ros_bags.write(tmp_path / "bad", "/joint_states", "sensor_msgs/msg/JointState",
                         sorted(ros_bags.joint_states(t, q) + fingers, key=lambda m: m[0]))
    with pytest.raises(DataError, match=r"bad: message 8 on /joint_states: joint panda_joint3 is nan"):
        load_demonstrations(bad, bags=FitRequest(str(bad), topic="/joint_states", robot="panda").bag_topic())


def test_a_folder_that_cannot_be_listed_beside_the_bags_holds_none(ros_bags, tmp_path, monkeypatch):
    """A lost+found beside the bags (a drive's root): no bag in it, not an error naming the
    folder of the bags."""
    import pathlib
    import shutil

    demos = shutil.copytree(ros_bags.panda_types / "left", tmp_path / "demos")
    (demos / "lost+found").mkdir()
    listing = pathlib.Path.iterdir

    def iterdir(self):
        if self.name == "lost+found":
            raise PermissionError(13, "Permission denied")
        return listing(self)

    monkeypatch.setattr(pathlib.Path, "iterdir", iterdir)
    d = load_demonstrations(demos, bags=FitRequest(str(demos), topic="/joint_states", robot="panda").bag_topic())
    assert len(d.positions) == len([p for p in demos.iterdir() if p.name.startswith("rec")])


def test_type_folders_work_for_csv_files_too(tmp_path):
    rng = np.random.default_rng(0)
    for kind, sign in (("up", 1.0), ("down", -1.0)):
        (tmp_path / kind).mkdir()
        for n in range(2):
            t = np.arange(30) * 0.01
            x = np.stack([t, sign * t + rng.normal(0, 1e-3, 30)], axis=1)
            np.savetxt(tmp_path / kind / f"d{n}.csv", np.column_stack([t, x]), delimiter=",", header="t,x,y",
                       comments="")
    d = load_demonstrations(tmp_path)
    assert d.type_names == ("down", "up") and d.labels.tolist() == [0, 0, 1, 1]
    (tmp_path / "up" / "d0.csv").write_text("t,x,y,type\n0,0,0,down\n0.01,0,0,down\n0.02,0,0,down\n0.03,0,0,down\n"
                                            "0.04,0,0,down\n")
    with pytest.raises(DataError, match=r"d0.csv: type 'down', but it is in the folder of type 'up'"):
        load_demonstrations(tmp_path)


def test_every_bag_layout_fits_the_same_model(ros_bags, tmp_path):
    # the same joint data as ROS 1, ROS 2 sqlite3, ROS 2 mcap, and a type folder mixing them
    rng = np.random.default_rng(3)
    recs = {kind: [ros_bags.joint_path(ros_bags.home, goal + rng.normal(0, 0.01, 7)) for _ in range(3)]
            for kind, goal in (("left", ros_bags.left), ("right", ros_bags.right))}
    layouts = {"ros1": [0, 0, 0], "sqlite3": [1, 1, 1], "mcap": [2, 2, 2], "mixed": [0, 1, 2]}
    models = {}
    for name, kinds in layouts.items():
        root = tmp_path / name
        for kind, rs in recs.items():
            (root / kind).mkdir(parents=True)
            for n, ((t, q), layout) in enumerate(zip(rs, kinds)):
                dest = root / kind / (f"rec{n}.bag" if layout == 0 else f"rec{n}")
                ros_bags.write(dest, "/joint_states", "sensor_msgs/msg/JointState",
                               ros_bags.joint_states(t, q, ros1=layout == 0), ros1=layout == 0, mcap=layout == 2)
        models[name] = fit_files(FitRequest(str(root), n_states=6, topic="/joint_states", robot="panda")).model
    ref = models["ros1"]
    for name, m in models.items():
        for key in ("means_", "covars_", "transmat_", "startprob_"):
            np.testing.assert_allclose(getattr(m, key), getattr(ref, key), rtol=1e-9, atol=1e-12, err_msg=name)
