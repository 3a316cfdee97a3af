"""The DCM stabilizer's hip strategy (issue 13): the torso tilt's IK, the law on a LIPM with a
flywheel, and a pushed walk in PyBullet."""

from __future__ import annotations

import math
from dataclasses import asdict
from typing import Any

import gymnasium as gym
import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from h5gym.controllers import make_controller
from h5gym.controllers.dcm import HIP_GAINS, DcmGains, DcmStabilizer
from h5gym.dynamics.kinematics import frame_poses, quaternion_to_rotation
from h5gym.dynamics.zmp import GRAVITY
from h5gym.envs.actuation import TorsoOffsetIK, UpperBody, tilt_rotation
from h5gym.envs.commands import FootAdjustment
from h5gym.envs.plan import load_plan
from h5gym.errors import H5GymError
from h5gym.eval.forced import com_held_tilt_inertia, push_limit, upper_body_inertia

#: A tilt with both axes (pitch, roll), rad.
TILT = (0.15, -0.1)


@pytest.mark.parametrize("k", [0, 700, 905])  # double support at rest, single support, mid-walk
def test_tilted_torso_keeps_the_end_effectors_and_has_the_commanded_rotation(k: int) -> None:
    """The correction with a torso tilt, applied to the plan's joints with the torso turned by
    R_y(pitch) R_x(roll) (scipy's intrinsic "YX") and moved by the offset: Pinocchio's forward
    kinematics puts every contact limb's end effector at its planned pose, to 1e-9."""
    plan = load_plan("walk")
    ik = TorsoOffsetIK(plan)
    offset = (0.01, -0.005)
    feet = {"right_leg": FootAdjustment(height_m=0.004)}
    change = ik.correction(float(plan.t[k]), offset, feet, torso_tilt_rad=TILT)
    turn = Rotation.from_euler("YX", TILT).as_matrix()
    assert np.allclose(tilt_rotation(*TILT), turn, atol=1e-15)
    rotation = turn @ quaternion_to_rotation(plan.traj.q[k : k + 1, 3:7])[0]
    q = np.concatenate(
        [
            plan.traj.q[k, :3] + [*offset, 0.0],
            Rotation.from_matrix(rotation).as_quat(),
            plan.joints[k] + change,
        ]
    )
    names = list(plan.robot.contacts)
    frames = [plan.robot.contacts[n].frame for n in ("l_sole", "r_sole")]
    data = plan.robot.model.createData()
    pin.forwardKinematics(plan.robot.model, data, q)
    assert np.allclose(data.oMi[1].rotation, rotation, atol=1e-9)  # the torso's commanded rotation
    position, orientation = frame_poses(plan.robot, q[None], frames)
    for j, name in enumerate(("l_sole", "r_sole")):
        i = names.index(name)
        lift = [0.0, 0.0, 0.004 if name == "r_sole" else 0.0]
        assert np.allclose(position[0, j], plan.contact_position[k, i] + lift, atol=1e-9)
        assert np.allclose(orientation[0, j], plan.contact_rotation[k, i], atol=1e-9)


def test_zero_tilt_is_exactly_the_old_correction() -> None:
    """A zero tilt (or none) gives the correction without a tilt, bit for bit; a tilt changes it."""
    plan = load_plan("walk")
    ik = TorsoOffsetIK(plan)
    for time_s in (1.2, 3.5025):  # a sample, and between two
        before = ik.correction(time_s, (0.01, 0.003))
        assert np.array_equal(ik.correction(time_s, (0.01, 0.003), torso_tilt_rad=(0.0, 0.0)), before)
        assert np.array_equal(ik.correction(time_s, (0.01, 0.003), None, torso_tilt_rad=None), before)
        assert np.abs(ik.correction(time_s, (0.01, 0.003), torso_tilt_rad=(0.05, 0.0)) - before).max() > 0.01
    assert not ik.correction(1.2, (0.0, 0.0), torso_tilt_rad=(0.0, 0.0)).any()


def _lipm_with_flywheel(info: dict[str, Any], dt: float, xi0_beyond_m: float, *, sign: float, **gains: float):
    """The sagittal LIPM with the upper body as a flywheel, driven by the DCM stabilizer from
    hand-made steps of the walk's reset ``info`` (the plan's standing posture).

    The ankles give the commanded ZMP p exactly (``zmp_command``); the tilt's acceleration θ̈
    (from the hip strategy's rate) is a torque I θ̈ moving the CMP by sign · I θ̈ / (m g) (sign
    +1: the physics; −1: the controller's sign flipped). The DCM starts ``xi0_beyond_m`` beyond
    what the ankles can give (the front edge of the soles less the ZMP margin), at rest.
    Returns the DCM's distance from the plan's and the tilts, over 3 s.
    """
    controller = make_controller("dcm", **gains)
    assert isinstance(controller, DcmStabilizer)
    base = dict(info)
    z_c = float(base["cog_height_m"])
    omega = math.sqrt(GRAVITY / z_c)
    active = np.flatnonzero(base["contact_active_desired"])
    front = max(
        float(base["contact_position_desired"][i, 0] + 0.5 * base["contact_size_m"][i, 0]) for i in active
    )
    x = front - controller.params.zmp_margin_m + xi0_beyond_m
    v = 0.0
    m, inertia = float(base["mass_kg"]), float(base["upper_body_inertia_kgm2"][0])
    cog = np.array(base["cog_desired"], dtype=float)
    p = float(base["zmp_desired"][0])
    dcm_error: list[float] = []
    tilts: list[float] = []
    applied = np.zeros(2)
    for k in range(int(3.0 / dt)):
        step = dict(base)
        step["cog"] = np.array([x, cog[1], cog[2]])
        step["cog_velocity"] = np.array([v, 0.0, 0.0])
        step["zmp_measured"] = np.array([p, base["zmp_desired"][1], base["zmp_desired"][2]])
        step["torso_tilt_rad"] = applied  # the environment applied the last command's tilt
        rate_before = controller.hip.rate[0]
        command = controller.reset(step, dt) if k == 0 else controller.command(step)
        p = float(command.entries["zmp_command"][0])
        applied = np.array(command.torso_tilt_rad)
        accel = (controller.hip.rate[0] - rate_before) / dt
        cmp = p + sign * inertia * accel / (m * GRAVITY)
        v += dt * omega**2 * (x - cmp)
        x += dt * v
        dcm_error.append(abs(x + v / omega - float(cog[0])))
        tilts.append(float(command.torso_tilt_rad[0]))
    return np.array(dcm_error), np.array(tilts)


def test_hip_strategy_captures_a_dcm_the_ankles_cannot(walk_info: tuple[dict[str, Any], float]) -> None:
    """A DCM 4 mm beyond what the ankles can give diverges without the hip strategy and with its
    sign flipped; with it the DCM comes back to the plan's and the tilt back to zero."""
    info, dt = walk_info
    off, _ = _lipm_with_flywheel(info, dt, 0.004, sign=1.0, hip_gain=0.0)
    assert off[-1] > 0.5
    flipped, _ = _lipm_with_flywheel(info, dt, 0.004, sign=-1.0, hip_gain=1.0)
    assert flipped[-1] > 0.5
    on, tilt = _lipm_with_flywheel(info, dt, 0.004, sign=1.0, hip_gain=1.0)
    assert on[-1] < 0.002
    assert tilt.max() > 0.05  # the torso leaned forward (towards the push) ...
    assert abs(tilt[-1]) < 0.005  # ... and came back


def test_early_full_torque_captures_more_than_the_missing_moment(
    walk_info: tuple[dict[str, Any], float],
) -> None:
    """The default hip_gain (4) spends the flywheel's bounded swing at once: a DCM 10.3 mm beyond
    what the ankles can give (10 mm is this LIPM's edge for hip_gain 1, 11 mm for 4) diverges with
    a torque of the missing moment exactly (hip_gain 1), which builds up with the DCM error, and
    comes back to the plan's with the default."""
    info, dt = walk_info
    assert DcmGains().hip_gain == 4.0
    exact, tilt_exact = _lipm_with_flywheel(info, dt, 0.0103, sign=1.0, hip_gain=1.0)
    assert exact[-1] > 0.5
    assert tilt_exact[-1] == pytest.approx(DcmGains().max_torso_pitch_rad)  # swing spent, at its bound
    early, tilt = _lipm_with_flywheel(info, dt, 0.0103, sign=1.0)
    assert early[-1] < 0.002
    assert abs(tilt[-1]) < 0.01


def test_upper_body_is_what_the_legs_carry() -> None:
    """The upper body of H5's walk: the mass above the legs (everything but the two legs), its COM
    above the torso origin, inertias positive."""
    plan = load_plan("walk")
    body = UpperBody.of_plan(plan)
    assert body.mass_kg == pytest.approx(sum(i.mass for i in plan.robot.model.inertias))
    assert 0.0 < body.cog_lever_m < 0.2
    assert min(body.inertia_kgm2) > 0.1


def test_upper_body_inertia_about_the_torso_origin_is_the_hip_strategys() -> None:
    """The forced-falls bound's inertia about the torso origin (h5gym.eval.forced, the point the
    tilt turns about) is the DCM stabilizer's own (UpperBody: one Pinocchio inertia summed and
    moved there; the walk's IK limbs are the legs), to 1e-9; it is smaller than about the hips'
    line below it, and so is a push's hip margin; a pivot that is neither is refused."""
    plan = load_plan("walk")
    q = np.concatenate([plan.traj.q[600, :7], plan.joints[600]])
    body = UpperBody.of_plan(plan, 600)
    for axis, expected in (((0.0, 1.0, 0.0), body.inertia_kgm2[0]), ((1.0, 0.0, 0.0), body.inertia_kgm2[1])):
        about_torso, torque = upper_body_inertia(plan.robot, q, axis, pivot="torso")
        assert about_torso == pytest.approx(expected, rel=1e-9)
        about_hips, same = upper_body_inertia(plan.robot, q, axis)
        assert about_torso < about_hips and torque == same
    hips, torso = push_limit(plan, "lateral", 0), push_limit(plan, "lateral", 0, pivot="torso")
    assert 0.0 < torso.hip_Ns < hips.hip_Ns
    assert torso.planned_Ns == hips.planned_Ns
    with pytest.raises(ValueError, match="pivot must be one of hips, torso"):
        upper_body_inertia(plan.robot, q, (0.0, 1.0, 0.0), pivot="knees")


def _walk_falls(seed: int, direction: str = "sagittal", **gains: float) -> bool:
    env = gym.make(
        "H5Walk-v0", controller="dcm", controller_gains=gains, push_impulse_Ns=15.0, push_direction=direction
    )
    try:
        env.reset(seed=seed)
        while True:
            _, _, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape))
            if terminated or truncated:
                return bool(terminated)
    finally:
        env.close()


@pytest.mark.slow
def test_hip_strategy_survives_a_push_the_dcm_alone_falls_from() -> None:
    """PyBullet: the benchmark's 15 N·s sagittal push of seed 0 on the walk: the DCM stabilizer
    without the hip strategy falls, with it (hip_gain 1) the robot walks to the end. (With the
    default 4 it falls there: the benchmark's run of session 10 lost this episode and saved the
    lateral 15 N·s push of seed 4.)"""
    assert _walk_falls(0, hip_gain=0.0)
    assert not _walk_falls(0, hip_gain=1.0)


@pytest.mark.slow
def test_default_hip_gain_survives_a_lateral_push_the_dcm_alone_falls_from() -> None:
    """PyBullet: the benchmark's 15 N·s lateral push of seed 4 on the walk: the DCM stabilizer
    without the hip strategy falls, with the default hip gain (4) the robot walks to the end."""
    assert _walk_falls(4, "lateral", hip_gain=0.0)
    assert not _walk_falls(4, "lateral")


def test_records_of_gains_from_before_the_hip_strategy_keep_it_off() -> None:
    """A full record of the gains of before (a trained policy's base) plays without the hip
    strategy; partial gains (a motion file's) and today's full record take it as given or default."""
    today = asdict(DcmGains())
    old = {k: v for k, v in today.items() if k not in HIP_GAINS and k != "swing_force_gain"}
    assert DcmGains.from_mapping(old).hip_gain == 0.0
    assert DcmGains.from_mapping({"k_p": 4.0}).hip_gain == DcmGains().hip_gain == 4.0
    assert DcmGains.from_mapping({**old, "hip_gain": 0.5}).hip_gain == 0.5
    assert DcmGains.from_mapping(today) == DcmGains()


def test_hip_strategy_without_the_upper_body_in_the_reset_info_says_what_is_missing(
    walk_info: tuple[dict[str, Any], float],
) -> None:
    """A reset info without the upper body's figures (an environment that does not give them) is
    refused in one line naming them while the hip strategy is on, and accepted with it off."""
    info, dt = walk_info
    partial = {k: v for k, v in info.items() if k not in ("mass_kg", "upper_body_inertia_kgm2")}
    with pytest.raises(H5GymError, match=r"hip_gain > 0 needs .*mass_kg, upper_body_inertia_kgm2$"):
        DcmStabilizer().reset(dict(partial), dt)
    DcmStabilizer(hip_gain=0.0).reset(dict(partial), dt)


def _hip_joints(plan: Any, q: np.ndarray) -> np.ndarray:
    """The legs' hip joints (their first joints), world, m, (2, 3), at ``q``."""
    model = plan.robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    legs = (plan.robot.limb_for(role) for role in ("left_leg", "right_leg"))
    return np.array([data.oMi[model.getJointId(limb.joints[0])].translation for limb in legs])


@pytest.mark.parametrize("tilt", [(0.2, 0.0), (0.0, -0.15), TILT])
def test_tilt_about_the_hips_keeps_them_where_the_plan_has_them(tilt: tuple[float, float]) -> None:
    """About the hips (tilt_pivot="hips"), the torso turned by δR and its origin moved to
    p_h + δR (o − p_h) (p_h the hip joints' midpoint), and the offset: Pinocchio puts the hips'
    midpoint at its planned place plus the offset, to 1e-9, and both hip joints there too for a
    pitch alone (it turns about their line); the soles stay at their planned poses and the torso
    has the commanded rotation. Turned about the torso origin instead, the hips move."""
    plan = load_plan("walk")
    ik = TorsoOffsetIK(plan)
    k, offset = 700, np.array([0.01, -0.005, 0.0])
    planned = np.concatenate([plan.traj.q[k, :7], plan.joints[k]])
    hips = _hip_joints(plan, planned)
    middle = hips.mean(axis=0)
    turn = tilt_rotation(*tilt)
    rotation = turn @ quaternion_to_rotation(plan.traj.q[k : k + 1, 3:7])[0]
    origin = middle + turn @ (plan.traj.q[k, :3] - middle) + offset
    change = ik.correction(float(plan.t[k]), offset[:2], torso_tilt_rad=tilt, tilt_pivot="hips")
    q = np.concatenate([origin, Rotation.from_matrix(rotation).as_quat(), plan.joints[k] + change])
    moved = _hip_joints(plan, q)
    assert np.allclose(moved.mean(axis=0), middle + offset, atol=1e-9)
    if tilt[1] == 0.0:
        assert np.allclose(moved, hips + offset, atol=1e-9)
    data = plan.robot.model.createData()
    pin.forwardKinematics(plan.robot.model, data, q)
    assert np.allclose(data.oMi[1].rotation, rotation, atol=1e-9)
    names = list(plan.robot.contacts)
    frames = [plan.robot.contacts[n].frame for n in ("l_sole", "r_sole")]
    position, orientation = frame_poses(plan.robot, q[None], frames)
    for j, name in enumerate(("l_sole", "r_sole")):
        assert np.allclose(position[0, j], plan.contact_position[k, names.index(name)], atol=1e-9)
        assert np.allclose(orientation[0, j], plan.contact_rotation[k, names.index(name)], atol=1e-9)
    about_origin = ik.correction(float(plan.t[k]), offset[:2], torso_tilt_rad=tilt)
    assert np.abs(about_origin - change).max() > 1e-3
    with pytest.raises(H5GymError, match="tilt_pivot must be one of torso, hips"):
        ik.correction(1.0, (0.0, 0.0), torso_tilt_rad=tilt, tilt_pivot="knees")


def test_upper_body_about_the_hips_is_the_forced_bounds() -> None:
    """UpperBody about the hips (the DCM's flywheel with tilt_about_hips) has the forced-falls
    bound's inertia about the hips' line (h5gym.eval.forced) to 1e-9, and its COG lever is the
    torso origin's plus m_u d / m (d the torso origin's height above the hips' midpoint)."""
    plan = load_plan("walk")
    q = np.concatenate([plan.traj.q[600, :7], plan.joints[600]])
    hips, torso = UpperBody.of_plan(plan, 600, pivot="hips"), UpperBody.of_plan(plan, 600)
    for axis, expected in (((0.0, 1.0, 0.0), hips.inertia_kgm2[0]), ((1.0, 0.0, 0.0), hips.inertia_kgm2[1])):
        assert upper_body_inertia(plan.robot, q, axis)[0] == pytest.approx(expected, rel=1e-9)
    model = plan.robot.model
    legs = {
        model.getJointId(name)
        for role in ("left_leg", "right_leg")
        for name in plan.robot.limb_for(role).joints
    }
    upper = sum(
        i.mass for j, i in enumerate(model.inertias) if j and not legs.intersection(model.supports[j])
    )
    d = q[2] - _hip_joints(plan, q).mean(axis=0)[2]
    assert hips.cog_lever_m == pytest.approx(torso.cog_lever_m + upper * d / plan.robot.mass, rel=1e-9)
    with pytest.raises(H5GymError, match="pivot must be one of torso, hips"):
        UpperBody.of_plan(plan, pivot="knees")


def test_dcm_about_the_hips_takes_their_flywheel_and_commands_their_pivot(
    walk_info: tuple[dict[str, Any], float],
) -> None:
    """With tilt_about_hips the DCM's flywheel takes the reset's inertia and lever about the hips and
    its commands turn about them; by default the torso origin's; 0 and 1 only."""
    info, dt = walk_info
    dcm = DcmStabilizer(tilt_about_hips=1.0)
    command = dcm.reset(dict(info), dt)
    assert command.torso_tilt_pivot == "hips"
    assert dcm.hip._inertia == tuple(info["upper_body_hips_inertia_kgm2"])
    assert dcm._cog_lever == info["upper_body_hips_cog_lever_m"]
    default = DcmStabilizer()
    assert default.reset(dict(info), dt).torso_tilt_pivot == "torso"
    assert default.hip._inertia == tuple(info["upper_body_inertia_kgm2"])
    assert info["upper_body_hips_inertia_kgm2"][0] > info["upper_body_inertia_kgm2"][0]
    with pytest.raises(H5GymError, match="tilt_about_hips must be 0 or 1"):
        DcmGains(tilt_about_hips=0.5)


def test_tilt_with_the_com_held_moves_the_centroidal_inertia_not_the_hips_lines() -> None:
    """The tilt about the hips as the DCM applies it: without the COG compensation (cog_gain 0)
    the legs stay (but for their hip links above the pitch joints, which turn with the torso:
    hence 2 % on the lever), the COM moves by the upper body's lever per radian and the centroidal momentum
    is I_hips − m (c − p_h)_z ċ_x (the momentum about the fixed hips moved to the COM: an
    independent sum); with it the COM is held (< 2 mm/rad) and the momentum per rate is well
    below the hips' line's inertia, near the torso origin's; the push margin follows."""
    plan = load_plan("walk")
    k = 600
    hips = UpperBody.of_plan(plan, k, pivot="hips")
    free, velocity = com_held_tilt_inertia(plan, k, cog_gain=0.0)
    assert velocity[0, 0] == pytest.approx(hips.cog_lever_m, rel=0.02)
    assert velocity[1, 1] == pytest.approx(-hips.cog_lever_m, rel=0.02)  # roll turns +z towards −y
    q = np.concatenate([plan.traj.q[k, :7], plan.joints[k]])
    data = plan.robot.model.createData()
    com = pin.centerOfMass(plan.robot.model, data, q)
    height = com[2] - _hip_joints(plan, q).mean(axis=0)[2]
    expected = hips.inertia_kgm2[0] - plan.robot.mass * height * velocity[0, 0]
    assert free[1, 0] == pytest.approx(expected, rel=1e-3)
    held, still = com_held_tilt_inertia(plan, k)
    assert np.abs(still[:2]).max() < 2e-3
    torso = UpperBody.of_plan(plan, k)
    assert held[1, 0] < 0.6 * hips.inertia_kgm2[0] and held[0, 1] < 0.7 * hips.inertia_kgm2[1]
    assert held[1, 0] == pytest.approx(torso.inertia_kgm2[0], rel=0.1)
    com_margin = push_limit(plan, "lateral", 0, pivot="com").hip_Ns
    assert com_margin < 0.8 * push_limit(plan, "lateral", 0).hip_Ns
