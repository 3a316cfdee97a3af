"""Support polygons, the virtual sole and the enhanced ZMP equilibrium check (paper section 3.4).

The equilibrium check is compared with a linear programme that searches contact forces at the patch
corners, inside linearised friction cones, balancing the gravito-inertial wrench: the ground truth
of "some contact forces can carry this motion".
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import linprog
from scipy.spatial.transform import Rotation

from h5gym.dynamics.kinematics import limb_ik, rotation_to_quaternion
from h5gym.dynamics.robot import Robot
from h5gym.dynamics.support import (
    candidate_planes,
    contact_corners,
    equilibrium_check,
    floor_margin,
    polygon_margin,
    support_polygon,
    zmp_margin_on_floor,
)
from h5gym.dynamics.zmp import GRAVITY
from h5gym.errors import InfeasibleMotionError

UP = np.array([0.0, 0.0, 1.0])
#: Friction coefficient of the linear programme (generous), and sides of its friction pyramids.
MU = 1.0
CONE_SIDES = 8
#: Around the polygon edge the check and the LP may disagree by rounding, m.
EDGE_BAND_M = 1e-3


def _rectangle(centre: list[float], size: tuple[float, float], yaw: float = 0.0) -> np.ndarray:
    hx, hy = 0.5 * np.asarray(size)
    local = np.array([[hx, hy, 0.0], [-hx, hy, 0.0], [-hx, -hy, 0.0], [hx, -hy, 0.0]])
    return np.asarray(centre) + Rotation.from_euler("z", yaw).apply(local)


def _same_cycle(got: np.ndarray, expect: np.ndarray) -> None:
    """``got`` lists the vertices of ``expect`` in the same counter-clockwise cycle."""
    assert len(got) == len(expect)
    start = int(np.argmin(np.linalg.norm(got - expect[0], axis=1)))
    np.testing.assert_allclose(np.roll(got, -start, axis=0), expect, atol=1e-12)


def test_virtual_sole_is_the_hull_of_both_soles() -> None:
    left = _rectangle([0.0, 0.09, 0.0], (0.22, 0.13))
    right = _rectangle([0.1, -0.09, 0.0], (0.22, 0.13))
    expect = np.array(
        [[-0.11, 0.155], [-0.11, 0.025], [-0.01, -0.155], [0.21, -0.155], [0.21, -0.025], [0.11, 0.155]]
    )
    polygon = support_polygon(np.concatenate([left, right]), np.zeros(3), UP)
    _same_cycle(polygon.vertices_2d, expect)
    np.testing.assert_allclose(polygon.vertices[:, 2], 0.0)
    both = [p for p in candidate_planes({"l_sole": left, "r_sole": right}) if len(p.contacts) == 2]
    assert len(both) == 1 and both[0].coplanar
    np.testing.assert_allclose(both[0].normal, UP, atol=1e-12)
    _same_cycle(both[0].polygon.vertices[:, :2], expect)
    x, y = expect.T
    assert polygon.area == pytest.approx(0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def test_virtual_sole_of_h5_standing(h5: Robot) -> None:
    q = h5.neutral()
    q[2] = h5.standing_torso_height
    for joint, angle in h5.standing_joints.items():
        q[h5.q_index(joint)] = angle
    corners = contact_corners(h5, q, {"l_sole": True, "r_sole": True, "l_palm": False})
    assert set(corners) == {"l_sole", "r_sole"} and corners["l_sole"].shape == (4, 3)
    # (the robot file rounds the standing torso height to 1e-9 m)
    np.testing.assert_allclose(np.concatenate(list(corners.values()))[:, 2], 0.0, atol=1e-8)
    polygon = next(p for p in candidate_planes(corners) if len(p.contacts) == 2).polygon
    # Soles 0.22 x 0.13 m, centres 0.02 m ahead of the ankles, under the hips at y = ±0.09 m.
    expect = np.array([[0.13, 0.155], [-0.09, 0.155], [-0.09, -0.155], [0.13, -0.155]])
    _same_cycle(polygon.vertices[:, :2], expect)


def test_margin_of_a_square() -> None:
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.3, 0.6]])
    points = np.array([[0.5, 0.5], [0.2, 0.7], [0.9, 0.05], [1.5, 0.5], [2.0, 2.0], [-0.3, 0.4], [1.0, 0.5]])
    expect = np.array([0.5, 0.2, 0.05, -0.5, -np.sqrt(2.0), -0.3, 0.0])
    flat = support_polygon(np.column_stack([square, np.zeros(5)]), np.zeros(3), UP)
    assert len(flat.vertices_2d) == 4
    np.testing.assert_allclose(
        polygon_margin(flat, np.column_stack([points, np.full(7, 0.4)])), expect, atol=1e-12
    )
    # The same square on a slanted plane, points given in the world.
    tilt = Rotation.from_euler("xy", [0.4, -0.3])
    origin = np.array([0.2, -0.1, 0.5])
    slanted = support_polygon(
        origin + tilt.apply(np.column_stack([square, np.zeros(5)])), origin, tilt.apply(UP)
    )
    world = origin + tilt.apply(np.column_stack([points, np.zeros(7)]))
    np.testing.assert_allclose(polygon_margin(slanted, world), expect, atol=1e-12)
    assert float(polygon_margin(slanted, world[0])) == pytest.approx(0.5)


def test_degenerate_supports() -> None:
    segment = support_polygon(np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [1.0, 0.0, 0.0]]), np.zeros(3), UP)
    assert len(segment.vertices_2d) == 2 and segment.area == 0.0
    np.testing.assert_allclose(
        polygon_margin(segment, np.array([[0.5, 0.0, 0.0], [0.5, 0.2, 0.0], [1.3, -0.4, 0.0]])),
        [0.0, -0.2, -0.5],
        atol=1e-12,
    )
    point = support_polygon(np.tile([0.3, 0.4, 0.0], (4, 1)), np.zeros(3), UP)
    assert len(point.vertices_2d) == 1
    assert float(polygon_margin(point, np.zeros(3))) == pytest.approx(-0.5)
    zmp = np.array([[0.5, 0.0], [0.5, 0.1], [2.0, 0.0], [0.0, 0.0]])
    line = np.tile(np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [1.0, 0.0, 0.0]]), (4, 1, 1))
    np.testing.assert_allclose(zmp_margin_on_floor(zmp, line), [0.0, -0.1, -1.0, 0.0], atol=1e-12)


def test_floor_fast_path_matches_the_hull() -> None:
    """zmp_margin_on_floor (vectorised, no hull) against support_polygon + polygon_margin per sample."""
    rng = np.random.default_rng(21)
    n = 400
    corners = np.empty((n, 2, 4, 3))
    for i in range(n):
        for k, side in enumerate((1.0, -1.0)):
            centre = [rng.uniform(-0.2, 0.2), side * rng.uniform(0.0, 0.2), 0.0]
            corners[i, k] = _rectangle(centre, (0.22, 0.13), rng.uniform(-0.6, 0.6))
    active = rng.random((n, 2)) < 0.8
    active[:10] = False
    zmp = rng.uniform(-0.25, 0.25, (n, 3))
    margin = zmp_margin_on_floor(zmp, corners, active)
    assert np.all(margin[:10] == -np.inf)
    for i in range(10, n):
        if not active[i].any():
            continue
        polygon = support_polygon(corners[i][active[i]].reshape(-1, 3), np.zeros(3), UP)
        assert margin[i] == pytest.approx(float(polygon_margin(polygon, zmp[i])), abs=1e-12)
    assert (margin > 0).sum() > 50 and (margin[10:] < 0).sum() > 50


def test_single_sample_margin_matches_the_hull() -> None:
    """floor_margin (monotone chain in floats, the control loop's) against support_polygon +
    polygon_margin (Qhull), on one to three soles, including soles squeezed to segments."""
    rng = np.random.default_rng(5)
    inside = outside = 0
    for trial in range(600):
        soles = [
            _rectangle(
                [rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), 0.0],
                (0.22, 0.13 if trial % 5 else 0.0),
                rng.uniform(-0.6, 0.6),
            )
            for _ in range(int(rng.integers(1, 4)))
        ]
        points = np.concatenate(soles)
        zmp = rng.uniform(-0.3, 0.3, 3)
        expect = float(polygon_margin(support_polygon(points, np.zeros(3), UP), zmp))
        assert floor_margin(zmp, points) == pytest.approx(expect, abs=1e-12)
        inside, outside = inside + (expect > 0), outside + (expect < 0)
    assert inside > 100 and outside > 100
    assert floor_margin(np.zeros(3), []) == -np.inf


def _lp_feasible(
    force: np.ndarray,
    moment_o: np.ndarray,
    corners: dict[str, np.ndarray],
    normals: dict[str, np.ndarray],
    mu: float = MU,
) -> bool:
    """Contact forces at the corners, in 8-sided friction pyramids (μ = ``mu``), balancing the wrench."""
    ref = np.concatenate(list(corners.values())).mean(axis=0)  # moments about here: well scaled
    columns = []
    for name, points in corners.items():
        n = normals[name]
        t1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(n, t1)
        for phi in 2.0 * np.pi * np.arange(CONE_SIDES) / CONE_SIDES:
            g = n + mu * (np.cos(phi) * t1 + np.sin(phi) * t2)
            columns += [np.concatenate([g, np.cross(p - ref, g)]) for p in points]
    a_eq = np.array(columns).T
    b_eq = np.concatenate([force, moment_o - np.cross(ref, force)]) / np.linalg.norm(force)
    result = linprog(np.zeros(a_eq.shape[1]), A_eq=a_eq, b_eq=b_eq, bounds=(0.0, None), method="highs")
    assert result.status in (0, 2), result.message
    return bool(result.status == 0)


def _wrench(mass: float, cog: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Gravito-inertial wrench (f, M_O) of a COG accelerating randomly, with a small spin rate."""
    acc = rng.uniform(-1.0, 1.0, 3) * [2.0, 2.0, 1.0]
    force = mass * (acc + GRAVITY * UP)
    return force, np.cross(cog, force) + rng.uniform(-1.0, 1.0, 3)


def test_coplanar_contacts_agree_with_the_lp_both_ways(h5: Robot) -> None:
    """Hands and feet on one plane (the floor or a slope up to 25°): check ⇔ LP, off the edge band."""
    rng = np.random.default_rng(22)
    sizes = {name: tuple(c.size) for name, c in h5.contacts.items()}
    counts = {"equilibrated": 0, "not": 0, "band": 0}
    for _ in range(150):
        tilt = Rotation.from_rotvec(np.r_[rng.normal(size=2), 0.0] * rng.uniform(0.0, 0.3))
        origin = np.array([0.0, 0.0, rng.uniform(0.0, 0.3)])
        names = [n for n in sizes if rng.random() < 0.7] or ["l_sole"]
        poses = {}
        for name in names:
            local = Rotation.from_euler("z", rng.uniform(-0.5, 0.5))
            where = np.r_[rng.uniform(-0.35, 0.35, 2), 0.0]
            poses[name] = (origin + tilt.apply(where), (tilt * local).as_matrix())
        corners = {n: c for n, c in zip(names, _corners_of(sizes, poses), strict=True)}
        cog = origin + tilt.apply(np.r_[rng.uniform(-0.3, 0.3, 2), rng.uniform(0.4, 0.8)])
        force, moment = _wrench(h5.mass, cog, rng)
        result = equilibrium_check(force, moment, corners)
        assert result.plane is not None and result.plane.coplanar
        normal = tilt.apply(UP)
        feasible = _lp_feasible(force, moment, corners, dict.fromkeys(corners, normal))
        if abs(result.margin) < EDGE_BAND_M:
            counts["band"] += 1
            continue
        assert result.equilibrated == feasible, f"margin {result.margin:.4f} m, LP feasible {feasible}"
        counts["equilibrated" if feasible else "not"] += 1
    assert counts["equilibrated"] > 30 and counts["not"] > 30, counts


def _corners_of(sizes: dict[str, tuple[float, float]], poses: dict[str, tuple[np.ndarray, np.ndarray]]):
    for name, (pos, rot) in poses.items():
        hx, hy = 0.5 * np.asarray(sizes[name])
        local = np.array([[hx, hy, 0.0], [-hx, hy, 0.0], [-hx, -hy, 0.0], [hx, -hy, 0.0]])
        yield pos + local @ rot.T


def _hands_and_feet_posture(robot: Robot, rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """An IK posture: torso bent forward, soles flat on the floor, palms flat on a seat; seat height."""
    while True:
        torso_rot = Rotation.from_euler("y", rng.uniform(0.2, 0.9)).as_matrix()[None]
        torso_pos = np.array([[0.0, 0.0, rng.uniform(0.55, 0.75)]])
        q = robot.neutral()
        q[:3], q[3:7] = torso_pos[0], rotation_to_quaternion(torso_rot)[0]
        seat = rng.uniform(0.3, 0.7)
        try:
            for side, sign in (("left", 1.0), ("right", -1.0)):
                leg, arm = robot.limbs[f"{side}_leg"], robot.limbs[f"{side}_arm"]
                yaw = Rotation.from_euler("z", rng.uniform(-0.3, 0.3)).as_matrix()[None]
                sole = np.array([[rng.uniform(-0.1, 0.1), sign * rng.uniform(0.06, 0.16), 0.0]])
                q[leg.q_index] = limb_ik(leg, torso_pos, torso_rot, sole, yaw)[0]
                shoulder = torso_pos[0] + torso_rot[0] @ arm.root_offset
                palm = np.array(
                    [
                        [
                            shoulder[0] + rng.uniform(0.0, 0.4),
                            shoulder[1] + sign * rng.uniform(-0.05, 0.1),
                            seat,
                        ]
                    ]
                )
                q[arm.q_index] = limb_ik(arm, torso_pos, torso_rot, palm, yaw)[0]
        except InfeasibleMotionError:
            continue
        return q, seat


def test_hands_and_feet_check_is_sound(h5: Robot) -> None:
    """Soles on the floor, palms on a seat (non-coplanar): equilibrated ⇒ the LP finds forces.

    The paper's criterion is sufficient, not necessary: with contacts at two heights, opposed
    friction forces at the feet and the hands add a couple the plane test does not use. Measured
    with this seed (150 IK postures of H5, random active subsets, COG accelerations up to 2 m/s²):
    the check never claims a wrench the LP cannot carry; it misses 13 of the 142 LP-feasible
    wrenches (9 %; 5-9 % over other seeds), and 59 of its 129 "equilibrated" verdicts rest on a
    slanted plane through feet and hands alone (no coplanar subset holds the ZMP).
    """
    rng = np.random.default_rng(23)
    model = h5.model
    data = model.createData()
    feasible_total = missed = equilibrated = slanted_only = 0
    for _ in range(150):
        q, seat = _hands_and_feet_posture(h5, rng)
        names = [n for n in h5.contacts if rng.random() < 0.8] or ["l_sole"]
        corners = contact_corners(h5, q, names)
        for name, points in corners.items():
            assert np.allclose(points[:, 2], 0.0 if "sole" in name else seat, atol=1e-9)
        cog = pin.centerOfMass(model, data, q)
        force, moment = _wrench(h5.mass, cog, rng)
        result = equilibrium_check(force, moment, corners)
        feasible = _lp_feasible(force, moment, corners, dict.fromkeys(corners, UP))
        assert feasible or not result.equilibrated, (
            f"check says equilibrated on {result.plane.contacts if result.plane else None} "
            f"(margin {result.margin:.4f} m) but no contact forces exist"
        )
        feasible_total += feasible
        equilibrated += result.equilibrated
        missed += feasible and not result.equilibrated
        coplanar = [m for p, m in zip(result.planes, result.margins, strict=True) if p.coplanar]
        slanted_only += result.equilibrated and max(coplanar) <= 0.0
    assert equilibrated > 50 and feasible_total > equilibrated and slanted_only > 20
    assert missed < 0.3 * feasible_total, (
        f"conservative on {missed} of {feasible_total} LP-feasible wrenches "
        f"({100.0 * missed / feasible_total:.0f} %)"
    )


def test_slanted_plane_through_feet_and_hand_is_used() -> None:
    """COG beyond the feet, over the hand: only the plane through soles and palm holds it."""
    corners = {
        "l_sole": _rectangle([0.0, 0.1, 0.0], (0.22, 0.13)),
        "r_sole": _rectangle([0.0, -0.1, 0.0], (0.22, 0.13)),
        "l_palm": _rectangle([0.6, 0.0, 0.45], (0.08, 0.06)),
    }
    mass, cog = 33.0, np.array([0.3, 0.0, 0.8])
    force = mass * GRAVITY * UP
    result = equilibrium_check(force, np.cross(cog, force), corners)
    assert result.equilibrated and result.plane is not None
    assert set(result.plane.contacts) == set(corners) and not result.plane.coplanar
    centres = np.stack([c.mean(axis=0) for c in corners.values()])
    assert np.abs((centres - result.plane.origin) @ result.plane.normal).max() < 1e-12
    assert result.zmp is not None
    np.testing.assert_allclose(result.zmp[:2], cog[:2], atol=1e-12)  # static: below the COG
    assert _lp_feasible(force, np.cross(cog, force), corners, dict.fromkeys(corners, UP))
    # Off the plane, each corner is moved along the force: its vertex stays on its line of action.
    tilted = force + np.array([60.0, -40.0, 0.0])
    for vertex in result.plane.polygon_along(tilted).vertices:
        offsets = np.cross(result.plane.corners - vertex, tilted)
        assert np.linalg.norm(offsets, axis=1).min() < 1e-9
    margins = dict(zip((p.contacts for p in result.planes), result.margins, strict=True))
    assert margins[("l_sole", "r_sole")] < 0.0
    # Pulled back over the heels the COG falls outside every plane.
    cog_back = np.array([-0.3, 0.0, 0.8])
    assert not equilibrium_check(force, np.cross(cog_back, force), corners).equilibrated


def test_no_support_when_contacts_pull() -> None:
    corners = {"l_sole": _rectangle([0.0, 0.1, 0.0], (0.22, 0.13))}
    force = np.array([0.0, 0.0, -50.0])  # free fall faster than g: the floor would have to pull
    result = equilibrium_check(force, np.zeros(3), corners)
    assert not result.equilibrated and result.plane is None and result.margin == -np.inf
