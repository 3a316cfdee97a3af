"""The DCM stabilizer's stance leg under force control (``leg_force_gain``): in single support the
stance sole's commanded height integrates the normal force above the robot's weight, leaks with
``height_leak_s`` (only leaks while the sole is unloaded), stays within [0, ``max_height_m``] and
never lengthens the leg; with the gain 0 nothing changes."""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import pytest

from h5gym.controllers.dcm import DcmStabilizer
from h5gym.dynamics.zmp import GRAVITY
from h5gym.envs import make_env
from h5gym.errors import H5GymError

K = 2e-4  # m/s per N


@pytest.fixture(scope="module")
def single_support() -> tuple[dict[str, Any], dict[str, Any], float]:
    """The walk's reset info, the info of its first control step with one sole loaded by the plan
    and the control period, s."""
    env = make_env("walk", controller="dcm")
    try:
        _, reset_info = env.reset(seed=0)
        action = np.zeros(env.action_space.shape)
        info = reset_info
        while int(np.sum(info["contact_active_desired"][[0, 2]])) != 1:
            _, _, _, _, info = env.step(action)
        return copy.deepcopy(reset_info), copy.deepcopy(info), 1.0 / env.unwrapped.control_hz
    finally:
        env.close()


def _heights(
    reset_info: dict[str, Any], info: dict[str, Any], dt: float, forces: list[float], **gains: float
) -> list[float]:
    """The stance sole's commanded height (m) after each of the given stance normal forces (N)."""
    controller = DcmStabilizer(hip_gain=0.0, **gains)
    controller.reset(copy.deepcopy(reset_info), dt)
    stance = "l_sole" if info["contact_active_desired"][0] else "r_sole"
    k = list(reset_info["contact_names"]).index(stance)
    out = []
    for force in forces:
        step = copy.deepcopy(info)
        step["normal_force"] = np.array(step["normal_force"], dtype=float)
        step["normal_force"][:] = 0.0
        step["normal_force"][k] = force
        command = controller.command(step)
        adjustment = command.feet.get(stance)
        out.append(0.0 if adjustment is None else adjustment.height_m)
    return out


def test_the_stance_leg_shortens_by_the_integrated_excess_force(single_support) -> None:
    reset_info, info, dt = single_support
    weight = float(reset_info["mass_kg"]) * GRAVITY
    # over the weight, unloaded (the sole off the floor), under it, over it again
    forces = [weight + 400.0] * 20 + [0.0] * 5 + [weight - 300.0] * 30 + [weight + 100.0] * 3
    base = _heights(reset_info, info, dt, forces)
    shortened = _heights(reset_info, info, dt, forces, leg_force_gain=K)
    leak = 1.0 - dt / 2.0  # height_leak_s
    z, expected = 0.0, []
    for force in forces:  # an independent integration: the leak, the loaded sole's force term, [0, 0.03]
        z = min(max(z * leak + (dt * K * (force - weight) if force > 15.0 else 0.0), 0.0), 0.03)
        expected.append(z)
    difference = np.array(shortened) - np.array(base)
    np.testing.assert_allclose(difference, expected, atol=1e-12)
    assert difference[19] == pytest.approx(20 * dt * K * 400.0, rel=0.03)  # up (less the leak): raised
    assert min(difference) == 0.0  # never below the plan: the leg is not lengthened
    assert difference[24] == pytest.approx(difference[19] * leak**5, rel=1e-12)  # unloaded: the leak only
    assert difference[-4] == 0.0 and difference[-1] > 0.0


def test_the_shortening_is_bounded_by_max_height_m(single_support) -> None:
    reset_info, info, dt = single_support
    weight = float(reset_info["mass_kg"]) * GRAVITY
    forces = [weight + 5000.0] * 40
    base = _heights(reset_info, info, dt, forces, max_height_m=0.01)
    shortened = _heights(reset_info, info, dt, forces, leg_force_gain=K, max_height_m=0.01)
    assert np.array(shortened)[-1] - np.array(base)[-1] == pytest.approx(0.01, abs=1e-12)


def test_gain_zero_is_the_stabilizer_without_it(single_support) -> None:
    reset_info, info, dt = single_support
    weight = float(reset_info["mass_kg"]) * GRAVITY
    forces = [weight + 400.0] * 5
    assert _heights(reset_info, info, dt, forces) == _heights(
        reset_info, info, dt, forces, leg_force_gain=0.0
    )


def test_leg_force_gain_needs_the_robot_mass(single_support) -> None:
    reset_info, _, dt = single_support
    info = copy.deepcopy(reset_info)
    del info["mass_kg"]
    with pytest.raises(H5GymError, match="leg_force_gain > 0 needs the reset's info to give mass_kg"):
        DcmStabilizer(hip_gain=0.0, leg_force_gain=K).reset(info, dt)
