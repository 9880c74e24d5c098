"""``teach``: kinesthetic teaching in the simulator (:mod:`hmmr_bullet.robot.teach`)."""

from __future__ import annotations

from pathlib import Path

from ..errors import HmmrError
from ..robot import Arm, describe
from ..robot.gui import display_problem
from ..robot.teach import (FOLLOW_TOL, check_guide, guide_error, guide_files, guided_recording, next_recording,
                           physics_rate, read_guide, run_gui, type_name, write_recording)
from .common import hold


def cmd_teach(args) -> int:
    """``teach``: record guided runs headless (``--guide``), or a person's in the PyBullet window."""
    robot = describe(args.robot)
    out = Path(args.out)
    if args.guide is None:
        if args.type is not None:
            raise HmmrError("--type goes with --guide; in the window, keys 1-9 choose among --types")
        problem = display_problem()
        if problem:
            raise HmmrError(f"teach without --guide opens the PyBullet window: {problem}: give --guide "
                            "PATH.csv (headless), or run under a display")
        names = args.types.split(",") if args.types else [f"type{k}" for k in range(1, 10)]
        types = tuple(type_name(n, "--types") for n in names)
        hold(args, out)
        with Arm(robot, gui=True, sim_rate=physics_rate(args.rate)) as arm:
            written = run_gui(arm, out, types, args.rate)
        print(f"{len(written)} recording(s) in {out}")
        return 0
    if args.types is not None:
        raise HmmrError("--types names the window's keys 1-9; with --guide give --type, or a folder of type folders")
    guides = [(read_guide(f), kind) for f, kind in guide_files(args.guide, args.type)]
    with Arm(robot, sim_rate=physics_rate(args.rate)) as arm:
        # every guide checked before anything is written, its IK solved from the same pose: a
        # recording does not depend on the guides before it
        q_paths = [check_guide(arm, guide) for guide, _ in guides]
        hold(args, out)
        for (guide, kind), q_path in zip(guides, q_paths):
            rec = guided_recording(arm, guide, args.rate, q_path=q_path)
            path = write_recording(rec, next_recording(out, kind))
            err = guide_error(rec, guide)
            print(f"wrote {path} ({len(rec)} samples at {args.rate:g} Hz, {rec.t[-1]:.2f} s) from {guide.source}: "
                  f"the end effector within {err.max() * 1000:.1f} mm of the guide (RMS {1000 * (err ** 2).mean() ** 0.5:.1f} mm)")
            if err.max() > FOLLOW_TOL:
                print(f"note: {path} strays up to {err.max() * 1000:.1f} mm from its guide (the hand's spring keeps "
                      f"within {FOLLOW_TOL * 1000:g} mm up to about 0.5 m/s): slow the guide down")
    print(f"fit them: hmmr-bullet fit --demos {out} --topic /joint_states --robot {robot.name} --out model.npz")
    return 0
