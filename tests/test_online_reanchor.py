"""The online controller's ``reanchor``: after a caught push, the reference COG path restarts where
the robot is and returns onto the plan by the linear recovery; the torso leaves that return to the
base."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from h5gym.controllers import OnlineReequilibration, make_controller
from h5gym.envs import make_env
from h5gym.envs.plan import MotionPlan
from h5gym.equilibrium.horizon import reequilibrate_horizon
from h5gym.errors import H5GymError
from h5gym.wrappers import ControlledEnv

#: online_fast_capture's gains (h5gym.eval.setups) with the re-anchoring.
GAINS = {
    "step_adjustment": 1.0,
    "state_weight": 0.0,
    "contact_timing": 1.0,
    "foot_blend_s": 0.1,
    "rate_hz": 20.0,
    "reanchor": 1.0,
}


def _walk_at(until_s: float) -> tuple[OnlineReequilibration, dict, MotionPlan]:
    """The online controller (:data:`GAINS`) on the walk at ``until_s`` (s), seed 0, zero action;
    its last ``info`` and its plan."""
    env = make_env("walk", controller="online", controller_gains=GAINS)
    assert isinstance(env, ControlledEnv)
    zero = np.zeros(env.action_space.shape)
    env.reset(seed=0)
    while True:
        info = env.step(zero)[4]
        if info["time_s"] >= until_s:
            break
    controller = env.controller
    assert isinstance(controller, OnlineReequilibration) and controller._plan is not None
    return controller, info, controller._plan


def _off_plan(info: dict, plan: MotionPlan, offset: np.ndarray, velocity: np.ndarray) -> dict:
    """``info`` with the measured COG ``offset`` (world x, y, m) from the plan's at its time and its
    velocity ``velocity`` (m/s) from the plan's: the body off the plan after a push."""
    i = round(info["time_s"] / plan.traj.dt)
    return {
        **info,
        "cog": np.r_[plan.cog[i, :2] + offset, info["cog"][2]],
        "cog_velocity": np.r_[plan.cog_velocity[i, :2] + velocity, info["cog_velocity"][2]],
    }


@pytest.mark.slow
def test_reanchor_starts_the_reference_at_the_measured_state_and_leaves_the_return_to_the_base() -> None:
    """Re-anchored at a measured state off the plan (towards the stance sole: the walk's legs are
    near their reach), the reference COG offset starts at the measured deviation (position e₀ and
    step r₁ − r₀ = ė₀ Δt), not at zero, and ends on the plan; the next replan's horizon starts
    there, its COG offset as the horizon core computes it (independently, here) from that start;
    its torso path is the running one plus the horizon's torso increments less k_cog (r − r₀), the
    recovery's own return."""
    controller, info, plan = _walk_at(4.5)
    dt = plan.traj.dt
    e0, v0 = np.array([-0.004, 0.015]), np.array([-0.01, 0.03])
    pushed = _off_plan(info, plan, e0, v0)
    i0 = round(info["time_s"] / dt)
    anchored = copy.copy(controller)
    anchored.reanchor(pushed)
    r = anchored._foot_cog
    assert np.allclose(r[i0], e0, atol=1e-12)  # the sign and size of the measured deviation
    assert np.allclose((r[i0 + 1] - r[i0]) / dt, v0, atol=1e-9)
    assert np.abs(r[-2:]).max() < 1e-12  # back on the plan (no foothold moved) at its end
    assert np.abs(r[:i0]).max() == 0.0  # the past is not rewritten
    running = anchored._sample(info["time_s"])[0]
    anchored._replan(pushed)
    path = anchored._path
    assert path is not None and path.start == i0
    i1 = i0 + anchored._samples
    expected = reequilibrate_horizon(
        plan.wbt.at(np.arange(i0, i1)),
        plan.k_cog[i0:i1],
        plan.cog_height[i0:i1],
        r[i0],
        anchored._foot_cog_rate[i0],
        anchored._zmp_change[i0:i1],
        plan.zmp_residual[i0:i1],
        tol_mm=anchored.params.tol_mm,
        max_iter=int(anchored.params.max_iter),
    )
    assert np.allclose(path.cog_offset, expected.cog_offset, atol=1e-12)
    assert np.allclose(path.cog_offset[0], e0, atol=1e-12)
    increments = expected.torso_pos[:, :2] - plan.torso[i0:i1, :2]
    increments = increments - increments[0]
    ret = plan.k_cog[i0:i1] * (expected.cog_offset - expected.cog_offset[0])
    assert np.allclose(path.torso_offset, running + increments - ret, atol=1e-12)
    assert np.abs(ret[-1]).max() > 0.005  # the return the torso leaves out is a real one
    # Without the re-anchoring the same replan starts on the plan (state_weight 0).
    plain = copy.copy(controller)
    plain._replan(pushed)
    assert plain._path is not None and np.abs(plain._path.cog_offset[0]).max() < 1e-12


@pytest.mark.slow
def test_reanchor_acts_from_the_touchdown_after_the_catch_on() -> None:
    """The measured touchdown of a step the step adjustment moved (the catch) re-anchors nothing;
    a touchdown after it re-anchors the reference at the measured state and replans at the next
    control step."""
    controller, info, plan = _walk_at(4.65)  # the right sole swinging (lift 4.2, land 5.0), past half
    j = next(k for k, s in enumerate(controller._steps) if s.lift_s < info["time_s"] < s.land_s)
    k = controller._names.index(plan.robot.limbs[controller._steps[j].limb].end_effector)
    e0, v0 = np.array([0.05, 0.0]), np.array([0.1, 0.0])
    landed = _off_plan(info, plan, e0, v0)
    force = np.array(info["normal_force"], dtype=float)
    force[k] = 100.0  # the swing sole carries: a measured touchdown
    landed["normal_force"] = force
    i0 = round(info["time_s"] / plan.traj.dt)
    for caught in (False, True):
        c = copy.copy(controller)
        c._contact = copy.deepcopy(controller._contact)
        c._own_moves = {j: np.array([0.02, 0.0])}
        c._caught = caught
        c._measured_references(landed)
        assert c._caught  # a moved step landed: the catch
        assert c._anchored is caught and c._replan_now is caught
        if caught:
            assert np.allclose(c._foot_cog[i0], e0, atol=1e-12)
        else:
            assert np.abs(c._foot_cog[i0]).max() < 1e-12


def test_reanchor_needs_the_measured_contact() -> None:
    with pytest.raises(H5GymError, match="reanchor needs contact_timing"):
        make_controller("online", reanchor=1.0)
