"""What a path a user names is: a pipe, a device, a folder or a link to nothing is said by
name, before anything reads it (a pipe waits for a writer, /dev/zero never ends)."""

import os

import pytest

from hmmr_bullet.errors import DataError, RobotError, ScenarioError
from hmmr_bullet.filekind import other_kind


def test_each_kind_of_path_is_named(tmp_path, fifo):
    (tmp_path / "file").write_text("x")
    (tmp_path / "link").symlink_to(tmp_path / "file")
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    (tmp_path / "a").symlink_to(tmp_path / "b")
    (tmp_path / "b").symlink_to(tmp_path / "a")
    kinds = {name: other_kind(tmp_path / name) for name in ("file", "link", "dangling", "a", "nothing")}
    assert kinds == {"file": None, "link": None, "dangling": "a link to nothing", "a": "a loop of links",
                     "nothing": None}  # nothing there: the reader's own "not found" says so
    assert other_kind(fifo("p")) == "a named pipe (FIFO)"
    assert other_kind(tmp_path) == "a folder" and other_kind(os.devnull) == "a device"
    assert other_kind(tmp_path / "file" / "below") is None  # a file where a folder must be: the reader's error


def test_a_scenario_a_csv_or_a_urdf_that_is_a_pipe_or_a_device_is_refused_unread(tmp_path, fifo):
    from hmmr_bullet import Scenario
    from hmmr_bullet.csvfile import read_rows
    from hmmr_bullet.robot import validate_urdf

    with pytest.raises(ScenarioError, match=r"s\.toml: a named pipe \(FIFO\), not a scenario file$"):
        Scenario.load(fifo("s.toml"))
    (tmp_path / "z.toml").symlink_to(os.devnull)  # /dev/zero would be read until memory ran out
    with pytest.raises(ScenarioError, match=r"z\.toml: a device, not a scenario file$"):
        Scenario.load(tmp_path / "z.toml")
    with pytest.raises(DataError, match=r"g\.csv: a named pipe \(FIFO\), not a CSV file$"):
        read_rows(fifo("g.csv"), "a guide")
    with pytest.raises(RobotError, match=r"arm\.urdf: a named pipe \(FIFO\), not a URDF file$"):
        validate_urdf(fifo("arm.urdf"))
    with pytest.raises(RobotError, match=r"gone\.urdf: URDF file not found$"):
        validate_urdf(tmp_path / "gone.urdf")
