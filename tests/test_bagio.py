"""hmmr_bullet.bagio: a ROS 2 bag written whole or not at all."""

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from hmmr_bullet.bagio import BagWriter, replaces_a_bag, stamp
from hmmr_bullet.errors import OutputError


def _write(path, values, replace=False):
    with BagWriter(path, replace=replace) as bag:
        conn = bag.topic("/x", "std_msgs/msg/Float64")
        for k, v in enumerate(values):
            bag.put(conn, 1.0 + 0.01 * k, bag.types["std_msgs/msg/Float64"](data=v))


def _read(path):
    with AnyReader([path]) as r:
        return [(t, r.deserialize(raw, c.msgtype).data) for c, t, raw in r.messages()]


def test_a_bag_round_trips_and_is_replaced_only_when_asked(tmp_path):
    _write(tmp_path / "b", [1.0, 2.0])
    assert _read(tmp_path / "b") == [(1_000_000_000, 1.0), (1_010_000_000, 2.0)]
    with pytest.raises(OutputError, match="b: already exists"):
        _write(tmp_path / "b", [3.0])
    _write(tmp_path / "b", [3.0], replace=True)
    assert _read(tmp_path / "b") == [(1_000_000_000, 3.0)]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b"]  # no temporary folder left


def test_the_metadata_is_version_8_which_humble_reads(tmp_path):
    # version 9 writes each topic's QoS profiles as a YAML list, which Humble's rosbag2 cannot
    # parse ("yaml-cpp: bad conversion"); version 8 writes them as a string
    import re

    _write(tmp_path / "b", [1.0])
    text = (tmp_path / "b" / "metadata.yaml").read_text()
    assert re.search(r"^  version: 8$", text, re.M) and "storage_identifier: mcap" in text
    qos = re.findall(r"^ *offered_qos_profiles:(.*)$", text, re.M)
    assert qos and all(q.strip() for q in qos), text  # a string on the key's own line, never a list below it


@pytest.mark.parametrize("make", ["a file", "a folder of other files", "a bag with a file added"])
def test_only_a_bag_is_replaced(tmp_path, make):
    """What a user keeps at the path is never removed: a file, a folder of notes, a bag they
    put something into; each is one line naming the path, and stays as it was."""
    target = tmp_path / "b"
    if make == "a file":
        target.write_text("precious")
    else:
        if make == "a folder of other files":
            target.mkdir()
        else:
            _write(target, [1.0])
        (target / "notes.txt").write_text("precious")
    before = sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*"))
    with pytest.raises(OutputError, match=r"b: exists and is not a ROS 2 bag folder: give a new folder") as e:
        _write(target, [3.0], replace=True)
    assert "\n" not in str(e.value)
    assert sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*")) == before
    assert replaces_a_bag(tmp_path / "new") is False


def test_a_failure_inside_leaves_nothing(tmp_path):
    with pytest.raises(ZeroDivisionError):
        with BagWriter(tmp_path / "b") as bag:
            bag.topic("/x", "std_msgs/msg/Float64")
            1 / 0
    assert list(tmp_path.iterdir()) == []


def test_stamps_split_into_seconds_and_nanoseconds():
    assert stamp(1.5) == (1, 500_000_000)
    assert stamp(2.9999999999) == (3, 0)  # rounding carries into the seconds
    assert np.array_equal(stamp(0.0), (0, 0))
