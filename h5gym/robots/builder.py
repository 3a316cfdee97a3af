"""Build the URDF and the robot file of a humanoid from one parameter set.

The humanoid has a rigid torso (the root link), two 6-DOF legs (hip yaw, roll, pitch with
intersecting axes; knee pitch; ankle pitch, roll), two 6-DOF arms of the same structure
(shoulder yaw, roll, pitch; elbow pitch; wrist pitch, roll), a 1-DOF gripper per hand, a 2-DOF
neck and two eyes. With every joint at zero the legs are straight and the arms hang down.
Every link is a primitive (box or cylinder) whose inertia is computed from its shape and mass, so
the URDF is self-contained. H5 is one parameter set (``h5gym/robots/h5/h5_params.yaml``); the tests
build a differently proportioned humanoid with other link names from another.

Frames: x forward, y left, z up; lengths in m, masses in kg, angles in rad, torques in N·m.
"""

from __future__ import annotations

from typing import Literal
from xml.sax.saxutils import quoteattr

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

Vec3 = tuple[float, float, float]


class Shape(BaseModel):
    """A link's geometry and mass: a box (``size`` = x, y, z extents) or a cylinder along z."""

    model_config = ConfigDict(extra="forbid")
    kind: Literal["box", "cylinder"]
    mass: float = Field(gt=0, description="kg")
    size: Vec3 = Field(description="box extents x, y, z in m; for a cylinder (2r, 2r, length)")
    center: Vec3 = Field(default=(0.0, 0.0, 0.0), description="shape centre in the link frame, m")


class JointLimit(BaseModel):
    """Position range (rad), velocity (rad/s) and torque (N·m) limits of one joint."""

    model_config = ConfigDict(extra="forbid")
    lower: float
    upper: float
    velocity: float = Field(gt=0)
    effort: float = Field(gt=0)


class LimbParams(BaseModel):
    """A 6-DOF limb: three intersecting proximal joints, a middle pitch joint, two distal joints.

    ``root_offset`` is the proximal joint centre in the torso frame for the left limb (the right
    one is mirrored in y). ``upper_length`` and ``lower_length`` are the segment lengths along
    -z. ``end_offset`` is the end-effector frame (sole or palm centre) in the distal link frame.
    ``bend`` is the sign of the middle joint when flexed (+1 knee, -1 elbow).
    """

    model_config = ConfigDict(extra="forbid")
    root_offset: Vec3
    upper_length: float = Field(gt=0)
    lower_length: float = Field(gt=0)
    end_offset: Vec3
    bend: Literal[-1, 1]
    contact_size: tuple[float, float] = Field(description="contact rectangle x, y extents, m")
    links: list[Shape] = Field(
        min_length=6, max_length=6, description="shapes of the six links from proximal to distal"
    )
    limits: list[JointLimit] = Field(min_length=6, max_length=6)


class HumanoidParams(BaseModel):
    """Every number and name that defines a humanoid built by :func:`build_urdf`."""

    model_config = ConfigDict(extra="forbid")
    name: str
    torso: Shape
    leg: LimbParams
    arm: LimbParams
    hand: Shape = Field(description="gripper finger shape (the hand itself is the arm's last link)")
    hand_joint: JointLimit
    hand_joint_offset: Vec3 = Field(description="gripper joint in the wrist-roll link frame, m")
    neck_offset: Vec3 = Field(description="neck yaw joint in the torso frame, m")
    neck_pitch_offset: Vec3 = Field(description="neck pitch joint in the neck yaw link frame, m")
    neck_link: Shape
    head: Shape
    neck_limits: tuple[JointLimit, JointLimit]
    eye: Shape | None = None
    eye_offset: Vec3 = (0.0, 0.0, 0.0)
    eye_limit: JointLimit | None = None
    standing_knee_rad: float = Field(description="knee flexion of the nominal standing posture")
    seat_patch: tuple[float, float] | None = Field(
        None,
        description="seat patch under each thigh, length from the thigh's top and width, m: "
        "written into a second robot file NAME_seated.yaml (None: none)",
    )
    names: dict[str, str] = Field(
        default_factory=dict,
        description="optional renaming of the canonical link and joint names (canonical -> new)",
    )


LEG_JOINTS = ("hip_yaw", "hip_roll", "hip_pitch", "knee_pitch", "ankle_pitch", "ankle_roll")
ARM_JOINTS = ("shoulder_yaw", "shoulder_roll", "shoulder_pitch", "elbow_pitch", "wrist_pitch", "wrist_roll")
LIMB_AXES = ((0, 0, 1), (1, 0, 0), (0, 1, 0), (0, 1, 0), (0, 1, 0), (1, 0, 0))
SIDES = (("l", 1.0), ("r", -1.0))


def shape_inertia(shape: Shape) -> np.ndarray:
    """Principal inertia (Ixx, Iyy, Izz) of a solid box or z-cylinder about its centre, kg·m²."""
    m = shape.mass
    x, y, z = shape.size
    if shape.kind == "box":
        return m / 12.0 * np.array([y * y + z * z, x * x + z * z, x * x + y * y])
    r = x / 2.0
    side = m * (3 * r * r + z * z) / 12.0
    return np.array([side, side, m * r * r / 2.0])


def _f(v: float) -> str:
    return f"{v:.9g}"


def _xyz(v: Vec3 | np.ndarray) -> str:
    return " ".join(_f(float(c)) for c in v)


class _Writer:
    def __init__(self, names: dict[str, str]) -> None:
        self.names = names
        self.parts: list[str] = []

    def n(self, canonical: str) -> str:
        return self.names.get(canonical, canonical)

    def link(self, name: str, shape: Shape | None, mirror: float = 1.0) -> None:
        name = self.n(name)
        if shape is None:
            # Frame-only link: a negligible inertia so that every simulator keeps it massless.
            self.parts.append(
                f'  <link name={quoteattr(name)}>\n    <inertial><origin xyz="0 0 0"/>'
                '<mass value="1e-06"/><inertia ixx="1e-12" ixy="0" ixz="0" iyy="1e-12" iyz="0" '
                'izz="1e-12"/></inertial>\n  </link>'
            )
            return
        c = (shape.center[0], mirror * shape.center[1], shape.center[2])
        ixx, iyy, izz = shape_inertia(shape)
        if shape.kind == "box":
            geom = f'<box size="{_xyz(shape.size)}"/>'
        else:
            geom = f'<cylinder radius="{_f(shape.size[0] / 2)}" length="{_f(shape.size[2])}"/>'
        self.parts.append(
            f"  <link name={quoteattr(name)}>\n"
            f'    <inertial><origin xyz="{_xyz(c)}" rpy="0 0 0"/><mass value="{_f(shape.mass)}"/>'
            f'<inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" izz="{_f(izz)}"/>'
            "</inertial>\n"
            f'    <visual><origin xyz="{_xyz(c)}"/><geometry>{geom}</geometry></visual>\n'
            f'    <collision><origin xyz="{_xyz(c)}"/><geometry>{geom}</geometry></collision>\n'
            "  </link>"
        )

    def joint(
        self,
        name: str,
        parent: str,
        child: str,
        xyz: Vec3 | np.ndarray,
        axis: Vec3 | None = None,
        limit: JointLimit | None = None,
        kind: str = "revolute",
    ) -> None:
        body = (
            f"  <joint name={quoteattr(self.n(name))} type={quoteattr(kind)}>\n"
            f"    <parent link={quoteattr(self.n(parent))}/><child link={quoteattr(self.n(child))}/>\n"
            f'    <origin xyz="{_xyz(xyz)}" rpy="0 0 0"/>\n'
        )
        if axis is not None and limit is not None:
            body += (
                f'    <axis xyz="{_xyz(axis)}"/>\n'
                f'    <limit lower="{_f(limit.lower)}" upper="{_f(limit.upper)}" '
                f'velocity="{_f(limit.velocity)}" effort="{_f(limit.effort)}"/>\n'
                '    <dynamics damping="0.0" friction="0.0"/>\n'
            )
        self.parts.append(body + "  </joint>")


def _mirror_limit(lim: JointLimit, axis: Vec3, mirror: float) -> JointLimit:
    """Right-side limits: roll and yaw ranges flip sign under the y-mirror, pitch ranges do not."""
    if mirror > 0 or axis == (0, 1, 0):
        return lim
    return lim.model_copy(update={"lower": -lim.upper, "upper": -lim.lower})


def _limb(
    w: _Writer, p: LimbParams, prefix: str, joints: tuple[str, ...], end: str, side: str, mirror: float
) -> None:
    s = side + "_"
    ro = p.root_offset
    placements: list[Vec3] = [
        (ro[0], mirror * ro[1], ro[2]),
        (0, 0, 0),
        (0, 0, 0),
        (0, 0, -p.upper_length),
        (0, 0, -p.lower_length),
        (0, 0, 0),
    ]
    parent = "torso"
    for k, (jname, axis) in enumerate(zip(joints, LIMB_AXES, strict=True)):
        child = f"{s}{prefix}{k + 1}_link"
        w.link(child, p.links[k], mirror)
        w.joint(f"{s}{jname}", parent, child, placements[k], axis, _mirror_limit(p.limits[k], axis, mirror))
        parent = child
    eo = p.end_offset
    w.link(f"{s}{end}", None)
    w.joint(f"{s}{end}_fixed", parent, f"{s}{end}", (eo[0], mirror * eo[1], eo[2]), kind="fixed")


def build_urdf(params: HumanoidParams) -> str:
    """The URDF text of the humanoid described by ``params`` (deterministic: same params, same text)."""
    w = _Writer(params.names)
    w.parts.append(f'<?xml version="1.0"?>\n<robot name={quoteattr(params.name)}>')
    w.link("torso", params.torso)
    for side, mirror in SIDES:
        _limb(w, params.leg, "leg", LEG_JOINTS, "sole", side, mirror)
    for side, mirror in SIDES:
        _limb(w, params.arm, "arm", ARM_JOINTS, "palm", side, mirror)
        w.link(f"{side}_finger_link", params.hand, mirror)
        w.joint(
            f"{side}_gripper",
            f"{side}_arm6_link",
            f"{side}_finger_link",
            params.hand_joint_offset,
            (0, 1, 0),
            params.hand_joint,
        )
    w.link("neck_link", params.neck_link)
    w.joint("neck_yaw", "torso", "neck_link", params.neck_offset, (0, 0, 1), params.neck_limits[0])
    w.link("head_link", params.head)
    w.joint(
        "neck_pitch", "neck_link", "head_link", params.neck_pitch_offset, (0, 1, 0), params.neck_limits[1]
    )
    if params.eye is not None and params.eye_limit is not None:
        for side, mirror in SIDES:
            eo = params.eye_offset
            w.link(f"{side}_eye_link", params.eye)
            w.joint(
                f"{side}_eye_yaw",
                "head_link",
                f"{side}_eye_link",
                (eo[0], mirror * eo[1], eo[2]),
                (0, 0, 1),
                params.eye_limit,
            )
    w.parts.append("</robot>\n")
    return "\n".join(w.parts)


def standing_height(params: HumanoidParams) -> float:
    """Height of the torso origin above the soles with every joint at zero, m."""
    leg = params.leg
    return -(leg.root_offset[2] - leg.upper_length - leg.lower_length + leg.end_offset[2])


def build_robot_file(params: HumanoidParams, urdf_file: str) -> dict[str, object]:
    """The robot file (YAML mapping) that goes with :func:`build_urdf`'s URDF.

    The nominal standing posture flexes the knees by ``standing_knee_rad`` and keeps the soles flat
    under the hips; its torso height is derived from the leg geometry.
    """
    n = params.names.get
    leg = params.leg
    a, b = leg.upper_length, leg.lower_length
    knee = params.standing_knee_rad
    leg_len = float(np.sqrt(a * a + b * b + 2 * a * b * np.cos(knee)))
    alpha = float(np.arcsin(a * np.sin(knee) / leg_len))
    torso_z = -(leg.root_offset[2] - leg_len + leg.end_offset[2])
    limbs: dict[str, object] = {}
    posture: dict[str, float] = {}
    for side, word in (("l", "left"), ("r", "right")):
        for kind, joints, end, p in (
            ("leg", LEG_JOINTS, "sole", params.leg),
            ("arm", ARM_JOINTS, "palm", params.arm),
        ):
            names = [n(f"{side}_{j}", f"{side}_{j}") for j in joints]
            limbs[f"{word}_{kind}"] = {
                "joints": names,
                "end_effector": n(f"{side}_{end}", f"{side}_{end}"),
                "bend": p.bend,
            }
        hip_pitch, knee_j, ankle_pitch = (
            n(f"{side}_{j}", f"{side}_{j}") for j in ("hip_pitch", "knee_pitch", "ankle_pitch")
        )
        posture[hip_pitch] = -(knee - alpha)
        posture[knee_j] = knee
        posture[ankle_pitch] = -alpha
    contacts = {}
    for side in ("l", "r"):
        contacts[n(f"{side}_sole", f"{side}_sole")] = {"size": list(leg.contact_size)}
        contacts[n(f"{side}_palm", f"{side}_palm")] = {"size": list(params.arm.contact_size)}
    return {
        "name": params.name,
        "urdf": urdf_file,
        "torso": n("torso", "torso"),
        "limbs": limbs,
        "contacts": contacts,
        "standing": {
            "torso_height": round(torso_z, 9),
            "joints": {k: round(float(v), 9) for k, v in posture.items()},
        },
    }


def seated_robot_file(params: HumanoidParams, urdf_file: str) -> dict[str, object] | None:
    """:func:`build_robot_file`'s robot file plus a seat patch under each thigh (``l_thigh``,
    ``r_thigh``), named ``NAME_seated``; None without ``seat_patch``.

    Each patch lies on the thigh link (the link after the hip pitch joint) at the bottom of its
    shape (half its x extent behind the axis, the side a level thigh sits on), from the shape's top
    ``seat_patch[0]`` along the thigh; its x axis points along the thigh to the knee, its z axis
    (the normal) out of the seat when the thigh is level.
    """
    if params.seat_patch is None:
        return None
    n = params.names.get
    thigh = params.leg.links[2]
    length, width = params.seat_patch
    top = thigh.center[2] + 0.5 * thigh.size[2]
    out = build_robot_file(params, urdf_file)
    out["name"] = f"{params.name}_seated"
    contacts = dict(out["contacts"])  # type: ignore[call-overload]
    for side in ("l", "r"):
        contacts[f"{side}_thigh"] = {
            "size": [length, width],
            "link": n(f"{side}_leg3_link", f"{side}_leg3_link"),
            "xyz": [round(-0.5 * thigh.size[0], 9), 0.0, round(top - 0.5 * length, 9)],
            "rpy": [0.0, round(float(np.pi / 2), 9), 0.0],
        }
    out["contacts"] = contacts
    return out
