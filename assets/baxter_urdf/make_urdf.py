"""Regenerate ``baxter.urdf`` (primitive-geometry Baxter) from the kinematic facts below.

Usage (from anywhere)::

    python assets/baxter_urdf/make_urdf.py          # rewrites baxter.urdf next to this file
    python assets/baxter_urdf/make_urdf.py --check  # exit 1 if baxter.urdf is out of date

Only the standard library is used. The numbers are the published kinematic/inertial values of
the Rethink Robotics Baxter description (see README.md in this directory for provenance); the
geometry is made of cylinders, boxes and spheres only (no meshes).
"""

from __future__ import annotations

import argparse
import pathlib
import sys

OUT = pathlib.Path(__file__).resolve().parent / "baxter.urdf"

TINY_MASS = 0.0001
TINY_I = 1e-08  # tiny positive inertia for massless "frame" links

# --------------------------------------------------------------------------------------------
# Arm chain, identical for both sides below the mount (xyz, rpy, lower, upper, velocity, effort)
# --------------------------------------------------------------------------------------------
ARM_JOINTS = [
    # name, parent suffix, child suffix, xyz, rpy, lower, upper, velocity, effort, damping
    ("s0", "arm_mount", "upper_shoulder", "0.055695 0 0.011038", "0 0 0", -1.70168, 1.70168, 1.5, 50, 0.7),
    ("s1", "upper_shoulder", "lower_shoulder", "0.069 0 0.27035", "-1.5708 0 0", -2.147, 1.047, 1.5, 50, 0.7),
    ("e0", "lower_shoulder", "upper_elbow", "0.102 0 0", "1.5708 0 1.5708", -3.05418, 3.05418, 1.5, 50, 0.7),
    ("e1", "upper_elbow", "lower_elbow", "0.069 0 0.26242", "-1.5708 -1.5708 0", -0.05, 2.618, 1.5, 50, 0.7),
    ("w0", "lower_elbow", "upper_forearm", "0.10359 0 0", "1.5708 0 1.5708", -3.059, 3.059, 4, 15, 0.7),
    ("w1", "upper_forearm", "lower_forearm", "0.01 0 0.2707", "-1.5708 -1.5708 0", -1.5708, 2.094, 4, 15, 0.7),
    ("w2", "lower_forearm", "wrist", "0.115975 0 0", "1.5708 0 1.5708", -3.059, 3.059, 4, 15, 0.7),
]

# fixed joints of each arm: name suffix, parent suffix, child suffix, xyz, rpy
ARM_FIXED = [
    ("hand_joint", "wrist", "hand_link", "0 0 0.11355", "0 0 0"),
    ("gripper_base_joint", "hand_link", "gripper_base_link", "0 0 0.025", "0 0 0"),
    ("endpoint", "gripper_base_link", "gripper", "0 0 0.1327", "0 0 0"),
    # The three below are NOT in the kinematic table; origins from Rethink's baxter_base.xacro
    # (see README.md). They carry no mass worth mentioning and do not affect the chain.
    ("e0_fixed", "lower_shoulder", "upper_elbow_visual", "0.107 0 0", "1.5708 0 1.5708"),
    ("w0_fixed", "lower_elbow", "upper_forearm_visual", "0.088 0 0", "1.5708 0 1.5708"),
    ("w0_to_itb_fixed", "upper_forearm", "arm_itb", "-0.0565 0 0.12", "-1.5708 0 1.5708"),
]

MOUNTS = {
    "left": ("0.024645 0.219645 0.118588", "0 0 0.7854"),
    "right": ("0.024645 -0.219645 0.118588", "0 0 -0.7854"),
}

# link suffix: mass, com xyz, (ixx, iyy, izz, ixy, ixz, iyz), geometry list
# geometry entries: (kind, params, xyz, rpy), kind in {"cylinder", "box", "sphere"}
ARM_LINKS = {
    "arm_mount": (TINY_MASS, "0 0 0", (1e-08, 1e-08, 1e-08, 0, 0, 0), []),
    "upper_shoulder": (5.70044, "0.01783 0.00086 0.19127",
                       (0.047091, 0.0376698, 0.0359599, 0.000128, 0.00615, 0.000781),
                       [("cylinder", (0.06, 0.2722), "0 0 0.1361", "0 0 0")]),
    "lower_shoulder": (3.22698, "0.06845 0.00269 -0.00529",
                       (0.0117521, 0.027886, 0.0207875, -0.000301, 0.00208, -0.000188),
                       [("cylinder", (0.06, 0.12), "0 0 0", "0 0 0")]),
    "upper_elbow": (4.31272, "-0.00276 0.00132 0.18086",
                    (0.0266173, 0.0284436, 0.0124801, 0.000293, 0.00392, 0.00108),
                    [("cylinder", (0.06, 0.107), "0 0 -0.0535", "0 0 0")]),
    "lower_elbow": (2.07206, "0.02611 0.00159 -0.01117",
                    (0.00711583, 0.0131823, 0.00926852, 0.00036, 0.000746, -0.000197),
                    [("cylinder", (0.06, 0.10), "0 0 0", "0 0 0")]),
    "upper_forearm": (2.24665, "-0.00168 0.0046 0.13952",
                      (0.0166774, 0.0167546, 0.00374631, 0.000184, 0.000187, -0.000647),
                      [("cylinder", (0.06, 0.088), "0 0 -0.044", "0 0 0")]),
    "lower_forearm": (1.60979, "0.06041 0.00697 0.006",
                      (0.00387607, 0.00700538, 0.00552755, -0.000444, -0.000211, 0.000153),
                      [("cylinder", (0.06, 0.10), "0 0 0", "0 0 0")]),
    "wrist": (0.35093, "0.00198 0.00125 0.01855",
              (0.000252892, 0.00026886, 0.000307412, 5.75e-06, -1.59e-06, -5.2e-06),
              [("cylinder", (0.06, 0.165), "0 0 0", "0 0 0")]),
    "hand_link": (0.19125, "0.01093 0.00042 -0.01532",
                  (0.00017588, 0.000211664, 0.000237454, 1.47e-06, 2.44e-05, 1.73e-06),
                  [("cylinder", (0.04, 0.0464), "0 0 -0.0232", "0 0 0")]),
    "gripper_base_link": (0.3, "0 0 0", (2e-08, 3e-08, 2e-08, 0, 0, 0),
                          [("cylinder", (0.029, 0.1), "0 0 0", "-1.5708 3.14159 0")]),
    # table: inertia 0 0 0 -> tiny positive value so PyBullet does not complain
    "gripper": (TINY_MASS, "0 0 0", (TINY_I, TINY_I, TINY_I, 0, 0, 0), []),
    "upper_elbow_visual": (TINY_MASS, "0 0 0", (TINY_I, TINY_I, TINY_I, 0, 0, 0),
                           [("cylinder", (0.06, 0.273), "0 0 0.1365", "0 0 0")]),
    "upper_forearm_visual": (TINY_MASS, "0 0 0", (TINY_I, TINY_I, TINY_I, 0, 0, 0),
                             [("cylinder", (0.06, 0.272), "0 0 0.136", "0 0 0")]),
    "arm_itb": (TINY_MASS, "0 0 0", (TINY_I, TINY_I, TINY_I, 0, 0, 0), []),
}
ARM_LINK_ORDER = ["arm_mount", "upper_shoulder", "lower_shoulder", "upper_elbow",
                  "upper_elbow_visual", "lower_elbow", "upper_forearm", "upper_forearm_visual",
                  "arm_itb", "lower_forearm", "wrist", "hand_link", "gripper_base_link", "gripper"]

# gripper fingers (prefix "l" for the left gripper, "r" for the right one)
FINGER_JOINTS = [
    # name suffix, child suffix, xyz, lower, upper
    ("l_finger_joint", "l_finger", "0 -0.0015 0.02", 0.0, 0.020833),
    ("r_finger_joint", "r_finger", "0 0.0015 0.02", -0.020833, 0.0),
]
FINGER_TIP_JOINTS = [
    ("l_finger_tip_joint", "l_finger", "l_finger_tip", "0 0.01725 0.1127"),
    ("r_finger_tip_joint", "r_finger", "r_finger_tip", "0 -0.01725 0.1127"),
]
FINGER_LINKS = {
    "l_finger": (0.02, [("box", (0.01, 0.0135, 0.1127), "0 0.01725 0.0615", "0 0 -3.14159"),
                        ("box", (0.01, 0.05, 0.017), "-0.005 -0.003 0.0083", "0 0 -3.14159")]),
    "r_finger": (0.02, [("box", (0.01, 0.0135, 0.1127), "0 -0.01725 0.0615", "0 0 -0"),
                        ("box", (0.01, 0.05, 0.017), "0.005 0.003 0.0083", "0 0 -0")]),
    "l_finger_tip": (0.01, [("box", (0.042, 0.0065, 0.037), "0 -0.0045 -0.015", "0 0 3.14159")]),
    "r_finger_tip": (0.01, [("box", (0.042, 0.0065, 0.037), "0 0.0045 -0.015", "0 0 0")]),
}

# torso / pedestal / head: masses and COMs (0 0 0) from the table; geometry invented (see README).
# Inertia (ixx, iyy, izz, ixy, ixz, iyz) of torso and head from Rethink's baxter_base.xacro;
# the pedestal's is that of its primitive cylinder (invented).
TORSO_MASS = 35.3365
TORSO_INERTIA = (1.849155, 1.662671, 0.802239, -0.000354, -0.154188, 0.003292)
PEDESTAL_MASS = 60.864
HEAD_MASS = 0.547767
HEAD_INERTIA = (0.004641, 0.003295, 0.003415, 0.000159, 0.000242, -0.001324)
TORSO_BOX = ((0.28, 0.36, 0.74), "-0.04 0 0.2")  # size, centre
PEDESTAL_CYL = ((0.12, 0.68), "-0.04 0 -0.51")  # (radius, length), centre
PEDESTAL_FOOT = ((0.70, 0.70, 0.05), "-0.04 0 -0.905")
HEAD_BOX = ((0.03, 0.26, 0.18), "0.11 0 0.05")  # the screen; visual only

COLORS = {
    "baxter_red": "0.65 0.05 0.05 1",
    "dark_grey": "0.2 0.2 0.2 1",
    "black": "0.05 0.05 0.05 1",
    "silver": "0.75 0.75 0.78 1",
}


def _fmt(x: float) -> str:
    x = float(x)
    return str(int(x)) if x.is_integer() else repr(x)


def box_inertia(m: float, sx: float, sy: float, sz: float) -> tuple:
    return (m * (sy**2 + sz**2) / 12, m * (sx**2 + sz**2) / 12, m * (sx**2 + sy**2) / 12, 0, 0, 0)


def cyl_inertia(m: float, r: float, length: float) -> tuple:
    i_xy = m * (3 * r**2 + length**2) / 12
    return (i_xy, i_xy, m * r**2 / 2, 0, 0, 0)


def geometry_xml(kind: str, params: tuple) -> str:
    if kind == "cylinder":
        return f'<cylinder radius="{_fmt(params[0])}" length="{_fmt(params[1])}"/>'
    if kind == "box":
        return '<box size="{}"/>'.format(" ".join(_fmt(v) for v in params))
    if kind == "sphere":
        return f'<sphere radius="{_fmt(params[0])}"/>'
    raise ValueError(kind)


def link_xml(name: str, mass: float, com: str, inertia: tuple, visuals: list, collisions: list,
             material: str) -> str:
    ixx, iyy, izz, ixy, ixz, iyz = (_fmt(v) for v in inertia)
    lines = [f'  <link name="{name}">']
    lines.append("    <inertial>")
    lines.append(f'      <origin xyz="{com}" rpy="0 0 0"/>')
    lines.append(f'      <mass value="{_fmt(mass)}"/>')
    lines.append(f'      <inertia ixx="{ixx}" ixy="{ixy}" ixz="{ixz}" iyy="{iyy}" iyz="{iyz}" izz="{izz}"/>')
    lines.append("    </inertial>")
    for kind, params, xyz, rpy in visuals:
        lines.append("    <visual>")
        lines.append(f'      <origin xyz="{xyz}" rpy="{rpy}"/>')
        lines.append(f"      <geometry>{geometry_xml(kind, params)}</geometry>")
        lines.append(f'      <material name="{material}"/>')
        lines.append("    </visual>")
    for kind, params, xyz, rpy in collisions:
        lines.append("    <collision>")
        lines.append(f'      <origin xyz="{xyz}" rpy="{rpy}"/>')
        lines.append(f"      <geometry>{geometry_xml(kind, params)}</geometry>")
        lines.append("    </collision>")
    lines.append("  </link>")
    return "\n".join(lines)


def joint_xml(name: str, jtype: str, parent: str, child: str, xyz: str, rpy: str,
              axis: str | None = None, limit: tuple | None = None, damping: float | None = None) -> str:
    lines = [f'  <joint name="{name}" type="{jtype}">']
    lines.append(f'    <parent link="{parent}"/>')
    lines.append(f'    <child link="{child}"/>')
    lines.append(f'    <origin xyz="{xyz}" rpy="{rpy}"/>')
    if axis is not None:
        lines.append(f'    <axis xyz="{axis}"/>')
    if limit is not None:
        lo, hi, vel, eff = (_fmt(v) for v in limit)
        lines.append(f'    <limit lower="{lo}" upper="{hi}" velocity="{vel}" effort="{eff}"/>')
    if damping is not None:
        lines.append(f'    <dynamics damping="{_fmt(damping)}"/>')
    lines.append("  </joint>")
    return "\n".join(lines)


def build() -> str:
    out = ['<?xml version="1.0"?>',
           "<!-- GENERATED by make_urdf.py - do not edit by hand; see README.md for provenance. -->",
           "<!-- Baxter (Rethink Robotics) kinematics/inertials, primitive geometry only. BSD licence. -->",
           '<robot name="baxter">']
    for cname, rgba in COLORS.items():
        out.append(f'  <material name="{cname}"><color rgba="{rgba}"/></material>')

    # ---- base, torso, pedestal, head
    # the table's `base` has no <inertial>; a tiny one silences PyBullet's "No inertial data"
    # warning (the base is fixed, so it has no effect)
    out.append(link_xml("base", TINY_MASS, "0 0 0", (TINY_I, TINY_I, TINY_I, 0, 0, 0), [], [], "black"))
    tsize, tctr = TORSO_BOX
    torso_geo = [("box", tsize, tctr, "0 0 0")]
    out.append(link_xml("torso", TORSO_MASS, "0 0 0", TORSO_INERTIA,
                        torso_geo, torso_geo, "dark_grey"))
    out.append(joint_xml("torso_t0", "fixed", "base", "torso", "0 0 0", "0 0 0"))
    (pr, pl), pctr = PEDESTAL_CYL
    ped_geo = [("cylinder", (pr, pl), pctr, "0 0 0"), ("box", PEDESTAL_FOOT[0], PEDESTAL_FOOT[1], "0 0 0")]
    out.append(link_xml("pedestal", PEDESTAL_MASS, "0 0 0", cyl_inertia(PEDESTAL_MASS, pr, pl),
                        ped_geo, ped_geo, "black"))
    out.append(joint_xml("pedestal_fixed", "fixed", "torso", "pedestal", "0 0 0", "0 0 0"))
    hsize, hctr = HEAD_BOX
    out.append(link_xml("head", HEAD_MASS, "0 0 0", HEAD_INERTIA,
                        [("box", hsize, hctr, "0 0 0")], [("sphere", (0.001,), "0 0 0", "0 0 0")],
                        "black"))
    out.append(joint_xml("head_pan", "revolute", "torso", "head", "0.06 0 0.686", "0 0 0",
                         axis="0 0 1", limit=(-1.3963, 1.3963, 1, 0.9)))

    # ---- arms
    for side in ("left", "right"):
        g = side[0]  # gripper prefix: l_gripper_* / r_gripper_*
        for suffix in ARM_LINK_ORDER:
            mass, com, inertia, geo = ARM_LINKS[suffix]
            material = "silver" if suffix in ("gripper_base_link", "hand_link") else "baxter_red"
            out.append(link_xml(f"{side}_{suffix}", mass, com, inertia, geo, geo, material))
        xyz, rpy = MOUNTS[side]
        out.append(joint_xml(f"{side}_torso_arm_mount", "fixed", "torso", f"{side}_arm_mount", xyz, rpy))
        for name, parent, child, xyz, rpy, lo, hi, vel, eff, damp in ARM_JOINTS:
            out.append(joint_xml(f"{side}_{name}", "revolute", f"{side}_{parent}", f"{side}_{child}",
                                 xyz, rpy, axis="0 0 1", limit=(lo, hi, vel, eff), damping=damp))
        for name, parent, child, xyz, rpy in ARM_FIXED:
            out.append(joint_xml(f"{side}_{name}", "fixed", f"{side}_{parent}", f"{side}_{child}", xyz, rpy))
        # fingers
        for suffix, (mass, geo) in FINGER_LINKS.items():
            size = geo[0][1]
            out.append(link_xml(f"{g}_gripper_{suffix}", mass, "0 0 0", box_inertia(mass, *size),
                                geo, geo, "dark_grey"))
        for name, child, xyz, lo, hi in FINGER_JOINTS:
            out.append(joint_xml(f"{g}_gripper_{name}", "prismatic", f"{side}_gripper_base_link",
                                 f"{g}_gripper_{child}", xyz, "0 0 0", axis="0 1 0",
                                 limit=(lo, hi, 5, 20)))
        for name, parent, child, xyz in FINGER_TIP_JOINTS:
            out.append(joint_xml(f"{g}_gripper_{name}", "fixed", f"{g}_gripper_{parent}",
                                 f"{g}_gripper_{child}", xyz, "0 0 0"))
    out.append("</robot>")
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="only check that baxter.urdf is up to date")
    args = ap.parse_args(argv)
    text = build()
    if args.check:
        ok = OUT.is_file() and OUT.read_text() == text
        print(f"{OUT}: {'up to date' if ok else 'OUT OF DATE'}")
        return 0 if ok else 1
    OUT.write_text(text)
    print(f"wrote {OUT} ({len(text)} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
