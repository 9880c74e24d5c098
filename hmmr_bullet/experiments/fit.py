"""Fitting the HMM on the user's demonstration files (``hmmr-bullet fit``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.model import TrajectoryModel
from ..core.controller import max_time_step
from ..data.bags import SPLIT_GAP, BagTopic
from ..data.files import demonstration_entries, load_demonstrations, unread_files
from ..data.synthetic import Demonstrations
from ..errors import DataError, shown
from ..robot import describe
from ..robot.description import check_side
from ..robot.kinematics import arm_kinematics, base_link


@dataclass(frozen=True)
class FitRequest:
    """What to fit.

    Attributes
    ----------
    demos : str
        A demonstration file or a folder of them (CSV/NPY/NPZ).
    n_states : int
        Number of HMM states.
    n_init : int
        EM runs from as many initialisations, the best log-likelihood kept.
    seed : int
        Seed of the k-means initialisation and EM.
    dt : float, optional
        Time step (s) to resample to (default: the median step over all files).
    columns : str, optional
        Position columns by name, comma-separated (default: all but ``t`` and ``type``).
    velocity_window : int
        Savitzky-Golay window in samples for the velocities (0: about T/10).
    resample : bool
        False: use the samples as they are (their time steps must be uniform).
    topic : str, optional
        Read ROS bags (``.bag`` files, ROS 2 bag folders) in ``demos``, this topic of each
        (:mod:`hmmr_bullet.data.bags`); None: bags are not read.
    robot : str, optional
        The arm whose ``/joint_states`` the bags hold (``hmmr-bullet robots``); its URDF
        turns joint angles into end-effector positions.
    urdf, ee_link : str, optional
        Any other arm: its URDF and end-effector link (instead of ``robot``).
    frame : str, optional
        The frame pose topics must be in (checked against each message's header).
    split_gap : float, optional
        Cut each recording at pauses of at least this many seconds.
    arm : {"left", "right"}, optional
        Baxter's side (with ``robot="baxter"``; default left).
    """

    demos: str
    n_states: int = 10
    n_init: int = 1
    seed: int = 0
    dt: float | None = None
    columns: str | None = None
    velocity_window: int = 0
    resample: bool = True
    topic: str | None = None
    robot: str | None = None
    urdf: str | None = None
    ee_link: str | None = None
    frame: str | None = None
    split_gap: float | None = None
    arm: str | None = None

    def bag_topic(self) -> BagTopic | None:
        """What to read from each bag (None: no bags), the arm's kinematics loaded for a
        JointState topic; flags that cannot go together are one line."""
        if self.topic is None:
            given = [f"--{k.replace('_', '-')}" for k in ("robot", "arm", "urdf", "ee_link", "frame", "split_gap")
                     if getattr(self, k) is not None]
            if given:
                raise DataError(f"{', '.join(given)} read{'s' if len(given) == 1 else ''} ROS bags: give --topic too")
            return None
        check_side(self.robot, self.arm)
        if self.robot is not None and (self.urdf is not None or self.ee_link is not None):
            raise DataError("give --robot, or --urdf and --ee-link, not both")
        if (self.urdf is None) != (self.ee_link is None):
            raise DataError("--urdf and --ee-link go together")
        gap = self.split_gap
        if gap is not None and not SPLIT_GAP.accepts(gap):
            raise DataError(f"--split-gap {shown(gap)}: give a pause {SPLIT_GAP.words()} s (a shorter one cannot be "
                            f"told from a turn)")
        joints = fk = name = base = None
        if self.robot is not None:
            arm = describe(self.robot, self.arm or "left")
            joints, fk = arm_kinematics(arm.urdf_file(), arm.ee_link, arm.joints)
            name, base = f"{arm.title}, link {arm.ee_link}", base_link(arm.urdf_file())
        elif self.urdf is not None:
            joints, fk = arm_kinematics(self.urdf, self.ee_link)
            name = f"{self.urdf}, link {self.ee_link}"
        return BagTopic(self.topic, joints, fk, self.frame, self.split_gap, name, base)


@dataclass(frozen=True)
class FitResult:
    """The demonstrations as read and the model fitted on them (its ``columns_`` and
    ``type_names_`` are those of the files, kept in the saved model for the results)."""

    request: FitRequest
    demos: Demonstrations
    model: TrajectoryModel

    @property
    def single_types(self) -> list[str]:
        """The types with a single demonstration: the HMM learns a type's variability from several."""
        counts = np.bincount(self.demos.labels, minlength=len(self.demos.type_names))
        return [name for name, n in zip(self.demos.type_names, counts) if n < 2]

    @property
    def unread(self) -> list[Path]:
        """Files beside the demonstrations that were not read (another extension)."""
        return unread_files(self.request.demos, self.request.topic is not None)


def reads(request: FitRequest, path: str | Path) -> bool:
    """Whether :func:`fit_files` reads ``path``: one of its recordings, or inside a bag it reads
    (a model saved there would replace a recording; the demonstrations are listed as the fit
    lists them, so a missing one is its one-line error here already)."""
    try:
        target = Path(path).resolve()
        entries = [e.resolve() for e, _ in demonstration_entries(request.demos, request.topic is not None)]
    except (OSError, RuntimeError):  # a loop of links: the reader says so
        return False
    return any(target == e or (e.is_dir() and e in target.parents) for e in entries)


def fit_files(request: FitRequest) -> FitResult:
    """Read the demonstrations and fit the model; a time step too coarse to reproduce with
    the default gains is a one-line :class:`DataError`."""
    demos = load_demonstrations(request.demos, dt=request.dt, columns=request.columns, resample=request.resample,
                                bags=request.bag_topic())
    limit = max_time_step()  # with the default gains
    if demos.dt >= limit:
        raise DataError(f"{request.demos}: time step {demos.dt:.4g} s is too coarse to reproduce with the default "
                        f"gains (needs < {limit:.2g} s); resample finer, e.g. --dt {limit / 2:.2g}")
    # velocities from the resampled positions by the model's own Savitzky-Golay differentiator
    # (the same numbers load_demonstrations gives), so the fit report says how they were made
    model = TrajectoryModel(request.n_states, n_init=request.n_init, random_state=request.seed,
                            velocity_window=request.velocity_window).fit(demos.positions, demos.dt,
                                                                         labels=demos.labels)
    model.columns_, model.type_names_ = demos.columns, demos.type_names
    model.robot_, model.frame_ = request.robot, request.frame  # a sim of the model runs on the same arm
    if request.robot == "baxter":
        model.arm_ = request.arm or "left"
    if request.topic is not None:  # a bag's positions are metres, its stamps seconds: a sim keeps them
        model.units_ = "m"
    return FitResult(request, demos, model)
