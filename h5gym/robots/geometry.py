"""A robot's geometry (Pinocchio + coal): collision shapes where the URDF has them, else visual ones.

Used for the robot's height and pictures, not by the core. Mesh files are read, so the URDF must be
the one :func:`h5gym.load_robot` prepared (absolute mesh paths).

Frames: world, z up; m.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from h5gym.dynamics.robot import Robot
from h5gym.errors import RobotDescriptionError


def geometry_model(robot: Robot) -> tuple[pin.GeometryModel, str]:
    """The robot's collision geometry, or its visual geometry if it has no collision shape; and which
    (``"collision"`` or ``"visual"``).

    Raises:
        RobotDescriptionError: the URDF has neither, or a mesh does not load (one line).
    """
    for kind, gtype in (("collision", pin.GeometryType.COLLISION), ("visual", pin.GeometryType.VISUAL)):
        try:
            geom = pin.buildGeomFromUrdfString(robot.model, robot.urdf, gtype)
        except Exception as exc:  # Pinocchio/coal raise bare errors on unreadable meshes
            where = robot.source or f"robot {robot.name!r}"
            raise RobotDescriptionError(
                f"{where}: {kind} geometry does not load: {' '.join(str(exc).split())}"
            ) from exc
        if geom.ngeoms > 0:
            return geom, kind
    raise RobotDescriptionError(f"{robot.source or robot.name}: the URDF has no collision or visual geometry")


def _points(shape: Any) -> np.ndarray:
    """Points (k, 3) in the shape's frame whose convex hull bounds the shape: a mesh's vertices, else
    the corners of its local bounding box (exact for boxes; spheres, cylinders and capsules reach
    their box's faces at the extreme points along each axis)."""
    if hasattr(shape, "num_vertices") and shape.num_vertices > 0:
        return np.asarray(shape.vertices(), dtype=float)
    shape.computeLocalAABB()
    low, high = np.asarray(shape.aabb_local.min_), np.asarray(shape.aabb_local.max_)
    return np.array(
        [[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1]) for z in (low[2], high[2])]
    )


def world_points(robot: Robot, q: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """Per geometry object its name and bounding points (k, 3), world, m, at configuration ``q``."""
    geom, _ = geometry_model(robot)
    data = robot.model.createData()
    gdata = geom.createData()
    pin.updateGeometryPlacements(robot.model, data, geom, gdata, q)
    out = []
    for obj, placement in zip(geom.geometryObjects, gdata.oMg, strict=True):
        pts = _points(obj.geometry)  # mesh vertices come scaled by the loader
        out.append((obj.name, pts @ np.asarray(placement.rotation).T + np.asarray(placement.translation)))
    return out


def highest_point(robot: Robot, q: np.ndarray) -> float:
    """Top of the robot's geometry at configuration ``q`` (world z), m.

    A rotated sphere, cylinder or capsule counts with its bounding box's corners, so the top can be
    a few mm high for those; boxes and meshes are exact.
    """
    return max(float(pts[:, 2].max()) for _, pts in world_points(robot, q))
