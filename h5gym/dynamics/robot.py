"""The robot as the core sees it: a Pinocchio free-flyer model plus the limbs and contacts.

A :class:`Robot` is built from a URDF text and a robot-file mapping (``docs/robots.md``; e.g.
``h5gym/robots/h5/h5.yaml``); reading files is the job of :mod:`h5gym.robots`. Nothing here is
specific to H5. A limb is a chain of six revolute joints from the torso to an end-effector frame;
plugins find limbs by role (:data:`ROLES`, :meth:`Robot.limb_for`). Limbs whose geometry meets the
closed form's assumptions (three intersecting proximal axes yaw, roll, pitch; a middle pitch joint;
a distal pitch-roll pair; unrotated joint frames; segments along -z) are solved in closed form
(:mod:`h5gym.dynamics.kinematics`), the others numerically (:mod:`h5gym.dynamics.numeric_ik`).

Frames: world z up, x forward, y left. ``q = [torso xyz, torso quaternion (x, y, z, w), joints]``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from h5gym.errors import RobotDescriptionError, unknown_name_hint

_AXES = ("RZ", "RX", "RY", "RY", "RY", "RX")
#: The roles plugins address limbs by; a limb's end effector is its sole (legs) or palm (arms).
ROLES = ("left_leg", "right_leg", "left_arm", "right_arm")
#: IK methods of a limb: ``auto`` picks the closed form where its assumptions hold.
IK_METHODS = ("auto", "closed_form", "numeric")
#: Fields of a robot file (docs/robots.md).
ROBOT_FILE_FIELDS = (
    "name",
    "urdf",
    "package_dirs",
    "frames",
    "torso",
    "limbs",
    "contacts",
    "standing",
    "servo_hz",
)
#: Joint servo (and physics) rate of a robot file without ``servo_hz``, Hz: H5's 1 ms loop.
DEFAULT_SERVO_HZ = 1000.0
_LIMB_FIELDS = ("joints", "end_effector", "bend", "role", "ik")


@dataclass(frozen=True)
class Limb:
    """A 6-DOF limb: six revolute joints from the torso to an end-effector frame.

    Attributes:
        name: limb name from the robot file (``left_leg``...).
        joints: the six joint names, proximal to distal.
        q_index: indices of those joints in ``q`` (free-flyer convention), shape (6,).
        end_effector: name of the end-effector frame (sole or palm centre).
        bend: sign of the middle joint when flexed (+1 knee, -1 elbow).
        root_offset: proximal joint centre in the torso frame, m, shape (3,).
        upper_length: proximal to middle joint distance, m.
        lower_length: middle to distal joint distance, m.
        end_rotation: orientation of the end-effector frame in the distal link frame, (3, 3).
        end_position: end-effector frame origin in the distal link frame, m, (3,).
        lower: lower joint limits, rad, (6,).
        upper: upper joint limits, rad, (6,).
        role: the role plugins find it by (:data:`ROLES`), or None.
        ik: ``"closed_form"`` or ``"numeric"``: which inverse kinematics solves it.
        ik_reason: why the closed form does not apply (empty for closed-form limbs).
        placement_rotation: each joint frame's orientation in its parent joint frame (the first
            in the torso frame) at zero angle, (6, 3, 3).
        placement_translation: each joint frame's origin in its parent joint frame, m, (6, 3).
        axes: each joint's rotation axis in its own frame, unit, (6, 3).
        q_start: angles the numeric IK starts from without a warm start (the standing posture's,
            clipped to the limits), rad, (6,).
    """

    name: str
    joints: tuple[str, ...]
    q_index: np.ndarray
    end_effector: str
    bend: int
    root_offset: np.ndarray
    upper_length: float
    lower_length: float
    end_rotation: np.ndarray
    end_position: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    role: str | None = None
    ik: str = "closed_form"
    ik_reason: str = ""
    placement_rotation: np.ndarray = field(default_factory=lambda: np.tile(np.eye(3), (6, 1, 1)))
    placement_translation: np.ndarray = field(default_factory=lambda: np.zeros((6, 3)))
    axes: np.ndarray = field(default_factory=lambda: np.zeros((6, 3)))
    q_start: np.ndarray = field(default_factory=lambda: np.zeros(6))


@dataclass(frozen=True)
class Contact:
    """A contact patch: a rectangle of ``size`` (x, y extents, m) centred on frame ``frame``.

    Its normal is the frame's z axis; ``limb`` is the limb that ends in that frame.
    """

    name: str
    frame: str
    size: np.ndarray
    limb: str

    def corners(self, position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        """World corners of the patch for frame poses (..., 3) and (..., 3, 3): shape (..., 4, 3)."""
        hx, hy = 0.5 * self.size
        local = np.array([[hx, hy, 0.0], [-hx, hy, 0.0], [-hx, -hy, 0.0], [hx, -hy, 0.0]])
        return position[..., None, :] + np.einsum("...ij,kj->...ki", rotation, local)


@dataclass(frozen=True)
class Robot:
    """A humanoid: Pinocchio model (free-flyer root at the torso), limbs, contacts, standing posture.

    Attributes:
        name: robot name.
        urdf: the URDF text the model was built from.
        model: Pinocchio model with a free-flyer root joint.
        torso: name of the root (torso) link.
        limbs: 6-DOF limbs by name.
        contacts: contact patches by name (keyed like the end-effector frames).
        standing_torso_height: torso origin height above flat soles in the nominal posture, m.
        standing_joints: joint angles of the nominal posture that are not set by the limbs, rad.
        description: the robot-file mapping the robot was built from (stored in trajectory files).
        source: the robot file it was read from (for messages), or ``""``.
        servo_hz: rate of the joint PD servo loop the simulator runs the robot at, Hz: fast enough
            for the stiffness its effort limits call for on its lightest links (see
            :mod:`h5gym.sim.world`).
    """

    name: str
    urdf: str
    model: pin.Model
    torso: str
    limbs: dict[str, Limb]
    contacts: dict[str, Contact]
    standing_torso_height: float
    standing_joints: dict[str, float] = field(default_factory=dict)
    description: dict[str, Any] = field(default_factory=dict, repr=False)
    source: str = ""
    servo_hz: float = DEFAULT_SERVO_HZ

    @property
    def mass(self) -> float:
        """Total mass, kg."""
        return float(sum(inertia.mass for inertia in self.model.inertias))

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the actuated joints in ``q[7:]`` order."""
        return tuple(self.model.names[2:])

    @property
    def roles(self) -> dict[str, str]:
        """Limb name by role, for the roles this robot's limbs play."""
        return {limb.role: name for name, limb in self.limbs.items() if limb.role is not None}

    def limb_for(self, role: str) -> Limb:
        """The limb that plays ``role`` (``left_leg``, ``right_leg``, ``left_arm``, ``right_arm``).

        Raises:
            RobotDescriptionError: no limb plays that role; names the role and the robot file.
        """
        name = self.roles.get(role)
        if name is None:
            where = self.source or f"robot {self.name!r}"
            known = ", ".join(self.roles) or "none"
            raise RobotDescriptionError(
                f"{where}: no limb has the role {role!r} (roles here: {known}); name a limb {role} "
                f"or give it 'role: {role}'"
            )
        return self.limbs[name]

    def q_index(self, joint: str) -> int:
        """Index of joint ``joint`` in ``q`` (free-flyer convention)."""
        if not self.model.existJointName(joint):
            raise RobotDescriptionError(f"robot {self.name!r} has no joint {joint!r}")
        return int(self.model.joints[self.model.getJointId(joint)].idx_q)

    def frame_id(self, frame: str) -> int:
        """Pinocchio id of frame ``frame``."""
        if not self.model.existFrame(frame):
            raise RobotDescriptionError(f"robot {self.name!r} has no frame {frame!r}")
        return int(self.model.getFrameId(frame))

    def limb_of(self, contact: str) -> Limb:
        """The limb whose end effector is contact ``contact``."""
        return self.limbs[self.contacts[contact].limb]

    def neutral(self) -> np.ndarray:
        """``q`` with the torso at the origin and every joint at zero."""
        return np.asarray(pin.neutral(self.model), dtype=float)


def _joint_axis(model: pin.Model, jid: int) -> np.ndarray | None:
    """Rotation axis (3,) of a 1-DOF revolute joint in its own frame, or None for other joints."""
    joint = model.joints[jid]
    if joint.nq != 1 or joint.nv != 1:
        return None
    data = joint.createData()
    joint.calc(data, np.zeros(1))
    s = np.asarray(data.S).reshape(6)
    if not np.allclose(s[:3], 0.0) or not np.isclose(np.linalg.norm(s[3:]), 1.0):
        return None
    return s[3:].copy()


def _closed_form_violation(model: pin.Model, ids: list[int], joints: tuple[str, ...]) -> str:
    """The first closed-form assumption the chain breaks, in words, or ``""`` when it meets them all."""
    for k, (jid, axis) in enumerate(zip(ids, _AXES, strict=True)):
        if not model.joints[jid].shortname().endswith(axis):
            return f"joint {joints[k]} does not rotate about {axis[1].lower()}"
        if not np.allclose(model.jointPlacements[jid].rotation, np.eye(3), atol=1e-12):
            return f"joint {joints[k]} frame is rotated"
    t = [np.asarray(model.jointPlacements[j].translation) for j in ids]
    if not (np.allclose(t[1], 0) and np.allclose(t[2], 0) and np.allclose(t[5], 0)):
        return "proximal and distal axes do not intersect"
    if not (np.allclose(t[3][:2], 0) and np.allclose(t[4][:2], 0) and t[3][2] < 0 and t[4][2] < 0):
        return "segments do not lie along -z with every joint at 0"
    return ""


def _limb(model: pin.Model, name: str, spec: Any, standing: Mapping[str, float]) -> Limb:
    where = f"limbs: {name}"
    if not isinstance(spec, Mapping):
        raise RobotDescriptionError(f"{where}: expected a mapping with {', '.join(_LIMB_FIELDS[:3])}")
    for key in spec:
        if key not in _LIMB_FIELDS:
            raise RobotDescriptionError(
                f"{where}: unknown field {key!r}{unknown_name_hint(key, _LIMB_FIELDS)}"
            )
    for key in ("joints", "end_effector", "bend"):
        if key not in spec:
            what = {
                "joints": "the six joint names, proximal to distal",
                "end_effector": "the end-effector frame",
                "bend": "+1 (knee) or -1 (elbow)",
            }[key]
            raise RobotDescriptionError(f"{where}: missing field '{key}' ({what})")
    if spec["bend"] not in (1, -1) or isinstance(spec["bend"], bool):
        raise RobotDescriptionError(f"{where}: bend: expected +1 (knee) or -1 (elbow), got {spec['bend']!r}")
    role = spec.get("role", name if name in ROLES else None)
    if role is not None and role not in ROLES:
        raise RobotDescriptionError(
            f"{where}: role: unknown role {role!r}{unknown_name_hint(str(role), ROLES)}"
        )
    method = spec.get("ik", "auto")
    if method not in IK_METHODS:
        raise RobotDescriptionError(f"{where}: ik: expected one of {', '.join(IK_METHODS)}, got {method!r}")
    if not isinstance(spec["joints"], list) or not all(isinstance(j, str) for j in spec["joints"]):
        raise RobotDescriptionError(f"{where}: joints: expected a list of six joint names")
    joints = tuple(spec["joints"])
    if len(joints) != 6:
        raise RobotDescriptionError(
            f"{where}: needs 6 joints (a full pose of its end effector), got {len(joints)}"
        )
    ids = []
    for j in joints:
        if not model.existJointName(j):
            raise RobotDescriptionError(f"{where}: no joint {j!r} in the URDF")
        ids.append(model.getJointId(j))
    axes = []
    for k, jid in enumerate(ids):
        axis = _joint_axis(model, jid)
        if axis is None:
            raise RobotDescriptionError(f"{where}: joint {joints[k]} is not a 1-DOF revolute joint")
        axes.append(axis)
        if k > 0 and model.parents[jid] != ids[k - 1]:
            raise RobotDescriptionError(f"{where}: {joints[k]} is not a child of {joints[k - 1]}")
    if model.parents[ids[0]] != 1:
        raise RobotDescriptionError(f"{where}: {joints[0]} must attach to the torso")
    end = spec["end_effector"]
    if not isinstance(end, str) or not model.existFrame(end):
        raise RobotDescriptionError(
            f"{where}: end_effector: no frame {end!r} in the URDF (add it under frames: of the robot file)"
        )
    frame = model.frames[model.getFrameId(end)]
    if frame.parentJoint != ids[5]:
        raise RobotDescriptionError(f"{where}: end_effector: frame {end} is not carried by {joints[5]}")
    violation = _closed_form_violation(model, ids, joints)
    if method == "closed_form" and violation:
        raise RobotDescriptionError(f"{where}: ik: closed_form needs another geometry: {violation}")
    numeric = method == "numeric" or (method == "auto" and bool(violation))
    q_index = np.array([model.joints[j].idx_q for j in ids])
    lower = np.array(model.lowerPositionLimit[q_index])
    upper = np.array(model.upperPositionLimit[q_index])
    placements = [model.jointPlacements[j] for j in ids]
    # The limb's joint centres at zero angles, in the torso frame: the segment lengths.
    origin = pin.SE3.Identity()
    centres = []
    for placement in placements:
        origin = origin * placement
        centres.append(np.array(origin.translation))
    q_start = np.clip([float(standing.get(j, 0.0)) for j in joints], lower, upper)
    return Limb(
        name=name,
        joints=joints,
        q_index=q_index,
        end_effector=end,
        bend=int(spec["bend"]),
        root_offset=centres[0].copy(),
        upper_length=float(np.linalg.norm(centres[3] - centres[2])),
        lower_length=float(np.linalg.norm(centres[4] - centres[3])),
        end_rotation=np.array(frame.placement.rotation),
        end_position=np.array(frame.placement.translation),
        lower=lower,
        upper=upper,
        role=role,
        ik="numeric" if numeric else "closed_form",
        ik_reason=violation if numeric and violation else ("requested in the robot file" if numeric else ""),
        placement_rotation=np.array([np.array(p.rotation) for p in placements]),
        placement_translation=np.array([np.array(p.translation) for p in placements]),
        axes=np.array(axes),
        q_start=q_start,
    )


def _contact_size(name: str, spec: Any) -> np.ndarray:
    where = f"contacts: {name}"
    if not isinstance(spec, Mapping) or "size" not in spec:
        raise RobotDescriptionError(f"{where}: expected a mapping with 'size: [x, y]' (m)")
    size = spec["size"]
    if (
        not isinstance(size, list)
        or len(size) != 2
        or not all(isinstance(v, int | float) and not isinstance(v, bool) and v > 0 for v in size)
    ):
        raise RobotDescriptionError(
            f"{where}: size: expected two positive lengths [x, y] in m (the patch's extents), got {size!r}"
        )
    return np.asarray(size, dtype=float)


def build_robot(urdf: str, description: Mapping[str, Any], source: str = "") -> Robot:
    """Build a :class:`Robot` from a URDF text and a robot-file mapping.

    Args:
        urdf: the URDF text (mesh paths already resolved: :mod:`h5gym.robots.urdf`).
        description: the robot-file mapping (``docs/robots.md``).
        source: the robot file, named in :meth:`Robot.limb_for`'s messages.

    Raises:
        RobotDescriptionError: the URDF does not parse or the robot file names frames, joints or
            limb structures the URDF does not have, or a field is missing or malformed (one line:
            the field and what was expected).
    """
    try:
        model = pin.buildModelFromXML(urdf, pin.JointModelFreeFlyer())
    except Exception as exc:  # Pinocchio raises bare RuntimeError/ValueError on bad XML
        raise RobotDescriptionError(f"URDF does not load in Pinocchio: {' '.join(str(exc).split())}") from exc
    for key in description:
        if key not in ROBOT_FILE_FIELDS:
            raise RobotDescriptionError(
                f"unknown field {key!r}{unknown_name_hint(str(key), ROBOT_FILE_FIELDS)}"
            )
    for key in ("name", "torso", "limbs", "contacts", "standing"):
        if key not in description:
            raise RobotDescriptionError(f"robot file lacks field {key!r}")
    torso = description["torso"]
    if not model.existFrame(str(torso)):
        raise RobotDescriptionError(f"torso: no link {torso!r} in the URDF")
    if model.names[1] != "root_joint" or model.frames[model.getFrameId(torso)].parentJoint != 1:
        raise RobotDescriptionError(f"torso {torso!r} is not the URDF's root link")
    standing = description["standing"]
    if not isinstance(standing, Mapping) or "torso_height" not in standing:
        raise RobotDescriptionError("standing: expected {torso_height: m, joints: {name: rad}}")
    standing_joints = {str(k): float(v) for k, v in (standing.get("joints") or {}).items()}
    for joint in standing_joints:
        if not model.existJointName(joint):
            raise RobotDescriptionError(f"standing: joints: no joint {joint!r} in the URDF")
    if not isinstance(description["limbs"], Mapping) or not isinstance(description["contacts"], Mapping):
        raise RobotDescriptionError("limbs and contacts: expected mappings by name")
    limbs = {name: _limb(model, name, spec, standing_joints) for name, spec in description["limbs"].items()}
    seen: dict[str, str] = {}
    for limb in limbs.values():
        if limb.role is not None:
            if limb.role in seen:
                raise RobotDescriptionError(
                    f"limbs: {seen[limb.role]} and {limb.name} both have role {limb.role}"
                )
            seen[limb.role] = limb.name
    by_end = {limb.end_effector: limb.name for limb in limbs.values()}
    contacts = {}
    for cname, spec in description["contacts"].items():
        size = _contact_size(cname, spec)
        if cname not in by_end:
            raise RobotDescriptionError(
                f"contacts: {cname}: not the end effector of a limb (end effectors: {', '.join(by_end)})"
            )
        contacts[cname] = Contact(cname, cname, size, by_end[cname])
    servo_hz = description.get("servo_hz", DEFAULT_SERVO_HZ)
    if isinstance(servo_hz, bool) or not isinstance(servo_hz, int | float) or servo_hz <= 0:
        raise RobotDescriptionError(f"servo_hz: expected a positive rate in Hz, got {servo_hz!r}")
    return Robot(
        name=str(description["name"]),
        urdf=urdf,
        model=model,
        torso=torso,
        limbs=limbs,
        contacts=contacts,
        standing_torso_height=float(standing["torso_height"]),
        standing_joints=standing_joints,
        description=dict(description),
        source=source,
        servo_hz=float(servo_hz),
    )
