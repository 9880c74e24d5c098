"""A ``sim`` run as a ROS 2 bag (mcap), written with ``rosbags`` (no ROS install), so that
``ros2 bag play`` replays it on a ROS stack.

The runs follow one another on the bag's clock, in the order of ``sim.csv``, each starting
:data:`GAP` seconds after the previous one ends. The bag holds three topics:

* ``/<robot>/joint_trajectory`` (``trajectory_msgs/JointTrajectory``): one message per run,
  stamped at its start, with the URDF's joint names and the points resampled at ``rate`` Hz
  (the same points as the run's ``.json``);
* ``/joint_states`` (``sensor_msgs/JointState``): the executed joint angles and velocities,
  one message per simulated point;
* ``/<robot>/ee_path`` (``nav_msgs/Path``): per run, the executed end-effector path in the
  arm's base frame, stamped per point, with the gripper's commanded orientation.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np

from ..errors import OutputError
from ..experiments.sim import Run
from ..robot.kinematics import base_link
from .trajectories import resample

GAP = 1.0  # s between runs on the bag's clock
START = 1.0  # s: the first run's stamp (0 would read as "unstamped")


def write_sim_bag(runs: list[Run], robot, path: str | Path, rate: float = 100.0) -> Path:
    """Write the runs into a ROS 2 bag folder at ``path``, atomically: written beside it under
    a temporary name, then moved into place (a bag already there is replaced as a whole).

    Parameters
    ----------
    runs : list of Run
        The executed runs (``SimResult.runs``).
    robot : RobotDescription
        The arm (its name, joints and gripper orientation).
    path : path
        The bag folder to write.
    rate : float
        Hz of the JointTrajectory points.

    Returns
    -------
    Path
    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    frame = base_link(robot.urdf_file())  # the arm's base frame: the URDF's root link
    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}."))
    except OSError as e:
        raise OutputError(f"{path}: cannot write ({e.strerror or e})") from None
    try:
        bag = tmp / "bag"
        with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
            topics = {"trajectory": w.add_connection(f"/{robot.name}/joint_trajectory",
                                                     "trajectory_msgs/msg/JointTrajectory", typestore=store),
                      "states": w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=store),
                      "path": w.add_connection(f"/{robot.name}/ee_path", "nav_msgs/msg/Path", typestore=store)}

            def put(topic, stamp: float, msg) -> None:
                w.write(topics[topic], int(round(stamp * 1e9)), store.serialize_cdr(msg, topics[topic].msgtype))

            start = START
            for run in runs:
                put("trajectory", start, _trajectory(T, run, robot, start, rate))
                for k, t in enumerate(run.t):
                    put("states", start + t, T["sensor_msgs/msg/JointState"](
                        header=_header(T, start + t, ""), name=list(robot.joints), position=run.q[k].astype(float),
                        velocity=run.qd[k].astype(float), effort=np.array([], dtype=float)))
                put("path", start, _path(T, run, robot, start, frame))
                start += float(run.t[-1]) + GAP
        if path.exists():
            old = tmp / "old"
            path.rename(old)
        bag.rename(path)
    except OSError as e:
        raise OutputError(f"{path}: cannot write ({e.strerror or e})") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return path


def _split(t: float) -> tuple[int, int]:
    """Seconds as (sec, nanosec), nanosec in [0, 1e9)."""
    sec, nsec = divmod(int(round(t * 1e9)), 1_000_000_000)
    return int(sec), int(nsec)


def _time(T, t: float):
    sec, nsec = _split(t)
    return T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)


def _header(T, t: float, frame: str):
    return T["std_msgs/msg/Header"](stamp=_time(T, t), frame_id=frame)


def _trajectory(T, run: Run, robot, start: float, rate: float):
    ts, q = resample(run.t, run.q, rate)
    _, qd = resample(run.t, run.qd, rate)
    empty = np.array([], dtype=float)
    points = []
    for k, t in enumerate(ts - ts[0]):
        sec, nsec = _split(t)
        points.append(T["trajectory_msgs/msg/JointTrajectoryPoint"](
            positions=q[k].astype(float), velocities=qd[k].astype(float), accelerations=empty, effort=empty,
            time_from_start=T["builtin_interfaces/msg/Duration"](sec=sec, nanosec=nsec)))
    return T["trajectory_msgs/msg/JointTrajectory"](header=_header(T, start, ""), joint_names=list(robot.joints),
                                                    points=points)


def _path(T, run: Run, robot, start: float, frame: str):
    x, y, z, w = robot.ee_orientation
    poses = [T["geometry_msgs/msg/PoseStamped"](
        header=_header(T, start + t, frame),
        pose=T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=float(p[0]), y=float(p[1]),
                                                                                z=float(p[2])),
                                         orientation=T["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)))
             for t, p in zip(run.t, run.achieved)]
    return T["nav_msgs/msg/Path"](header=_header(T, start, frame), poses=poses)
