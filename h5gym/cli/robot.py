"""``h5gym robot``: facts about a robot model (URDF path, mass, DOF, height, limbs and their IK)."""

from __future__ import annotations

import argparse
import json

from h5gym.cli._help import examples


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
    """URDF path, total mass (kg), DOF, height sole to head top with every joint at zero (m), from
    the collision geometry or else the visual one; limbs with their role and IK method."""
    from h5gym.dynamics.kinematics import frame_poses
    from h5gym.robots import load_robot, urdf_path
    from h5gym.robots.geometry import geometry_model, highest_point

    robot = load_robot(name)
    model = robot.model
    q0 = robot.neutral()
    legs = [limb for limb in robot.limbs.values() if limb.role in ("left_leg", "right_leg")]
    soles = [c for c in robot.contacts if robot.limb_of(c) in legs]
    sole_z, _ = frame_poses(robot, q0[None], soles)
    _, geometry = geometry_model(robot)
    leg_mass = sum(model.inertias[model.getJointId(j)].mass for limb in legs for j in limb.joints)
    return {
        "name": robot.name,
        "urdf": str(urdf_path(name)),
        "mass_kg": round(robot.mass, 6),
        "dof": model.nv - 6,
        "height_m": round(float(highest_point(robot, q0) - sole_z[0, :, 2].min()), 6),
        "height_from": geometry,
        "leg_mass_fraction": round(float(leg_mass / robot.mass), 4),
        "servo_hz": robot.servo_hz,
        "limbs": {n: list(limb.joints) for n, limb in robot.limbs.items()},
        "roles": robot.roles,
        "ik": {n: {"method": limb.ik, "why": limb.ik_reason} for n, limb in robot.limbs.items()},
        "contacts": {n: c.size.tolist() for n, c in robot.contacts.items()},
    }


def run(args: argparse.Namespace) -> int:
    facts = robot_facts(args.robot)
    if args.json:
        print(json.dumps(facts))
    else:
        for key, value in facts.items():
            print(f"{key}: {value}")
    return 0
