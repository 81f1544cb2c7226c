"""Generate grasp_env/assets/ur10.urdf from the DH model and limits in grasp_env.sim.kinematics.

Link i's URDF frame is DH frame i-1 rotated by q_i about its z axis, so the fixed part of each DH
transform, Tz(d) Tx(a) Rx(alpha), becomes the origin of the next joint and ``tool0`` (a fixed
joint on ``wrist_3_link``) is exactly DH frame 6, the flange, whatever q is. Geometry: cylinders
sized like the real UR10's housings and tubes (the real lateral offsets of the upper arm and the
forearm are kept as geometry; they cancel in the kinematics, which only see d4). Each link's mass
(the public UR10 URDF's) is spread over its primitives by volume; the inertial block is that
body's centre of mass and principal inertia.

Usage: ``python scripts/bench/build_ur10_urdf.py`` (writes the file) or ``--check`` (exit 1 when the
committed file differs from what would be generated).
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from grasp_env.cli import run_script
from grasp_env.objects.mass import MassProperties
from grasp_env.objects.primitives import Cylinder
from grasp_env.sim import kinematics as kin
from grasp_env.sim.transforms import rpy_from_rotation

HOUSING = "ur_dark_grey"
TUBE = "ur_dark_blue"
MATERIALS = {HOUSING: (0.22, 0.23, 0.25, 1.0), TUBE: (0.10, 0.18, 0.36, 1.0)}
LINK_NAMES = (
    "base_link",
    "shoulder_link",
    "upper_arm_link",
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
)
TOOL0_MASS = 1e-3  # "massless" flange frame; a positive mass keeps pybullet's dynamics well posed
ALONG_X = (0.0, math.pi / 2, 0.0)  # rpy turning a cylinder's axis (local z) onto x
ALONG_Y = (math.pi / 2, 0.0, 0.0)
ALONG_Z = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class LinkPart:
    """One cylinder of a link, placed in the link frame, and the URDF material it is drawn in."""

    cylinder: Cylinder
    material: str


def part(
    radius: float, length: float, xyz: tuple[float, float, float], rpy: tuple[float, float, float], material: str
) -> LinkPart:
    """A cylinder along its local z; its density is set per link by :func:`rigid_body`."""
    return LinkPart(Cylinder(radius=radius, height=length, position=xyz, rpy=rpy, density=1.0), material)


def link_geometry() -> list[list[LinkPart]]:
    """Primitives of the 7 links, each in its URDF link frame (z = its joint axis)."""
    d1, _, _, d4, d5, d6 = kin.DH_D.tolist()
    a2, a3 = kin.DH_A[1:3].tolist()
    upper_arm_lateral = 0.176  # lateral (joint-axis) offsets of the real UR10's tubes
    forearm_lateral = 0.049
    return [
        # base: the mounting cylinder under the shoulder housing
        [part(0.080, 0.050, (0.0, 0.0, 0.025), ALONG_Z, HOUSING)],
        # shoulder: housing of joint 2, whose axis is -y here (lateral +z1 = -y)
        [part(0.075, 0.170, (0.0, -0.015, d1), ALONG_Y, HOUSING)],
        # upper arm: shoulder cap, tube, elbow housing
        [
            part(0.075, 0.130, (0.0, 0.0, 0.165), ALONG_Z, HOUSING),
            part(0.060, abs(a2) - 0.150, (a2 / 2, 0.0, upper_arm_lateral), ALONG_X, TUBE),
            part(0.065, 0.126, (a2, 0.0, 0.173), ALONG_Z, HOUSING),
        ],
        # forearm: elbow side, tube towards wrist 1
        [
            part(0.060, 0.110, (0.0, 0.0, 0.055), ALONG_Z, HOUSING),
            part(0.045, abs(a3) - 0.105, ((a3 - 0.015) / 2, 0.0, forearm_lateral), ALONG_X, TUBE),
        ],
        # wrist 1 housing along its axis, up to the wrist 2 housing
        [part(0.046, d4 - 0.046, (0.0, 0.0, (d4 - 0.046) / 2), ALONG_Z, HOUSING)],
        # wrist 2 housing along its axis, up to the wrist 3 housing
        [part(0.046, d5, (0.0, 0.0, d5 / 2 - 0.046), ALONG_Z, HOUSING)],
        # wrist 3 housing and the tool flange (63 mm), ending at tool0
        [
            part(0.046, d6 - 0.010 + 0.046, (0.0, 0.0, (d6 - 0.010 - 0.046) / 2), ALONG_Z, HOUSING),
            part(0.0315, 0.010, (0.0, 0.0, d6 - 0.005), ALONG_Z, TUBE),
        ],
    ]


def rigid_body(parts: list[LinkPart], mass: float) -> MassProperties:
    """Mass properties of a link whose ``mass`` is spread uniformly over its parts (by volume)."""
    density = mass / sum(p.cylinder.volume for p in parts)
    body = MassProperties.combine([replace(p.cylinder, density=density).mass_properties() for p in parts])
    return replace(body, mass=mass)  # the sum of the parts' masses, without its rounding


def fmt(values: tuple[float, ...] | np.ndarray) -> str:
    """Numbers as Python's shortest round-trip repr, so the file carries the exact constants."""
    return " ".join(repr(float(v) + 0.0) for v in values)  # + 0.0 turns -0.0 into 0.0


def inertial_xml(body: MassProperties) -> str:
    """The inertial block: the centre of mass and the principal axes as the frame, the principal moments."""
    ixx, iyy, izz = (float(f"{v:.6e}") for v in body.principal_moments)
    rpy = rpy_from_rotation(body.principal_axes)  # frames near identity, far from pitch = +-pi/2
    return (
        "    <inertial>\n"
        f'      <origin xyz="{fmt(np.round(body.com, 6))}" rpy="{fmt(np.round(rpy, 6))}"/>\n'
        f'      <mass value="{body.mass!r}"/>\n'
        f'      <inertia ixx="{ixx!r}" ixy="0.0" ixz="0.0" iyy="{iyy!r}" iyz="0.0" izz="{izz!r}"/>\n'
        "    </inertial>\n"
    )


def shape_xml(link_part: LinkPart, tag: str) -> str:
    material = f'      <material name="{link_part.material}"/>\n' if tag == "visual" else ""
    c = link_part.cylinder
    return (
        f"    <{tag}>\n"
        f'      <origin xyz="{fmt(np.round(c.position, 6))}" rpy="{fmt(c.rpy)}"/>\n'
        f'      <geometry><cylinder radius="{float(c.radius)!r}" length="{round(float(c.height), 6)!r}"/></geometry>\n'
        f"{material}"
        f"    </{tag}>\n"
    )


def build_urdf() -> str:
    """The UR10 URDF as a string."""
    out = ['<?xml version="1.0"?>\n', "<!-- Generated by scripts/bench/build_ur10_urdf.py; do not edit. -->\n"]
    out.append('<robot name="ur10">\n')
    for name, rgba in MATERIALS.items():
        out.append(f'  <material name="{name}"><color rgba="{fmt(rgba)}"/></material>\n')
    for name, parts, mass in zip(LINK_NAMES, link_geometry(), kin.LINK_MASSES):
        out.append(f'  <link name="{name}">\n')
        out.append(inertial_xml(rigid_body(parts, float(mass))))
        out.extend(shape_xml(p, "visual") for p in parts)
        out.extend(shape_xml(p, "collision") for p in parts)
        out.append("  </link>\n")
    out.append('  <link name="tool0">\n')
    out.append(inertial_xml(MassProperties(TOOL0_MASS, np.zeros(3), np.diag(np.full(3, 1e-8)))))
    out.append("  </link>\n")
    for i, joint in enumerate(kin.JOINT_NAMES):
        # joint i+1 sits where the fixed part of DH transform i leaves frame i (identity for joint 1)
        xyz = (kin.DH_A[i - 1], 0.0, kin.DH_D[i - 1]) if i else (0.0, 0.0, 0.0)
        rpy = (kin.DH_ALPHA[i - 1], 0.0, 0.0) if i else (0.0, 0.0, 0.0)
        out.append(
            f'  <joint name="{joint}" type="revolute">\n'
            f'    <parent link="{LINK_NAMES[i]}"/>\n'
            f'    <child link="{LINK_NAMES[i + 1]}"/>\n'
            f'    <origin xyz="{fmt(xyz)}" rpy="{fmt(rpy)}"/>\n'
            '    <axis xyz="0 0 1"/>\n'
            f'    <limit lower="{float(kin.JOINT_LIMITS[0, i])!r}" upper="{float(kin.JOINT_LIMITS[1, i])!r}"'
            f' effort="{float(kin.JOINT_EFFORT_LIMITS[i])!r}" velocity="{float(kin.JOINT_VELOCITY_LIMITS[i])!r}"/>\n'
            "  </joint>\n"
        )
    out.append(
        '  <joint name="wrist_3_link-tool0_fixed_joint" type="fixed">\n'
        '    <parent link="wrist_3_link"/>\n'
        '    <child link="tool0"/>\n'
        f'    <origin xyz="{fmt((kin.DH_A[5], 0.0, kin.DH_D[5]))}" rpy="{fmt((kin.DH_ALPHA[5], 0.0, 0.0))}"/>\n'
        "  </joint>\n"
    )
    out.append("</robot>\n")
    return "".join(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--output", type=Path, default=kin.URDF_PATH, help="where to write (default: the package asset)"
    )
    parser.add_argument(
        "--check", action="store_true", help="only compare with the existing file; exit 1 if it differs"
    )
    args = parser.parse_args(argv)
    text = build_urdf()
    if args.check:
        current = args.output.read_text() if args.output.exists() else None
        if current != text:
            print(f"{args.output} is out of date: run python scripts/bench/build_ur10_urdf.py", file=sys.stderr)
            return 1
        print(f"{args.output} is up to date")
        return 0
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(text)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    run_script(main)
