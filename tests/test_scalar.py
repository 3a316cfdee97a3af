"""The float twins of h5gym.dynamics.scalar against their vectorised originals (the IK twin and the
floor margin are checked in test_kinematics.py and test_support.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from h5gym.dynamics.scalar import plane_zmp_sample, quaternion_product, wrap_angle
from h5gym.dynamics.zmp import plane_zmp


def test_quaternion_product_is_rotation_composition() -> None:
    """a ⊗ b is the rotation b, then a (SciPy: Ra * Rb), for random rotations."""
    rng = np.random.default_rng(0)
    for _ in range(200):
        a, b = Rotation.random(random_state=rng), Rotation.random(random_state=rng)
        got = Rotation.from_quat(quaternion_product(a.as_quat(), b.as_quat()))
        assert (got.inv() * (a * b)).magnitude() == pytest.approx(0.0, abs=1e-12)


def test_plane_zmp_sample_is_the_vectorised_plane_zmp() -> None:
    """Same ZMP as plane_zmp on random wrenches and slanted planes (moment moved from the origin
    to p0), and NaN below the pressing-force threshold."""
    rng = np.random.default_rng(1)
    force = rng.normal(size=(300, 3)) + np.array([0.0, 0.0, 300.0])
    moment_origin = rng.normal(size=(300, 3)) * 20.0
    point = rng.normal(size=(300, 3)) * 0.3
    normal = rng.normal(size=(300, 3)) * 0.2 + np.array([0.0, 0.0, 1.0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    moment_p0 = moment_origin - np.cross(point, force)
    expect = plane_zmp(force, moment_p0, point, normal)
    got = np.array(
        [
            plane_zmp_sample(f, m, p, n, 1.0)
            for f, m, p, n in zip(force, moment_origin, point, normal, strict=True)
        ]
    )
    np.testing.assert_allclose(got, expect, rtol=0, atol=1e-12)
    assert np.isnan(
        plane_zmp_sample(np.array([0.0, 0.0, 0.5]), np.zeros(3), np.zeros(3), np.array([0, 0, 1.0]), 1.0)
    ).all()


@pytest.mark.parametrize("angle", [-7.0, -math.pi, -0.1, 0.0, 3.0, math.pi, 10.0])
def test_wrap_angle_keeps_the_direction(angle: float) -> None:
    w = wrap_angle(angle)
    assert -math.pi <= w < math.pi
    assert math.cos(w) == pytest.approx(math.cos(angle)) and math.sin(w) == pytest.approx(math.sin(angle))
