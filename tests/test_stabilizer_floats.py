"""The DCM stabilizer's per-step path in floats (issue 13's cost): the support polygon, the split
between the soles and the plan's force split give the same bits from float rows as the numpy
formulas they replaced, and the hip strategy's skip at rest leaves what stepping would."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from h5gym.controllers.dcm import DcmGains, HipStrategy, depth_in_patch
from h5gym.dynamics.feedforward import SPLIT_EPS_M, contact_split
from h5gym.dynamics.scalar import convex_hull
from h5gym.dynamics.stabilizer import distribute_zmp, floats, patch_hull, split_zmp


def _patches(rng: np.random.Generator, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """k soles near each other, turned about z and slightly tilted: centres, rotations, sizes."""
    yaw_pitch_roll = rng.normal(scale=[1.0, 0.05, 0.05], size=(k, 3))
    rotations = Rotation.from_euler("zyx", yaw_pitch_roll).as_matrix()
    return rng.normal(scale=0.1, size=(k, 3)), rotations, rng.uniform(0.05, 0.25, size=(k, 2))


def _hull_numpy(centres: np.ndarray, rotations: np.ndarray, sizes: np.ndarray) -> list[tuple[float, float]]:
    """The polygon as the numpy formula gave it: each corner c + R[:2, :2] (u, v), numpy scalars."""
    corners = []
    for c, r, (sx, sy) in zip(centres, rotations, sizes, strict=True):
        for u, v in (
            (0.5 * sx, 0.5 * sy),
            (-0.5 * sx, 0.5 * sy),
            (-0.5 * sx, -0.5 * sy),
            (0.5 * sx, -0.5 * sy),
        ):
            corners.append((c[0] + r[0, 0] * u + r[0, 1] * v, c[1] + r[1, 0] * u + r[1, 1] * v))
    return convex_hull(corners)


def _local_numpy(point: np.ndarray, centre: np.ndarray, r: np.ndarray) -> np.ndarray:
    """A point in a sole's frame, the sums written out in numpy scalars (as the formula of before)."""
    dx, dy = point[0] - centre[0], point[1] - centre[1]
    return np.array([r[0, 0] * dx + r[1, 0] * dy, r[0, 1] * dx + r[1, 1] * dy])


def _distribute_numpy(
    zmp: tuple[float, float], centres: np.ndarray, rotations: np.ndarray, sizes: np.ndarray
) -> tuple[np.ndarray, np.ndarray, bool]:
    """distribute_zmp's single-sole clamp and closed form as numpy arrays (the formula of before),
    and whether the closed form's CoPs lie in their soles."""
    cops = np.array(centres, dtype=float)
    p = np.asarray(zmp, dtype=float)
    if len(centres) == 1:
        local = np.clip(_local_numpy(p, centres[0], rotations[0]), -0.5 * sizes[0], 0.5 * sizes[0])
        cops[0, :2] = centres[0][:2] + rotations[0][:2, :2] @ local
        return np.ones(1), cops, True
    ca, cb = centres[0][:2], centres[1][:2]
    axis = ca - cb
    alpha = min(max(float((p - cb) @ axis) / float(axis @ axis), 0.0), 1.0)
    d = p - (alpha * ca + (1.0 - alpha) * cb)
    cops[0, :2], cops[1, :2] = ca + d, cb + d
    inside = all(
        np.all(np.abs(_local_numpy(cops[i], centres[i], rotations[i])) <= 0.5 * sizes[i] + 1e-12)
        for i in range(2)
    )
    return np.array([alpha, 1.0 - alpha]), cops, inside


def test_floats_are_the_arrays_numbers() -> None:
    a = np.arange(6.0).reshape(2, 3) / 7.0
    assert floats(a) == a.tolist()
    assert floats(list(a)) == a.tolist()
    rows = [[0.1, 0.2], [0.3, 0.4]]
    assert floats(rows) is rows


@pytest.mark.parametrize("k", [1, 2])
def test_the_split_and_the_polygon_from_float_rows_are_the_numpy_formulas_bit_for_bit(k: int) -> None:
    """Arrays, float rows and lists of array rows give the same bits, which are those of the numpy
    formula (the clamp's and the closed form's products by BLAS, the rest elementwise); where the
    closed form's CoPs leave their soles the linear program answers, the same for every input."""
    rng = np.random.default_rng(11 + k)
    closed = 0
    for _ in range(800):
        centres, rotations, sizes = _patches(rng, k)
        zmp = tuple(rng.normal(scale=0.12, size=2).tolist())
        shares, cops = distribute_zmp(zmp, centres, rotations, sizes)
        floats_split = split_zmp(zmp, centres.tolist(), list(rotations), sizes.tolist(), rotations.tolist())
        assert floats_split == (shares.tolist(), cops.tolist())  # the rotations' float rows given
        for c, r, s in (
            (centres.tolist(), list(rotations), sizes.tolist()),
            (list(centres), rotations, list(sizes)),
        ):
            other = distribute_zmp(zmp, c, r, s)
            assert np.array_equal(other[0], shares) and np.array_equal(other[1], cops)
            assert patch_hull(c, r, s) == patch_hull(centres, rotations, sizes)
        assert patch_hull(centres, rotations, sizes) == _hull_numpy(centres, rotations, sizes)
        ref_shares, ref_cops, inside = _distribute_numpy(zmp, centres, rotations, sizes)
        if inside:
            closed += 1
            assert np.array_equal(shares, ref_shares) and np.array_equal(cops, ref_cops)
        depth = [depth_in_patch(zmp, c, r, s) for c, r, s in zip(centres, rotations, sizes, strict=True)]
        assert depth == [
            depth_in_patch(zmp, c, r, s)
            for c, r, s in zip(centres.tolist(), rotations.tolist(), sizes.tolist(), strict=True)
        ]
    assert closed > 150  # the closed form (and the clamp) were exercised


def test_the_plans_force_split_is_the_clip_and_norm_formula_bit_for_bit() -> None:
    """contact_split's nearest points and shares: np.clip and np.linalg.norm's values, the products
    by BLAS (``ndarray.dot``, the same as ``@``)."""
    rng = np.random.default_rng(5)
    for k in (1, 2, 3):
        for _ in range(500):
            centres, rotations, sizes = _patches(rng, k)
            zmp = np.array([*rng.normal(scale=0.12, size=2), rng.normal(scale=0.01)])
            points, share = contact_split(zmp, list(centres), list(rotations), list(sizes))
            ref_points = []
            for c, r, s in zip(centres, rotations, sizes, strict=True):
                local = r.T @ (zmp - c)
                local = np.array(
                    [
                        np.clip(local[0], -0.5 * s[0], 0.5 * s[0]),
                        np.clip(local[1], -0.5 * s[1], 0.5 * s[1]),
                        0.0,
                    ]
                )
                ref_points.append(c + r @ local)
            ref_share = 1.0 / (np.array([np.linalg.norm(p - zmp) for p in ref_points]) + SPLIT_EPS_M)
            ref_share /= ref_share.sum()
            assert all(np.array_equal(p, q) for p, q in zip(points, ref_points, strict=True))
            assert np.array_equal(share, ref_share)


def test_the_hip_strategy_at_rest_with_no_excess_stays_at_rest() -> None:
    """What the DCM's command skips at rest: stepping a resting tilt with no excess leaves tilt and
    rate zero, and the return's CMP shift is zero; an excess starts the swing (not at rest)."""
    hip = HipStrategy(DcmGains())
    hip.reset(60.0, (4.0, 3.0))
    assert hip.at_rest and hip.return_shift() == (0.0, 0.0)
    for _ in range(50):
        hip.step((0.0, 0.0), 0.005)
    assert hip.at_rest and hip.tilt == [0.0, 0.0] and hip.rate == [0.0, 0.0]
    hip.step((0.02, 0.0), 0.005)
    assert not hip.at_rest and hip.rate[0] > 0.0 and hip.return_shift() != (0.0, 0.0)
