"""Build ``assets/baxter_left_arm.xml`` from the Baxter URDF.

The MJCF holds the subtree of ``left_arm_mount`` of ``assets/baxter/baxter.urdf``:
every link becomes a body with the URDF's mass, centre of mass and inertia tensor
(rotated into the body frame, so nothing is rounded or re-diagonalised by hand),
the seven revolute joints ``left_s0 … left_w2`` become hinges with the URDF's
limits and damping, and every other joint (fixed ones, and the gripper's two
prismatic fingers) becomes a weld. The torso is fixed: ``left_arm_mount`` is
placed at its pose in the URDF's ``base`` frame. Collision primitives of the URDF
(cylinders, boxes) become geoms for looks only (contacts are off). Each hinge gets
a ``position`` actuator whose ``kp`` is the series-elastic spring stiffness, and a
zero-mass ``payload`` body sits at ``left_gripper``.

Run ``python scripts/make_baxter_mjcf.py`` to rewrite the asset; the test suite
checks that the committed file is what this script produces.
"""

from __future__ import annotations

import argparse
import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
URDF = ROOT / "assets" / "baxter" / "baxter.urdf"
OUT = ROOT / "assets" / "baxter_left_arm.xml"

ARM_JOINTS = ("left_s0", "left_s1", "left_e0", "left_e1", "left_w0", "left_w1", "left_w2")
# Series-elastic spring stiffness, N·m/rad (RPI baxter-arm-dynamic-model).
STIFFNESS = {
    "left_s0": 843.0,
    "left_s1": 843.0,
    "left_e0": 843.0,
    "left_e1": 843.0,
    "left_w0": 250.0,
    "left_w1": 250.0,
    "left_w2": 250.0,
}
# Joint velocity limits, rad/s (same source; the URDF's 1.5-4 rad/s are conservative).
VELOCITY_LIMIT = {
    "left_s0": 2.5,
    "left_s1": 2.5,
    "left_e0": 2.5,
    "left_e1": 2.5,
    "left_w0": 5.0,
    "left_w1": 5.0,
    "left_w2": 5.0,
}
# Joint damping: a damping ratio of 0.1 on each joint's own spring mode at the zero
# pose, c_i = 2 * 0.1 * sqrt(K_i * M_ii(0)). The URDF's 0.7 N·m·s/rad leaves the
# shoulder ringing at a damping ratio of 0.006 for tens of seconds; the RPI model
# uses 7 N·m·s/rad on s1 (ratio 0.075), the same order as this rule's 9.3.
DAMPING_RATIO = 0.1
MOUNT = "left_arm_mount"
GRIPPER = "left_gripper"

# Physics step: 1 ms (1 kHz, the motor loop rate), 10 substeps per 100 Hz control tick. The stiffest
# mode of the arm (the wrist spring against the wrist and gripper inertia) is below
# 60 Hz; see docs in README ("Physics timestep") and tests/test_baxter_asset.py.
TIMESTEP = 0.001


def _f(x: float) -> str:
    """Format a float with 12 significant digits, stable across platforms."""
    if x == 0:
        return "0"
    return f"{x:.12g}"


def _vec(v) -> str:
    return " ".join(_f(float(x)) for x in v)


def rpy_to_matrix(rpy) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """Rotation matrix to unit quaternion (w, x, y, z), w >= 0."""
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(m, dtype=np.float64).ravel())
    if q[0] < 0:
        q = -q
    return q


def _origin(el) -> tuple[np.ndarray, np.ndarray]:
    o = el.find("origin") if el is not None else None
    if o is None:
        return np.zeros(3), np.eye(3)
    xyz = np.array([float(x) for x in o.get("xyz", "0 0 0").split()])
    rpy = [float(x) for x in o.get("rpy", "0 0 0").split()]
    return xyz, rpy_to_matrix(rpy)


class UrdfError(ValueError):
    """The URDF does not describe Baxter's left arm as expected."""


def load_tree(urdf_path: Path):
    try:
        root = ET.parse(urdf_path).getroot()
    except FileNotFoundError:
        raise UrdfError(f"URDF not found: {urdf_path}") from None
    except ET.ParseError as err:
        raise UrdfError(f"URDF {urdf_path} is not well-formed XML: {err}") from None
    links = {lk.get("name"): lk for lk in root.findall("link")}
    joints = {j.get("name"): j for j in root.findall("joint")}
    children: dict[str, list] = {}
    parent_joint: dict[str, ET.Element] = {}
    for j in root.findall("joint"):
        p, c = j.find("parent").get("link"), j.find("child").get("link")
        children.setdefault(p, []).append(j)
        parent_joint[c] = j
    missing = [n for n in (MOUNT, GRIPPER) if n not in links]
    missing += [n for n in ARM_JOINTS if n not in joints]
    if missing:
        raise UrdfError(f"URDF {urdf_path} has no left arm: missing {', '.join(missing)}")
    return links, joints, children, parent_joint


def mount_pose(parent_joint) -> tuple[np.ndarray, np.ndarray]:
    """Pose of the arm mount in the URDF root frame (the torso is fixed)."""
    pos, rot = np.zeros(3), np.eye(3)
    link = MOUNT
    while link in parent_joint:
        j = parent_joint[link]
        if j.get("type") != "fixed":
            raise UrdfError(f"joint {j.get('name')} between the root and {MOUNT} is not fixed")
        p, r = _origin(j)
        pos, rot = p + r @ pos, r @ rot
        link = j.find("parent").get("link")
    return pos, rot


def _inertial(link, ind: str) -> list[str]:
    inertial = link.find("inertial")
    if inertial is None:
        return []
    mass = float(inertial.find("mass").get("value"))
    pos, rot = _origin(inertial)
    i = inertial.find("inertia")
    ixx, iyy, izz = (float(i.get(k)) for k in ("ixx", "iyy", "izz"))
    ixy, ixz, iyz = (float(i.get(k)) for k in ("ixy", "ixz", "iyz"))
    tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    tb = rot @ tensor @ rot.T
    full = [tb[0, 0], tb[1, 1], tb[2, 2], tb[0, 1], tb[0, 2], tb[1, 2]]
    if not np.any(full):
        # MuJoCo needs a positive-definite tensor; a point mass of 0.1 g gets 1e-12.
        full = [1e-12, 1e-12, 1e-12, 0, 0, 0]
    return [f'{ind}<inertial pos="{_vec(pos)}" mass="{_f(mass)}" fullinertia="{_vec(full)}"/>']


def _geoms(link, ind: str) -> list[str]:
    out = []
    for k, col in enumerate(link.findall("collision")):
        g = col.find("geometry")
        pos, rot = _origin(col)
        quat = matrix_to_quat(rot)
        attrs = f'pos="{_vec(pos)}" quat="{_vec(quat)}"'
        name = f"{link.get('name')}_geom{k}"
        if g.find("cylinder") is not None:
            c = g.find("cylinder")
            size = f"{_f(float(c.get('radius')))} {_f(float(c.get('length')) / 2)}"
            out.append(f'{ind}<geom name="{name}" type="cylinder" size="{size}" {attrs}/>')
        elif g.find("box") is not None:
            half = [float(x) / 2 for x in g.find("box").get("size").split()]
            out.append(f'{ind}<geom name="{name}" type="box" size="{_vec(half)}" {attrs}/>')
        elif g.find("sphere") is not None:
            r = _f(float(g.find("sphere").get("radius")))
            out.append(f'{ind}<geom name="{name}" type="sphere" size="{r}" {attrs}/>')
    return out


def _body(name, links, children, joint, pos, rot, depth, damping) -> list[str]:
    ind = "  " * depth
    quat = matrix_to_quat(rot)
    lines = [f'{ind}<body name="{name}" pos="{_vec(pos)}" quat="{_vec(quat)}">']
    link = links[name]
    lines += _inertial(link, ind + "  ")
    if joint is not None and joint.get("name") in ARM_JOINTS:
        jn = joint.get("name")
        axis = [float(x) for x in joint.find("axis").get("xyz").split()]
        lim = joint.find("limit")
        rng = f"{_f(float(lim.get('lower')))} {_f(float(lim.get('upper')))}"
        lines.append(
            f'{ind}  <joint name="{jn}" type="hinge" axis="{_vec(axis)}" range="{rng}" '
            f'damping="{_f(damping.get(jn, 0.0))}"/>'
        )
    lines += _geoms(link, ind + "  ")
    if name == GRIPPER:
        lines.append(f'{ind}  <site name="gripper" size="0.01"/>')
        lines.append(f'{ind}  <body name="payload">')
        lines.append(
            f'{ind}    <geom name="payload_geom" type="sphere" size="0.03" rgba="0.9 0.6 0.1 0.5"/>'
        )
        lines.append(f"{ind}  </body>")
    for j in children.get(name, []):
        child = j.find("child").get("link")
        p, r = _origin(j)
        lines += _body(child, links, children, j, p, r, depth + 1, damping)
    lines.append(f"{ind}</body>")
    return lines


def joint_damping(text: str) -> dict[str, float]:
    """Damping per joint for ``DAMPING_RATIO`` on its own spring mode at the zero pose."""
    import mujoco

    m = mujoco.MjModel.from_xml_string(text)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    return {
        j: round(2 * DAMPING_RATIO * math.sqrt(STIFFNESS[j] * full[i, i]), 3)
        for i, j in enumerate(ARM_JOINTS)
    }


def build_mjcf(urdf_path: Path = URDF) -> str:
    """The MJCF text for the left arm, as a string."""
    undamped = _build(urdf_path, {})
    return _build(urdf_path, joint_damping(undamped))


def _build(urdf_path: Path, damping: dict[str, float]) -> str:
    links, joints, children, parent_joint = load_tree(urdf_path)
    pos, rot = mount_pose(parent_joint)
    body = _body(MOUNT, links, children, None, pos, rot, depth=2, damping=damping)
    actuators = [
        f'    <position name="{j}" joint="{j}" kp="{_f(STIFFNESS[j])}"/>' for j in ARM_JOINTS
    ]
    vel = " ".join(_f(VELOCITY_LIMIT[j]) for j in ARM_JOINTS)
    header = f"""<!--
  Baxter left arm (7 DOF, series-elastic joints), generated by
  scripts/make_baxter_mjcf.py from assets/baxter/baxter.urdf. Do not edit by hand.

  Link masses, centres of mass and inertia tensors are the URDF's (Rethink Robotics
  baxter_description, BSD licence, see assets/baxter/LICENSE.baxter_description;
  repackaged by hpp-baxter, BSD-2, see assets/baxter/LICENSE.hpp-baxter).

  Each hinge is driven by a position actuator, ctrl = motor position theta_m, whose
  kp is the series-elastic spring (N m/rad): the outer-loop model of the paper,
  M(q) q'' + C q' + G = K (theta_m - q). Joint damping gives each joint's own spring
  mode a damping ratio of {DAMPING_RATIO} at the zero pose (see the generator).
  Contacts are off; joint limits are the URDF's. Timestep {TIMESTEP} s (see README).
  The payload body at the gripper has zero mass; nacjax sets its mass at run time.
-->"""
    lines = [
        header,
        '<mujoco model="baxter_left_arm">',
        '  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>',
        f'  <option timestep="{_f(TIMESTEP)}" integrator="implicitfast" iterations="4" ls_iterations="8">',
        '    <flag contact="disable"/>',
        "  </option>",
        "  <default>",
        '    <geom contype="0" conaffinity="0" rgba="0.5 0.1 0.1 1"/>',
        "  </default>",
        "  <custom>",
        f'    <numeric name="velocity_limit" data="{vel}"/>',
        "  </custom>",
        "  <worldbody>",
        '    <light pos="0 0 3" dir="0 0 -1"/>',
        '    <geom name="floor" type="plane" size="2 2 0.1" pos="0 0 -0.9" rgba="0.8 0.8 0.8 1"/>',
        *body,
        "  </worldbody>",
        "  <actuator>",
        *actuators,
        "  </actuator>",
        "</mujoco>",
        "",
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--urdf", type=Path, default=URDF)
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--check", action="store_true", help="fail if --out differs from the build")
    args = ap.parse_args(argv)
    try:
        text = build_mjcf(args.urdf)
    except UrdfError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if args.check:
        same = args.out.exists() and args.out.read_text() == text
        print("up to date" if same else f"{args.out} differs from the build")
        return 0 if same else 1
    args.out.write_text(text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
