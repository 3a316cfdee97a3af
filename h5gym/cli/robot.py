"""``h5gym robot``: facts about a robot model (URDF path, mass, DOF, height)."""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np
import pinocchio as pin

from h5gym.cli._help import examples
from h5gym.dynamics.kinematics import frame_poses
from h5gym.dynamics.robot import Robot
from h5gym.robots import load_robot, urdf_path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "robot",
        help="print facts about a robot model",
        description="Print the robot model's URDF path, mass, degrees of freedom, height, limbs and "
        "contact patches.",
        epilog=examples("h5gym robot", "h5gym robot --json"),
    )
    p.add_argument("--robot", default="h5", help="built-in robot name or robot file (default h5)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def robot_facts(name: str) -> dict[str, object]:
    """URDF path, total mass (kg), DOF, height sole to head top with every joint at zero (m)."""
    robot = load_robot(name)
    model = robot.model
    q0 = robot.neutral()
    soles = [c for c in robot.contacts if robot.contacts[c].limb.endswith("leg")]
    sole_z, _ = frame_poses(robot, q0[None], soles)
    top = _highest_point(robot, q0)
    leg_mass = sum(
        model.inertias[model.getJointId(j)].mass
        for limb in robot.limbs.values()
        if limb.name.endswith("leg")
        for j in limb.joints
    )
    return {
        "name": robot.name,
        "urdf": str(urdf_path(name)),
        "mass_kg": round(robot.mass, 6),
        "dof": model.nv - 6,
        "height_m": round(float(top - sole_z[0, :, 2].min()), 6),
        "leg_mass_fraction": round(float(leg_mass / robot.mass), 4),
        "limbs": {n: list(limb.joints) for n, limb in robot.limbs.items()},
        "contacts": {n: c.size.tolist() for n, c in robot.contacts.items()},
    }


def _highest_point(robot: Robot, q: np.ndarray) -> float:
    """Top of the collision geometry with configuration q, m (world z)."""
    geom = pin.buildGeomFromUrdfString(robot.model, robot.urdf, pin.GeometryType.COLLISION)
    data = robot.model.createData()
    gdata = geom.createData()
    pin.updateGeometryPlacements(robot.model, data, geom, gdata, q)
    top = -np.inf
    for obj, placement in zip(geom.geometryObjects, gdata.oMg, strict=True):
        shape = obj.geometry
        half = _half_extents(shape)
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
        z = placement.translation[2] + corners @ placement.rotation[2]
        top = max(top, float(z.max()))
    return top


def _half_extents(shape: Any) -> np.ndarray:
    """Half extents (x, y, z) of a box or z-cylinder collision shape (hpp-fcl), m."""
    if hasattr(shape, "halfSide"):
        return np.asarray(shape.halfSide)
    return np.array([shape.radius, shape.radius, shape.halfLength])


def run(args: argparse.Namespace) -> int:
    facts = robot_facts(args.robot)
    if args.json:
        print(json.dumps(facts))
    else:
        for key, value in facts.items():
            print(f"{key}: {value}")
    return 0
