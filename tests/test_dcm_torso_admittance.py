"""The DCM stabilizer's torso admittance and the support polygon's clamp: where the DCM feedback asks
for a ZMP beyond the soles' reach, the torso must not move the way the DCM diverges to pull the
measured ZMP back to the clamped command (the step-down's lateral pushes fell so)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from h5gym.controllers import DcmStabilizer
from h5gym.controllers.torso_compliance import ZmpTracker
from h5gym.dynamics.stabilizer import nearest_on_segment


def test_nearest_on_segment_is_the_projection_clipped_to_the_ends() -> None:
    a, b = (0.0, 0.0), (2.0, 0.0)
    assert nearest_on_segment((0.5, 3.0), a, b) == pytest.approx([0.5, 0.0], abs=1e-15)
    assert nearest_on_segment((-1.0, 1.0), a, b) == [0.0, 0.0]
    assert nearest_on_segment((5.0, -1.0), a, b) == [2.0, 0.0]
    assert nearest_on_segment((1.0, 1.0), a, a) == [0.0, 0.0]
    # Off the axes: the foot of the perpendicular, which is as far from the ends as Pythagoras says.
    q = nearest_on_segment((1.0, 2.0), (0.0, 0.0), (3.0, 1.0))
    assert q == pytest.approx([1.5, 0.5], abs=1e-15)


def _single_support_beyond_the_edge(
    info: dict[str, Any], depth_m: float
) -> tuple[dict[str, Any], np.ndarray, np.ndarray, int]:
    """One sole b loaded by the plan, the DCM 0.3 m beyond its outer edge (away from sole a), the
    measured ZMP ``depth_m`` inside that edge. Returns the step's info, the outward unit vector
    (world x, y), the sole's centre (x, y) and its index."""
    soles = [i for i, limb in enumerate(info["contact_limbs"]) if limb in ("left_leg", "right_leg")]
    a, b = soles
    step = dict(info)
    step["contact_active_desired"] = np.arange(len(info["contact_names"])) == b
    centres = np.asarray(info["contact_position_desired"], dtype=float)
    rotation = np.asarray(info["contact_rotation_desired"][b], dtype=float)
    half_width = 0.5 * float(info["contact_size_m"][b][1])
    lateral = rotation[:2, 1] / np.linalg.norm(rotation[:2, 1])
    outward = lateral if lateral @ (centres[b, :2] - centres[a, :2]) > 0.0 else -lateral
    centre = centres[b, :2]
    height = float(info["cog_height_m"])
    omega = np.sqrt(9.81 / height)
    step["cog_desired"] = np.array([*centre, height])
    step["cog_velocity_desired"] = np.zeros(3)
    step["zmp_desired"] = np.array([*centre, centres[b, 2]])
    step["cog"] = np.array([*centre, height])
    step["cog_velocity"] = np.array([*(omega * (half_width + 0.3) * outward), 0.0])
    step["zmp_measured"] = np.array([*(centre + (half_width - depth_m) * outward), centres[b, 2]])
    force = np.zeros(len(info["contact_names"]))
    force[b] = 300.0
    step["normal_force"] = force
    step["contact_cop"] = np.zeros((len(force), 3))
    step["contact_cop"][b] = step["zmp_measured"]
    return step, outward, centre, b


def test_the_torso_does_not_pull_the_zmp_back_from_the_edge_towards_the_clamp(
    walk_info: tuple[dict[str, Any], float],
) -> None:
    """Measured ZMP at the sole's edge, between the clamped command (5 mm inside) and the DCM
    feedback's ZMP (far outside): the admittance has nothing to track, the torso stays. The clamped
    command alone would move it outwards, the way the DCM diverges."""
    info, dt = walk_info
    step, outward, _, _ = _single_support_beyond_the_edge(info, depth_m=0.0)
    controller = DcmStabilizer(hip_gain=0.0)  # the admittance alone (the hip tilt moves the torso too)
    controller.reset(step, dt)
    command = controller.command(step)
    margin = controller.params.zmp_margin_m
    # The clamp is active: the command lies inside the edge by the margin, the feedback outside.
    edge = float(step["zmp_measured"][:2] @ outward)
    assert float(command.entries["zmp_command"] @ outward) == pytest.approx(edge - margin, abs=1e-9)
    assert np.abs(command.torso_offset_m).max() <= 1e-15
    assert float(command.entries["zmp_feedback"] @ outward) > edge + 0.1
    # What tracking the clamped command does: the offset's first step is outward.
    g = controller.params
    tracker = ZmpTracker(g.k_zmp, g.zmp_filter_s, g.leak_rad_s, g.leak_damping, g.max_offset_m)
    tracker.reset(step, dt)
    tracker.filter(step)
    wrong = np.array(tracker.track(list(command.entries["zmp_command"]), step))
    assert float(wrong @ outward) > 0.0


def test_the_torso_still_pushes_a_zmp_inside_the_clamp_outwards(
    walk_info: tuple[dict[str, Any], float],
) -> None:
    """Measured ZMP 20 mm inside the edge (inside the clamped command): the torso tracks the
    clamped command exactly as the tracker alone does, and moves inwards (against the DCM's
    divergence, which moves the ZMP outwards)."""
    info, dt = walk_info
    step, outward, _, _ = _single_support_beyond_the_edge(info, depth_m=0.02)
    controller = DcmStabilizer(hip_gain=0.0)  # the admittance alone (the hip tilt moves the torso too)
    controller.reset(step, dt)
    command = controller.command(step)
    g = controller.params
    tracker = ZmpTracker(g.k_zmp, g.zmp_filter_s, g.leak_rad_s, g.leak_damping, g.max_offset_m)
    tracker.reset(step, dt)
    for _ in range(2):  # the controller's reset commands the first step, then this one
        tracker.filter(step)
        expected = np.array(tracker.track(list(command.entries["zmp_command"]), step))
    np.testing.assert_allclose(command.torso_offset_m, expected, rtol=0, atol=1e-15)
    assert float(expected @ outward) < 0.0
