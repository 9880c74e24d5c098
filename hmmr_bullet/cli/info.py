"""``list`` and ``robots``: what is shipped."""

from __future__ import annotations

from ..errors import MissingExtraError
from ..robot.description import ROBOTS, robot_names
from ..scenario import Scenario, shipped_scenarios
from .terminal import ROBOTS_TABLE, format_table


def cmd_robots(args) -> int:
    """``robots``: the arms, their joints, end effector and default workspace box."""
    rows = []
    for name in robot_names():
        d = ROBOTS[name]
        c, z = d.workspace_centre, d.workspace_size
        rows.append({"name": name, "title": d.title, "joints": len(d.joints), "ee": d.ee_link,
                     "box": f"centre ({c[0]:.2f}, {c[1]:.2f}, {c[2]:.2f}) size {z[0]:.2f} x {z[1]:.2f} x {z[2]:.2f}",
                     "urdf": d.urdf})
    print(format_table(rows, ROBOTS_TABLE))
    print("Baxter's right arm: [robot] arm = \"right\", or sim --arm right (its box mirrored in y).")
    return 0


def cmd_list(args) -> int:
    """``list``: the shipped scenarios."""
    for p in shipped_scenarios():
        try:
            sc = Scenario.load(p)
        except MissingExtraError as e:  # list the others all the same
            print(f"{p.stem:20s} unavailable: {e}")
            continue
        print(f"{p.stem:20s} {sc.dim}-D, {len(sc.types)} types, {len(sc.starts)} starts: {sc.description}")
    return 0
