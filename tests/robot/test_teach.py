"""Kinesthetic teaching (robot/teach.py): the compliant arm floats and follows a hand; guided
recordings of two V arms stay within 5 mm of their guides; a recording is a ROS 2 bag of
/joint_states (with its end-effector CSV) that reads back number for number; the GUI's keys and its
loop (the keyboard scripted) start, stop and file recordings; bad guides are one line."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from hmmr_bullet.errors import DataError, HmmrError, OutputError, RobotError
from hmmr_bullet.robot import Arm, describe
from hmmr_bullet.robot.teach import (CSV_NAME, FOLLOW_TOL, START, CompliantArm, Guide, TeachSession, check_reach,
                                     guide_error, guide_files, guided_recording, next_recording, physics_rate,
                                     read_guide, type_name, write_recording)

RATE = 100.0
END = np.array([0.5, 0.0, 0.22])  # m: the V's bottom, in the Panda's box (centre 0.5, 0, 0.3)


def v_arm(y: float, dz: float = 0.0) -> Guide:
    """One arm of a V in the Panda's box: from (0.5, y, 0.45 + dz) down to END in 1.2 s,
    smooth-stepped (at rest at both ends), 25 samples."""
    t = np.linspace(0.0, 1.2, 25)
    s = np.clip((t - 0.1) / 1.0, 0, 1)
    s = s * s * (3 - 2 * s)
    a = np.array([0.5, y, 0.45 + dz])
    return Guide(t, a + s[:, None] * (END - a), f"v{y:+}")


def write_guide(path, rows, header="t,x,y,z"):
    path.write_text(header + "\n" + "".join(",".join(str(v) for v in r) + "\n" for r in rows))
    return path


@pytest.fixture(scope="module")
def panda():
    with Arm(describe("panda"), sim_rate=physics_rate(RATE)) as arm:
        yield arm


def test_physics_rate_is_a_multiple_of_the_sample_rate_from_240_hz():
    assert physics_rate(100.0) == 300.0
    assert physics_rate(120.0) == 240.0
    assert physics_rate(500.0) == 500.0
    with pytest.raises(HmmrError):
        physics_rate(0.0)


@pytest.mark.parametrize("y", [-0.15, 0.15])
def test_a_guided_recording_follows_its_guide_within_5_mm(panda, y):
    guide = v_arm(y)
    rec = guided_recording(panda, guide, RATE)
    t, q, qd, ee = rec.arrays()
    assert len(rec) == 121 and q.shape == (121, 7)
    np.testing.assert_allclose(np.diff(t), 1 / RATE, atol=1e-9)
    err = guide_error(rec, guide)
    assert err.max() < FOLLOW_TOL == 5e-3
    # it moved the whole way: from the V's top to its bottom
    assert np.linalg.norm(ee[0] - guide.x[0]) < 1e-3 and np.linalg.norm(ee[-1] - END) < 5e-3
    # the recorded joints are the arm's (PyBullet's FK of q is ee)
    np.testing.assert_allclose(panda.fk(q[60]), ee[60], atol=1e-9)


def test_the_compliant_arm_floats_where_it_is_left_and_a_hand_moves_it(panda):
    panda.reset_home()
    x0 = panda.ee_position()
    with CompliantArm(panda, RATE) as arm:
        for _ in range(100):  # 1 s with no hand: gravity compensated, it stays
            arm.advance()
        still = np.linalg.norm(panda.ee_position() - x0)
        for _ in range(30):  # 0.3 s of a 10 N push along +y
            arm.advance(lambda t, x, v: np.array([0.0, 10.0, 0.0]))
        moved = panda.ee_position() - x0
    assert still < 1e-3
    assert moved[1] > 0.02  # no spring pulls it back: a small force carries it far


def test_a_recording_is_a_ros2_bag_of_joint_states_and_a_csv_that_read_back(panda, tmp_path):
    rec = guided_recording(panda, v_arm(-0.15), RATE)
    t, q, qd, ee = rec.arrays()
    path = write_recording(rec, next_recording(tmp_path, "left"))
    assert path == tmp_path / "left" / "rec1"
    assert next_recording(tmp_path, "left") == tmp_path / "left" / "rec2"
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        (conn,) = reader.connections
        assert conn.topic == "/joint_states" and conn.msgtype == "sensor_msgs/msg/JointState"
        msgs = [reader.deserialize(raw, conn.msgtype) for _, _, raw in reader.messages()]
    assert [list(m.name) for m in msgs] == [list(describe("panda").joints)] * len(t)
    np.testing.assert_array_equal([m.position for m in msgs], q)
    np.testing.assert_array_equal([m.velocity for m in msgs], qd)
    stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in msgs])
    np.testing.assert_allclose(stamps, START + t, atol=1e-9)
    with open(path / CSV_NAME) as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["t", "x", "y", "z"]
    np.testing.assert_allclose(np.array(rows[1:], float), np.column_stack([t, ee]), atol=1e-6)
    # the CSV is itself a guide (a GUI recording can be replayed headless)
    np.testing.assert_allclose(read_guide(path / CSV_NAME).x, ee, atol=1e-12)
    with pytest.raises(OutputError, match="already exists"):
        write_recording(rec, path)


def test_the_keys_start_stop_and_file_recordings(panda, tmp_path):
    said = []
    panda.reset_home()
    with CompliantArm(panda, RATE) as arm:
        session = TeachSession(arm, tmp_path, ("left", "right"), said.append)
        session.press("2")
        session.press(" ")
        for _ in range(20):
            session.tick()
        session.press(" ")
        session.press("9")  # no ninth type: ignored
        session.press("1")
        session.press(" ")
        for _ in range(5):
            session.tick()
        session.press("q")  # a running recording is written before quitting
    assert not session.running
    assert session.written == [tmp_path / "right" / "rec1", tmp_path / "left" / "rec1"]
    assert any("right" in s and "recording" in s for s in said)
    assert any(str(tmp_path / "left" / "rec1") in s and "5 samples" in s for s in said)
    with pytest.raises(DataError, match="1 to 9"):
        TeachSession(arm, tmp_path, tuple(f"t{k}" for k in range(10)))


def test_guide_files_are_files_with_a_type_or_folders_of_type_folders(tmp_path):
    g = write_guide(tmp_path / "g.csv", [(0, 0.5, 0, 0.3), (1, 0.5, 0.1, 0.3)])
    assert guide_files([g]) == [(g, "type1")]
    assert guide_files([g], "left") == [(g, "left")]
    for kind in ("a", "b"):
        (tmp_path / "types" / kind).mkdir(parents=True)
        write_guide(tmp_path / "types" / kind / "1.csv", [(0, 0.5, 0, 0.3), (1, 0.5, 0.1, 0.3)])
    assert [k for _, k in guide_files([tmp_path / "types"])] == ["a", "b"]
    with pytest.raises(DataError, match="--type goes with a guide file"):
        guide_files([tmp_path / "types"], "a")
    with pytest.raises(DataError, match="no such guide"):
        guide_files([tmp_path / "nope.csv"])
    for bad in ("", ".hidden", "a/b"):
        with pytest.raises(DataError, match="not a type folder name"):
            type_name(bad)


@pytest.mark.parametrize("header, rows, match", [
    ("t,x,y", [(0, 1, 2), (1, 1, 2)], "exactly t,x,y,z"),
    ("t,x,y,z,w", [(0, 1, 2, 3, 4), (1, 1, 2, 3, 4)], "exactly t,x,y,z"),
    ("t,x,y,z", [(0, 0.5, 0, 0.3), (0, 0.5, 0.1, 0.3)], r"row 3: t = 0 s is not after 0 s"),
    ("t,x,y,z", [(0, 0.5, 0, 0.3), (1, "a", 0.1, 0.3)], "row 3"),
    ("t,x,y,z", [(0, 0.5, 0, 0.3), (1, 0.5, "nan", 0.3)], "row 3.*not finite"),
    ("t,x,y,z", [(0, 0.5, 0, 0.3)], "at least 2"),
    ("t,x,y,z", [(0, 0.5, 0, 0.3), (1, 0.5, 0)], "row 3 has 3 cells"),
])
def test_a_bad_guide_is_one_line_naming_the_file(tmp_path, header, rows, match):
    path = write_guide(tmp_path / "bad.csv", rows, header)
    with pytest.raises(DataError, match=match) as e:
        read_guide(path)
    assert str(path) in str(e.value) and "\n" not in str(e.value)


def test_a_binary_or_empty_guide_is_one_line(tmp_path):
    (tmp_path / "b.csv").write_bytes(b"\xff\xfe\x00\x81")
    (tmp_path / "e.csv").write_text("")
    for name in ("b.csv", "e.csv"):
        with pytest.raises(DataError, match=name):
            read_guide(tmp_path / name)


def test_a_spreadsheet_s_guide_reads_and_its_rows_are_the_file_s_lines(tmp_path):
    """A byte-order mark, CRLF line ends, blanks around cells and blank lines: the samples read,
    and a message names the line an editor shows."""
    path = tmp_path / "sheet.csv"
    path.write_bytes("\ufeffx, y ,z,t\r\n\r\n0.5,0,0.3,0\r\n\r\n0.5,0.1,0.3,1\r\n".encode("utf-8"))
    g = read_guide(path)
    np.testing.assert_array_equal(g.t, [0.0, 1.0])
    np.testing.assert_array_equal(g.x, [[0.5, 0.0, 0.3], [0.5, 0.1, 0.3]])
    assert [g.row(k) for k in range(2)] == [3, 5]
    path.write_text("t,x,y,z\n0,0.5,0,0.3\n\n\n1,0.5,oops,0.3\n")
    with pytest.raises(DataError, match=r"sheet.csv: row 5: 1,0.5,oops,0.3 is not 4 numbers"):
        read_guide(path)


def test_a_guide_out_of_reach_names_its_row(panda, tmp_path):
    path = tmp_path / "far.csv"  # the blank line counts: the message names the file's line
    path.write_text("t,x,y,z\n0,0.5,0,0.3\n\n0.5,0.6,0,0.3\n1,2.0,0,0.3\n")
    q0 = panda.arm_state()[0]
    with pytest.raises(DataError, match=r"far.csv: row 5: \(2.000, 0.000, 0.300\) m is out of the .*reach"):
        check_reach(panda, read_guide(path))
    np.testing.assert_array_equal(panda.arm_state()[0], q0)  # the arm put back


def test_the_window_loop_reads_the_keys_and_writes_what_they_record(panda, tmp_path, monkeypatch):
    """run_gui on a headless arm, PyBullet's keyboard replaced by a script of key presses (one
    per tick: type 2, start, 10 ticks, stop, start, 3 ticks, quit). The second recording, 4
    samples, is one fit would refuse: not written."""
    from hmmr_bullet.robot import teach

    script = iter(["2", " "] + [None] * 10 + [" ", " "] + [None] * 3 + ["q"])

    def events(physicsClientId):
        key = next(script)
        return {} if key is None else {ord(key): teach.p.KEY_WAS_TRIGGERED}

    monkeypatch.setattr(teach.p, "getKeyboardEvents", events)
    said = []
    panda.reset_home()
    written = teach.run_gui(panda, tmp_path, ("a", "b"), RATE, said.append)
    assert written == [tmp_path / "b" / "rec1"] and not (tmp_path / "b" / "rec2").exists()
    wrote = [s for s in said if s.startswith("wrote")]
    assert len(wrote) == 1 and "11 samples" in wrote[0]
    assert "recording too short (4 samples; a demonstration needs at least 5): nothing written" in said
    assert said[0].startswith("drag the end effector")


@pytest.mark.parametrize("rate, samples", [(1e-6, "1 sample;"), (2.0, "3 samples;")])
def test_a_rate_too_low_for_a_demonstration_is_refused_before_the_arm_moves(rate, samples):
    """1.2 s at 1e-6 Hz was one sample, written as a recording that fit then refused for the
    arm not moving."""
    guide = v_arm(0.1)
    assert guide.duration == pytest.approx(1.2)
    with pytest.raises(RobotError, match=rf"^v\+0\.1: 1\.2 s at {rate:g} Hz is {samples} a demonstration needs at "
                                         rf"least 5 \(a higher --rate, or a slower guide\)$"):
        guided_recording(None, guide, rate)  # refused before the arm is asked anything
