"""The robot as the core sees it: a Pinocchio free-flyer model plus the limbs and contacts.

A :class:`Robot` is built from a URDF text and a robot-file mapping (see ``h5gym/robots/h5/h5.yaml``);
reading files is the job of :mod:`h5gym.robots`. Nothing here is specific to H5: any humanoid whose
6-DOF limbs have three intersecting proximal axes (yaw, roll, pitch), a middle pitch joint and a
distal pitch-roll pair is accepted, whatever its link names and proportions.

Frames: world z up, x forward, y left. ``q = [torso xyz, torso quaternion (x, y, z, w), joints]``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from h5gym.errors import RobotDescriptionError

_AXES = ("RZ", "RX", "RY", "RY", "RY", "RX")


@dataclass(frozen=True)
class Limb:
    """A 6-DOF limb solved by analytic inverse kinematics.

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

    @property
    def mass(self) -> float:
        """Total mass, kg."""
        return float(sum(inertia.mass for inertia in self.model.inertias))

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the actuated joints in ``q[7:]`` order."""
        return tuple(self.model.names[2:])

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


def _limb(model: pin.Model, name: str, spec: Mapping[str, Any]) -> Limb:
    joints = tuple(spec["joints"])
    if len(joints) != 6:
        raise RobotDescriptionError(f"limb {name}: needs 6 joints, got {len(joints)}")
    ids = []
    for j in joints:
        if not model.existJointName(j):
            raise RobotDescriptionError(f"limb {name}: no joint {j!r} in the URDF")
        ids.append(model.getJointId(j))
    for k, (jid, axis) in enumerate(zip(ids, _AXES, strict=True)):
        shortname = model.joints[jid].shortname()
        if not shortname.endswith(axis):
            raise RobotDescriptionError(
                f"limb {name}: joint {joints[k]} must rotate about {axis[1].lower()}, got {shortname}"
            )
        if k > 0 and model.parents[jid] != ids[k - 1]:
            raise RobotDescriptionError(f"limb {name}: {joints[k]} is not a child of {joints[k - 1]}")
        if not np.allclose(model.jointPlacements[jid].rotation, np.eye(3), atol=1e-12):
            raise RobotDescriptionError(f"limb {name}: joint {joints[k]} frame must not be rotated")
    if model.parents[ids[0]] != 1:
        raise RobotDescriptionError(f"limb {name}: {joints[0]} must attach to the torso")
    t = [np.asarray(model.jointPlacements[j].translation) for j in ids]
    if not (np.allclose(t[1], 0) and np.allclose(t[2], 0) and np.allclose(t[5], 0)):
        raise RobotDescriptionError(f"limb {name}: proximal and distal axes must intersect")
    if not (np.allclose(t[3][:2], 0) and np.allclose(t[4][:2], 0) and t[3][2] < 0 and t[4][2] < 0):
        raise RobotDescriptionError(f"limb {name}: segments must lie along -z with every joint at 0")
    end = spec["end_effector"]
    if not model.existFrame(end):
        raise RobotDescriptionError(f"limb {name}: no frame {end!r} in the URDF")
    frame = model.frames[model.getFrameId(end)]
    if frame.parentJoint != ids[5]:
        raise RobotDescriptionError(f"limb {name}: frame {end} is not carried by {joints[5]}")
    q_index = np.array([model.joints[j].idx_q for j in ids])
    return Limb(
        name=name,
        joints=joints,
        q_index=q_index,
        end_effector=end,
        bend=int(spec["bend"]),
        root_offset=t[0].copy(),
        upper_length=float(-t[3][2]),
        lower_length=float(-t[4][2]),
        end_rotation=np.array(frame.placement.rotation),
        end_position=np.array(frame.placement.translation),
        lower=np.array(model.lowerPositionLimit[q_index]),
        upper=np.array(model.upperPositionLimit[q_index]),
    )


def build_robot(urdf: str, description: Mapping[str, Any]) -> Robot:
    """Build a :class:`Robot` from a URDF text and a robot-file mapping.

    Raises:
        RobotDescriptionError: the URDF does not parse or the robot file names frames, joints or
            limb structures the URDF does not have.
    """
    try:
        model = pin.buildModelFromXML(urdf, pin.JointModelFreeFlyer())
    except Exception as exc:  # Pinocchio raises bare RuntimeError/ValueError on bad XML
        raise RobotDescriptionError(f"URDF does not load in Pinocchio: {exc}") from exc
    try:
        torso = description["torso"]
        if model.names[1] != "root_joint" or model.frames[model.getFrameId(torso)].parentJoint != 1:
            raise RobotDescriptionError(f"torso {torso!r} is not the URDF's root link")
        limbs = {name: _limb(model, name, spec) for name, spec in description["limbs"].items()}
        by_end = {limb.end_effector: limb.name for limb in limbs.values()}
        contacts = {}
        for cname, spec in description["contacts"].items():
            if cname not in by_end:
                raise RobotDescriptionError(f"contact {cname!r} is not the end effector of a limb")
            contacts[cname] = Contact(cname, cname, np.asarray(spec["size"], dtype=float), by_end[cname])
        standing = description["standing"]
        return Robot(
            name=str(description["name"]),
            urdf=urdf,
            model=model,
            torso=torso,
            limbs=limbs,
            contacts=contacts,
            standing_torso_height=float(standing["torso_height"]),
            standing_joints={k: float(v) for k, v in standing.get("joints", {}).items()},
            description=dict(description),
        )
    except KeyError as exc:
        raise RobotDescriptionError(f"robot file lacks field {exc.args[0]!r}") from exc
