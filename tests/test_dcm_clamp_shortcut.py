"""The DCM stabilizer skips the support polygon's clamp for a ZMP deep inside one loaded patch: the
depth it measures is the distance to the patch's projected edges, and wherever it skips, the clamp
would have returned the ZMP unchanged."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from h5gym.controllers.dcm import INSIDE_SLACK_M, depth_in_patch
from h5gym.dynamics.scalar import floor_margin
from h5gym.dynamics.stabilizer import clamp_to_polygon, patch_hull


def test_depth_in_an_upright_rectangle_is_the_distance_to_its_nearest_edge() -> None:
    centre, size = np.array([0.3, -0.1, 0.0]), np.array([0.22, 0.13])
    for x, y in [(0.3, -0.1), (0.35, -0.08), (0.41, -0.1), (0.2, -0.05), (0.5, 0.2)]:
        expected = min(0.11 - abs(x - 0.3), 0.065 - abs(y + 0.1))
        if expected >= 0.0:
            assert depth_in_patch((x, y), centre, np.eye(3), size) == pytest.approx(expected, abs=1e-15)
        else:  # outside: negative
            assert depth_in_patch((x, y), centre, np.eye(3), size) < 0.0


def test_depth_in_a_tilted_patch_is_its_projections_margin_and_the_clamp_keeps_such_a_point() -> None:
    rng = np.random.default_rng(7)
    margin, skipped = 0.005, 0
    for _ in range(300):
        rotation = Rotation.from_euler(
            "zyx", [rng.uniform(-np.pi, np.pi), *rng.uniform(-0.4, 0.4, 2)]
        ).as_matrix()
        centre = np.array([*rng.uniform(-0.5, 0.5, 2), rng.uniform(0.0, 0.2)])
        size = rng.uniform(0.05, 0.3, 2)
        point = tuple((centre[:2] + rng.uniform(-0.2, 0.2, 2)).tolist())
        depth = depth_in_patch(point, centre, rotation, size)
        hull = patch_hull(centre[None], rotation[None], size[None])
        # Inside, the depth is the support margin of the projected corners (an independent hull).
        if depth > 0.0:
            assert depth == pytest.approx(floor_margin(point, hull), abs=1e-12)
        else:
            assert floor_margin(point, hull) <= 1e-12
        # With a second patch the support is larger; the clamp still keeps a point that deep.
        other = patch_hull(
            np.vstack([centre, centre + np.array([0.0, 0.2, 0.0])]),
            np.stack([rotation] * 2),
            np.stack([size] * 2),
        )
        if depth >= margin + INSIDE_SLACK_M:
            skipped += 1
            assert clamp_to_polygon(point, hull, margin) == point
            assert clamp_to_polygon(point, other, margin) == point
    assert skipped > 20  # the property was exercised


def test_a_patch_tilted_beyond_sixty_degrees_is_never_deep() -> None:
    rotation = Rotation.from_euler("y", 1.1).as_matrix()  # 63°
    assert depth_in_patch((0.0, 0.0), np.zeros(3), rotation, np.array([0.2, 0.1])) == -np.inf
