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

from pathlib import Path

import numpy as np

from ..bagio import BagWriter
from ..limits import EXPORT_RATE_HZ
from ..experiments.arm_runs import Run
from ..robot.kinematics import base_link
from .trajectories import resample

GAP = 1.0  # s between runs on the bag's clock
START = 1.0  # s: the first run's stamp (0 would read as "unstamped")


def write_sim_bag(runs: list[Run], robot, path: str | Path, rate: float = EXPORT_RATE_HZ) -> Path:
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
    path = Path(path)
    frame = base_link(robot.urdf_file())  # the arm's base frame: the URDF's root link
    with BagWriter(path, replace=True) as bag:
        T = bag.types
        topics = {"trajectory": bag.topic(f"/{robot.name}/joint_trajectory", "trajectory_msgs/msg/JointTrajectory"),
                  "states": bag.topic("/joint_states", "sensor_msgs/msg/JointState"),
                  "path": bag.topic(f"/{robot.name}/ee_path", "nav_msgs/msg/Path")}
        start = START
        for run in runs:
            bag.put(topics["trajectory"], start, _trajectory(bag, run, robot, start, rate))
            for k, t in enumerate(run.t):
                bag.put(topics["states"], start + t, T["sensor_msgs/msg/JointState"](
                    header=bag.header(start + t), name=list(robot.joints), position=run.q[k].astype(float),
                    velocity=run.qd[k].astype(float), effort=np.array([], dtype=float)))
            bag.put(topics["path"], start, _path(bag, run, robot, start, frame))
            start += float(run.t[-1]) + GAP
    return path


def _trajectory(bag: BagWriter, run: Run, robot, start: float, rate: float):
    ts, q = resample(run.t, run.q, rate)
    _, qd = resample(run.t, run.qd, rate)
    T, empty = bag.types, np.array([], dtype=float)
    points = [T["trajectory_msgs/msg/JointTrajectoryPoint"](
        positions=q[k].astype(float), velocities=qd[k].astype(float), accelerations=empty, effort=empty,
        time_from_start=bag.duration(t)) for k, t in enumerate(ts - ts[0])]
    return T["trajectory_msgs/msg/JointTrajectory"](header=bag.header(start), joint_names=list(robot.joints),
                                                    points=points)


def _path(bag: BagWriter, run: Run, robot, start: float, frame: str):
    T = bag.types
    x, y, z, w = robot.ee_orientation
    poses = [T["geometry_msgs/msg/PoseStamped"](
        header=bag.header(start + t, frame),
        pose=T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=float(p[0]), y=float(p[1]),
                                                                                z=float(p[2])),
                                         orientation=T["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)))
             for t, p in zip(run.t, run.achieved)]
    return T["nav_msgs/msg/Path"](header=bag.header(start, frame), poses=poses)
