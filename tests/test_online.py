"""Online re-equilibration (``controller="online"``): the horizon core, step adjustment, the
plugin's footholds, the soles' horizontal offsets and the controller's bad input."""

from __future__ import annotations

import copy
import itertools
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from h5gym.controllers import OnlineReequilibration, make_controller
from h5gym.controllers.base import Command
from h5gym.controllers.online import MAX_SHRINKS, ContactTiming, OnlineGains
from h5gym.dynamics.kinematics import frame_poses
from h5gym.dynamics.stabilizer import capture_point, patch_hull, ray_distance, ray_fraction
from h5gym.dynamics.zmp import GRAVITY, multibody_zmp
from h5gym.envs import make_env
from h5gym.envs.actuation import TorsoOffsetIK, UpperBody
from h5gym.envs.commands import FootAdjustment
from h5gym.envs.plan import MotionPlan, load_plan
from h5gym.equilibrium.horizon import (
    EDGE_SAMPLES,
    anchored_correction,
    recovery_path,
    reequilibrate_horizon,
    zmp_change,
)
from h5gym.errors import H5GymError
from h5gym.motion import Foothold, get_plugin, load_motion, motion_file_path
from h5gym.palette import CAPTURE_POINT_RGB, part_rgb
from h5gym.sim.camera import Camera, draw_overlay, frame_overlay
from h5gym.wrappers import ControlledEnv

HORIZON = 320  # 1.6 s at the plan's 5 ms


def _horizon(motion: str, start: int) -> tuple:
    plan = load_plan(motion)
    stop = start + HORIZON
    seg = plan.wbt.at(np.arange(start, stop))
    s = slice(start, stop)
    return plan, seg, plan.k_cog[s], plan.cog_height[s], plan.zmp_residual[s]


def test_plan_as_trajectory_gives_the_plan_back() -> None:
    """The plan's whole-body trajectory solves the same IK: its configurations are the plan's."""
    plan = load_plan("walk")
    q = plan.wbt.configurations()
    assert np.abs(q[:, 7:] - plan.joints).max() < 1e-9
    assert np.abs(q[:, :3] - plan.torso).max() == 0.0


@pytest.mark.parametrize("motion", ["walk", "squat"])
def test_reequilibration_from_the_planned_state_leaves_the_plan_unchanged(motion: str) -> None:
    _, seg, k_cog, height, residual = _horizon(motion, 600)
    out = reequilibrate_horizon(seg, k_cog, height, np.zeros(2), np.zeros(2), zmp_residual=residual)
    assert np.abs(out.torso_pos - seg.torso_pos).max() < 1e-9
    assert np.abs(out.zmp_desired - seg.zmp_ref).max() < 1e-9
    assert out.iterations == 0


def test_recovery_path_starts_at_the_measured_state_ends_on_the_target_and_is_least_squares() -> None:
    n, dt = 200, 0.005
    rng = np.random.default_rng(3)
    height = 0.6 + 0.02 * np.sin(np.linspace(0, 3, n))
    target = np.zeros((n, 2))
    target[120:, 0] = 0.05  # a foothold moved forward
    e0, v0 = np.array([0.01, -0.004]), np.array([0.12, 0.05])
    r = recovery_path(e0, v0, target, height, np.zeros(n), dt)
    assert np.allclose(r[0], e0, atol=1e-15)
    assert np.allclose((r[1] - r[0]) / dt, v0, atol=1e-12)
    assert np.allclose(r[-2:], target[-2:], atol=1e-15)

    def cost(path: np.ndarray) -> float:
        return float(np.sum((zmp_change(path, height, np.zeros(n), dt) - target)[1:-1] ** 2))

    best = cost(r)
    for _ in range(20):  # any change of the free samples costs more
        trial = r.copy()
        trial[2:-2] += 1e-4 * rng.standard_normal((n - 4, 2))
        assert cost(trial) > best


def test_zmp_change_is_the_cart_table_zmp_of_the_cog_change() -> None:
    """(A r)_i = r_i − z r̈_i / g, checked against np.gradient's second difference."""
    n, dt, z = 300, 0.005, 0.6
    t = np.arange(n) * dt
    r = np.c_[0.03 * np.sin(2.0 * t), 0.01 * np.cos(3.0 * t)]
    acc = np.gradient(np.gradient(r, dt, axis=0), dt, axis=0)
    expected = r - z / GRAVITY * acc
    got = zmp_change(r, np.full(n, z), np.zeros(n), dt)
    assert np.abs(got[5:-5] - expected[5:-5]).max() < 1e-5


def test_anchored_correction_holds_the_start_and_moves_the_zmp_by_the_error() -> None:
    n, dt = 150, 0.005
    height = np.full(n, 0.62)
    error = np.c_[0.01 * np.sin(np.linspace(0, 4, n)), 0.004 * np.ones(n)]
    r = anchored_correction(error, height, np.zeros(n), dt)
    assert np.abs(r[:2]).max() < 1e-12
    assert np.allclose(zmp_change(r, height, np.zeros(n), dt)[2:-1], error[2:-1], atol=1e-12)
    assert np.allclose(r[-1], error[-1])


def test_reequilibration_from_a_perturbed_state_meets_the_tolerance_and_starts_there(h5: object) -> None:
    """The new torso path's COG (Pinocchio, independently) starts at the measured deviation, and its
    multibody ZMP (full model, independently of the generator's reduced one) follows the new desired
    ZMP within the tolerance beyond what the plan itself left."""
    plan, seg, k_cog, height, residual = _horizon("walk", 600)
    e0, v0 = np.array([0.008, -0.005]), np.array([0.06, 0.03])
    out = reequilibrate_horizon(seg, k_cog, height, e0, v0, zmp_residual=residual, tol_mm=1.0)
    assert out.converged and out.error_after_mm <= 1.0
    q = seg.configurations(out.torso_pos)
    model, data = plan.robot.model, plan.robot.model.createData()
    cog = np.array([pin.centerOfMass(model, data, qi, False) for qi in q[:3]])
    assert np.abs(cog[0, :2] - (plan.cog[600, :2] + e0)).max() < 5e-4
    assert np.abs((cog[1, :2] - cog[0, :2]) / plan.traj.dt - (plan.cog_velocity[600, :2] + v0)).max() < 0.02
    zmp, _ = multibody_zmp(plan.robot, q, seg.dt, seg.zmp_ref, seg.support_normal)
    inner = slice(EDGE_SAMPLES + 2, -EDGE_SAMPLES - 2)
    beyond = (out.zmp_desired - zmp - residual)[inner, :2]
    assert np.linalg.norm(beyond, axis=1).mean() < 1.5e-3


def test_ray_fraction_is_how_far_along_a_shift_the_polygon_allows() -> None:
    square = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    assert ray_fraction((0.5, 0.5), (1.0, 0.0), square, 0.0) == pytest.approx(0.5)
    assert ray_fraction((0.5, 0.5), (0.2, 0.0), square, 0.0) == 1.0
    assert ray_fraction((0.5, 0.5), (-1.0, -1.0), square, 0.1) == pytest.approx(0.4)
    assert ray_fraction((0.05, 0.5), (1.0, 0.0), square, 0.1) == 0.0


def test_walk_footholds_rebuild_the_walk_and_move_its_steps() -> None:
    loaded = load_motion(motion_file_path("walk"))
    plugin = get_plugin("walk")()
    robot, dt = loaded.robot, 0.005
    steps = plugin.footholds(loaded.params, robot, loaded.scene)
    assert [s.limb for s in steps[:2]] == ["left_leg", "right_leg"]
    built = plugin.build(loaded.params, robot, loaded.scene, dt)
    same = plugin.with_footholds(loaded.params, robot, loaded.scene, dt, steps)
    assert np.array_equal(built.torso_pos, same.torso_pos) and np.array_equal(built.zmp_ref, same.zmp_ref)
    moved = list(steps)
    moved[2] = replace(steps[2], position=(steps[2].position[0] + 0.04, steps[2].position[1] + 0.03))
    out = plugin.with_footholds(loaded.params, robot, loaded.scene, dt, moved, balance=False)
    land = round(steps[2].land_s / dt) + 1
    foot = out.end_effectors[steps[2].limb].position
    assert np.allclose(foot[land, :2], moved[2].position)
    # The desired ZMP sits on the moved sole while it supports (the next swing, of the other foot).
    mid = round(0.5 * (steps[3].lift_s + steps[3].land_s) / dt)
    assert np.allclose(out.zmp_ref[mid, :2], moved[2].position)
    with pytest.raises(H5GymError, match="limbs, in order"):
        plugin.with_footholds(loaded.params, robot, loaded.scene, dt, moved[:-1])
    swapped = [replace(moved[0], limb=moved[1].limb), replace(moved[1], limb=moved[0].limb), *moved[2:]]
    with pytest.raises(H5GymError, match="limbs, in order"):
        plugin.with_footholds(loaded.params, robot, loaded.scene, dt, swapped)
    squat = get_plugin("squat")()
    assert squat.footholds(load_motion(motion_file_path("squat")).params, robot, []) == ()
    with pytest.raises(H5GymError, match="does not step"):
        squat.with_footholds(load_motion(motion_file_path("squat")).params, robot, [], dt, [])


def test_walk_footholds_re_time_the_steps() -> None:
    """The third step lands 0.3 s sooner and every later step comes 0.3 s sooner: that foot is
    loaded from its new touchdown on, there at its foothold and at rest, the desired ZMP moves
    onto it during the double support after, the motion keeps its length and the first two steps
    are played as planned, bit for bit. Steps out of order are one line naming the step."""
    loaded = load_motion(motion_file_path("walk"))
    plugin = get_plugin("walk")()
    robot, dt = loaded.robot, 0.005
    steps = plugin.footholds(loaded.params, robot, loaded.scene)
    early = 0.3
    retimed = [*steps[:2], replace(steps[2], land_s=steps[2].land_s - early)]
    retimed += [replace(s, lift_s=s.lift_s - early, land_s=s.land_s - early) for s in steps[3:]]
    planned = plugin.with_footholds(loaded.params, robot, loaded.scene, dt, steps, balance=False)
    out = plugin.with_footholds(loaded.params, robot, loaded.scene, dt, retimed, balance=False)
    assert len(out.t) == len(planned.t)
    limb = steps[2].limb
    sole = robot.limbs[limb].end_effector
    land = round(retimed[2].land_s / dt)
    assert not out.contacts[sole][land - 1] and out.contacts[sole][land + 1 : land + 20].all()
    assert planned.contacts[sole][land + 1 : land + 20].sum() == 0  # the plan's foot is still up
    foot = out.end_effectors[limb].position
    assert np.allclose(foot[land : land + 20], [*steps[2].position, 0.0], atol=1e-12)
    lift = round(steps[2].lift_s / dt)
    assert np.array_equal(out.zmp_ref[:lift], planned.zmp_ref[:lift])
    assert np.array_equal(foot[:lift], planned.end_effectors[limb].position[:lift])
    next_lift = round(retimed[3].lift_s / dt)
    assert np.allclose(out.zmp_ref[next_lift, :2], steps[2].position)
    clash = [*retimed[:3], replace(retimed[3], lift_s=retimed[2].land_s - 0.1), *retimed[4:]]
    with pytest.raises(H5GymError, match="step 3 lifts"):
        plugin.with_footholds(loaded.params, robot, loaded.scene, dt, clash)
    late = [*steps[:-1], replace(steps[-1], land_s=steps[-1].land_s + 0.1)]
    with pytest.raises(H5GymError, match="after the planned"):
        plugin.with_footholds(loaded.params, robot, loaded.scene, dt, late)


def test_foot_offset_moves_the_end_effector_by_forward_kinematics() -> None:
    """A FootAdjustment's x, y move the sole by that much in the world (Pinocchio FK of the IK)."""
    plan = load_plan("walk")
    ik = TorsoOffsetIK(plan)
    k = 700
    time_s = float(plan.t[k])
    change = ik.correction(time_s, (0.01, 0.0), {"right_leg": FootAdjustment(x_m=0.03, y_m=-0.02)})
    q = np.concatenate([plan.traj.q[k, :7], plan.joints[k] + change])
    q[0] += 0.01
    position, _ = frame_poses(plan.robot, q[None], ["l_sole", "r_sole"])
    i_l, i_r = list(plan.robot.contacts).index("l_sole"), list(plan.robot.contacts).index("r_sole")
    assert np.allclose(position[0, 0], plan.contact_position[k, i_l], atol=1e-9)
    assert np.allclose(position[0, 1], plan.contact_position[k, i_r] + [0.03, -0.02, 0.0], atol=1e-9)


def _online_env(**gains: float) -> ControlledEnv:
    env = make_env("walk", controller="online", controller_gains=gains)
    assert isinstance(env, ControlledEnv)
    return env


def _touchdown_reserve(
    plan: MotionPlan, i: int, offset: np.ndarray, dcm: tuple[float, float], direction: np.ndarray
) -> float:
    """Distance from ``dcm`` along ``direction`` to the edge of the support the plan loads at sample
    ``i``, the right sole moved by ``offset`` (world x, y, m)."""
    active = list(np.flatnonzero(plan.contact_active[i]))
    centres = plan.contact_position[i, active].copy()
    centres[active.index(list(plan.robot.contacts).index("r_sole")), :2] += offset
    sizes = np.array([plan.robot.contacts[n].size for n in plan.robot.contacts])[active]
    return ray_distance(dcm, direction, patch_hull(centres, plan.contact_rotation[i, active], sizes))


def _mid_swing(until_s: float = 4.5, **gains: float) -> tuple[OnlineReequilibration, dict, MotionPlan]:
    """The online controller (``gains``) on the walk at ``until_s`` (s; 4.5: the right foot
    swinging, lift 4.2, land 5.0, the left loaded), seed 0, zero action; its last ``info`` and
    its plan."""
    env = _online_env(**gains)
    zero = np.zeros(env.action_space.shape)
    env.reset(seed=0)
    while True:
        info = env.step(zero)[4]
        if info["time_s"] >= until_s:
            break
    running = env.controller
    assert isinstance(running, OnlineReequilibration)
    assert running._plan is not None
    return running, info, running._plan


def _same_state(running: OnlineReequilibration) -> OnlineReequilibration:
    """A copy of ``running`` whose footholds and report a step adjustment can change apart."""
    controller = copy.copy(running)
    controller._steps, controller._own_moves = list(running._steps), {}
    controller._feet = dict(running._feet)
    controller._report = dict(running._report)
    return controller


def _pushed(info: dict, plan: MotionPlan, velocity: np.ndarray) -> dict:
    """``info`` with the measured COG on the plan at its time and its velocity the plan's plus
    ``velocity`` (world x, y, m/s): a push's state for the step adjustment."""
    i = round(info["time_s"] / plan.traj.dt)
    return {
        **info,
        "cog": np.r_[plan.cog[i, :2], info["cog"][2]],
        "cog_velocity": np.r_[plan.cog_velocity[i, :2] + velocity, info["cog_velocity"][2]],
    }


def _predicted_error(
    controller: OnlineReequilibration, info: dict, velocity: np.ndarray, land_s: float
) -> tuple[np.ndarray, tuple[float, float]]:
    """The DCM error (world x, y, m) the step adjustment predicts at the touchdown ``land_s`` (s)
    of the right sole swinging at ``info``'s time, the COG on the plan but its velocity larger by
    ``velocity`` (m/s), and the plan's DCM there. Independently of the controller's code: the
    measured DCM, the ZMP that would bring it to the plan's at the touchdown clipped into the
    stance sole (axis-aligned on this walk, ``zmp_margin_m`` inside), then the LIPM to the
    touchdown."""
    plan = controller._plan
    assert plan is not None
    omega = np.sqrt(GRAVITY / info["cog_height_m"])
    now, i = info["time_s"], round(info["time_s"] / plan.traj.dt)
    dcm_now = np.array(
        capture_point(plan.cog[i, :2].tolist(), (plan.cog_velocity[i, :2] + velocity).tolist(), omega)
    )
    k = round(land_s / plan.traj.dt)
    dcm = capture_point(plan.cog[k, :2].tolist(), plan.cog_velocity[k, :2].tolist(), omega)
    growth = np.exp(omega * (land_s - now))
    stance = info["contact_position_desired"][controller._names.index("l_sole"), :2]
    half = 0.5 * np.array([0.22, 0.13]) - controller.params.zmp_margin_m
    zmp = np.clip((growth * dcm_now - dcm) / (growth - 1.0), stance - half, stance + half)
    return growth * dcm_now - (growth - 1.0) * zmp - dcm, dcm


@pytest.mark.slow
def test_step_adjustment_moves_the_foothold_just_enough_for_the_support_to_hold_the_capture_point() -> None:
    """For a DCM error the planned step cannot capture, the next foothold moves so that the support
    polygon at the touchdown (stance sole and landed sole) holds the DCM predicted there
    ``capture_margin_m`` inside its edge, and no further (one-step capturability); or to the
    shift bound. The prediction is the measured DCM's (LIPM), the ZMP held at the point of the
    stance sole nearest the one that would bring it to the reference at the touchdown. An error
    the planned step captures moves nothing. The soles never come closer sideways than the bound."""
    running, info, plan = _mid_swing(max_step_shift_m=0.15, step_adjustment=0.0)
    for velocity, expect_move in (
        ((0.05, 0.0), False),
        ((0.45, 0.0), True),
        ((0.0, -0.25), True),
        ((0.9, 0.0), True),
    ):
        controller = _same_state(running)
        j = next(k for k, s in enumerate(controller._steps) if s.land_s > 4.5 + 0.15)
        step = controller._steps[j]
        assert step.limb == "right_leg"
        moved = controller._adjust_step(info, info["time_s"], np.zeros(2), np.array(velocity))
        assert moved == expect_move
        shift = np.array(controller._steps[j].position) - np.array(controller._planned_steps[j].position)
        i = round(step.land_s / plan.traj.dt)
        predicted, dcm = _predicted_error(controller, info, np.array(velocity), step.land_s)
        margin = controller.params.capture_margin_m
        planned_reserve = _touchdown_reserve(plan, i, np.zeros(2), dcm, predicted) - margin
        moved_reserve = _touchdown_reserve(plan, i, shift, dcm, predicted) - margin
        size = float(np.linalg.norm(predicted))
        if not expect_move:
            assert size <= planned_reserve and not shift.any()
            continue
        assert size > planned_reserve
        assert np.linalg.norm(shift) <= size - max(planned_reserve, 0.0) + 1e-9  # no further
        assert size <= moved_reserve + 1e-6 or np.abs(shift).max() == pytest.approx(0.15)
        widths = [
            abs(a.position[1] - b.position[1])
            for a, b in zip(controller._steps, controller._steps[1:], strict=False)
        ]
        assert min(widths) >= controller.params.min_step_width_m - 1e-9


@pytest.mark.slow
def test_step_timing_lands_a_step_at_its_bound_sooner() -> None:
    """With ``step_timing=1``, a DCM error the foothold cannot capture within its bound (0.15 m)
    also brings the touchdown forward to ``min_swing_s`` after the later of lift-off and now, on
    the plan's grid, the later steps kept at their times (``retime_later=1``: by as much); the
    base then gets the rebuilt contact schedule (the sole loaded from the new touchdown, where the
    plan still swings it) and the sole the rebuilt height (on the floor). An error the planned
    step captures re-times nothing."""
    running, info, plan = _mid_swing(step_adjustment=0.0, step_timing=1.0)
    for velocity, expect_sooner, later in (
        ((0.05, 0.0), False, 0.0),
        ((0.9, 0.0), True, 0.0),
        ((0.9, 0.0), True, 1.0),
    ):
        controller = _same_state(running)
        controller.params = replace(controller.params, retime_later=later)
        j = next(k for k, s in enumerate(controller._steps) if s.land_s > info["time_s"] + 0.15)
        before = list(controller._steps)
        controller._adjust_step(info, info["time_s"], np.zeros(2), np.array(velocity))
        sooner = before[j].land_s - controller._steps[j].land_s
        if not expect_sooner:
            assert sooner == 0.0 and controller._report["steps_retimed"] == 0
            continue
        earliest = max(before[j].lift_s, info["time_s"]) + controller.params.min_swing_s
        assert earliest - plan.traj.dt < controller._steps[j].land_s <= earliest + 1e-9
        assert sooner > 0.0 and controller._report["touchdown_sooner_s"] == pytest.approx(sooner)
        for old, new in zip(before[j + 1 :], controller._steps[j + 1 :], strict=True):
            assert old.lift_s - new.lift_s == pytest.approx(later * sooner, abs=1e-12)
            assert old.land_s - new.land_s == pytest.approx(later * sooner, abs=1e-12)
        t = controller._steps[j].land_s + 0.05
        i = round(t / plan.traj.dt)
        k = controller._names.index("r_sole")
        assert not plan.contact_active[i, k]
        probe = {**info, "time_s": t}
        refs = controller._references(t)
        assert controller._base_info(probe, refs)["contact_active_desired"][k]
        height = plan.contact_position[i, k, 2] + refs.feet["r_sole"][2]
        assert height == pytest.approx(plan.contact_position[0, k, 2], abs=1e-9)


@pytest.mark.slow
def test_step_timing_lands_sooner_when_the_legs_cannot_follow_the_moved_foothold() -> None:
    """Legs that cannot follow any moved foothold (a re-equilibration that fails whenever a foothold
    is off the plan's, the IK's error): the move is undone, and with step timing the step lands
    sooner instead, its foothold where it was, and the replan says so; without, nothing changes."""
    running, info, _ = _mid_swing(5.9, step_adjustment=1.0, state_weight=0.0)  # the next step lifts at 6.2
    pushed = {**info, "cog_velocity": info["cog_velocity"] + np.array([0.9, 0.0, 0.0])}
    for timing in (0.0, 1.0):
        controller = _same_state(running)
        controller.params = replace(controller.params, step_timing=timing)
        before = list(controller._steps)
        reequilibrate = controller._reequilibrate

        def stiff_legs(i0: int, i1: int, e0: np.ndarray, v0: np.ndarray, c=controller, f=reequilibrate):
            if any(s.position != p.position for s, p in zip(c._steps, c._planned_steps, strict=True)):
                raise H5GymError("limb right_leg: end effector r_sole out of reach")
            return f(i0, i1, e0, v0)

        controller._reequilibrate = stiff_legs  # type: ignore[method-assign]
        controller._replan(pushed)
        report = controller._report
        assert report["replan_ok"] and "foothold kept: limb right_leg" in report["replan_status"]
        assert [s.position for s in controller._steps] == [s.position for s in before]
        if timing == 0.0:
            assert controller._steps == before and report["steps_retimed"] == 0
            continue
        assert report["replan_status"].startswith("step landing sooner")
        assert report["steps_retimed"] == 1 and report["touchdown_sooner_s"] > 0.0
        j = next(k for k, s in enumerate(before) if s.land_s > info["time_s"] + 0.15)
        assert before[j].land_s - controller._steps[j].land_s == pytest.approx(report["touchdown_sooner_s"])


@pytest.mark.slow
def test_a_swing_is_over_its_foothold_within_its_lead() -> None:
    """``swing_lead`` 0.5: every swing sole is over its foothold (x, y) from half its swing to its
    touchdown, the heights the plan's, nothing moved before the lift-off; a foothold moved
    mid-swing is reached half-way through what is left of the swing (where the plugin's path is
    still centimetres short), monotone, the path before the move kept. With 1 the sole follows
    the plugin's rebuilt path (independently: ``with_footholds`` of the moved steps minus the plan)."""
    runs = {lead: _mid_swing(step_adjustment=0.0, swing_lead=lead) for lead in (1.0, 0.5)}
    running, info, plan = runs[0.5]
    now, dt = info["time_s"], plan.traj.dt
    for step in running._steps:
        planned = plan.wbt.end_effectors[step.limb].position
        lift, land = round(step.lift_s / dt), round(step.land_s / dt)
        sole = planned + running._feet[step.limb]
        half = lift + int(np.ceil(0.5 * (land - lift)))
        assert np.allclose(sole[half : land + 1, :2], step.position, atol=1e-12)
        assert np.array_equal(running._feet[step.limb][:, 2], np.zeros(len(plan.t)))
    first = running._steps[0]
    assert not running._feet[first.limb][: round(first.lift_s / dt) + 1].any()
    j = next(k for k, s in enumerate(running._steps) if s.lift_s < now < s.land_s)
    step = running._steps[j]
    assert running._stepping is not None
    plugin, params = running._stepping
    moved = [
        replace(s, position=(s.position[0], s.position[1] - 0.1)) if k >= j else s
        for k, s in enumerate(running._steps)
    ]
    rebuilt = plugin.with_footholds(params, plan.robot, list(plan.scene), dt, moved, balance=False)
    planned = plan.wbt.end_effectors[step.limb].position
    expected = rebuilt.end_effectors[step.limb].position[: len(plan.t)] - planned
    ia, ib = int(np.ceil(now / dt - 1e-9)), round(step.land_s / dt)
    mid = ia + int(np.ceil(0.5 * (ib - ia)))
    assert abs(expected[mid, 1] - expected[ib, 1]) > 0.015
    for lead, (run, _, _) in runs.items():
        controller = _same_state(run)
        before = controller._feet[step.limb]
        controller.move_footholds(j, (0.0, -0.1), now)
        path = controller._feet[step.limb]
        if lead == 1.0:
            assert np.array_equal(path, expected)
            continue
        assert np.array_equal(path[:ia], before[:ia]) and np.allclose(
            path[ia, :2], before[ia, :2], atol=1e-12
        )
        assert np.allclose(planned[mid : ib + 1, :2] + path[mid : ib + 1, :2], moved[j].position, atol=1e-12)
        assert np.all(np.diff(planned[ia : mid + 1, 1] + path[ia : mid + 1, 1]) <= 1e-12)
        assert np.allclose(path[:, 2], expected[:, 2], atol=1e-12)


@pytest.mark.slow
def test_lead_after_push_leads_the_swings_from_the_step_adjustments_first_move_on() -> None:
    """``lead_after_push`` 1 (``swing_lead`` 0.5): no swing is led before the step adjustment moves
    a foothold (the paths are the plan's, and a move from elsewhere, a touchdown's re-footing,
    gives the plugin's rebuilt path); the step adjustment's move leads the moved swing (over its
    foothold half-way through what is left of it, where the plugin's path is still centimetres
    short) and every later one (over its foothold from half its swing on)."""
    running, info, plan = _mid_swing(step_adjustment=0.0, swing_lead=0.5, lead_after_push=1.0)
    assert not any(path.any() for path in running._feet.values())
    now, dt = info["time_s"], plan.traj.dt
    j = next(k for k, s in enumerate(running._steps) if s.lift_s < now < s.land_s)
    assert running._stepping is not None
    plugin, params = running._stepping

    def rebuilt(steps: list) -> dict[str, np.ndarray]:
        walk = plugin.with_footholds(params, plan.robot, list(plan.scene), dt, steps, balance=False)
        return {
            limb: ee.position[: len(plan.t)] - plan.wbt.end_effectors[limb].position
            for limb, ee in walk.end_effectors.items()
        }

    refooted = _same_state(running)
    refooted.move_footholds(j, (0.0, -0.1), now)
    expected = rebuilt(refooted._steps)
    assert all(np.array_equal(refooted._feet[limb], expected[limb]) for limb in refooted._feet)
    adjusted = _same_state(running)
    assert adjusted._adjust_step(info, now, np.zeros(2), np.array((0.0, -0.4)))
    step = adjusted._steps[j]
    assert step.position[1] < running._steps[j].position[1] - 0.01  # moved out, towards the push
    plugin_path = rebuilt(adjusted._steps)[step.limb]
    planned = plan.wbt.end_effectors[step.limb].position
    ia, ib = int(np.ceil(now / dt - 1e-9)), round(step.land_s / dt)
    mid = ia + int(np.ceil(0.5 * (ib - ia)))
    path = adjusted._feet[step.limb]
    assert abs(plugin_path[mid, 1] - plugin_path[ib, 1]) > 0.015
    assert np.allclose(planned[mid : ib + 1, :2] + path[mid : ib + 1, :2], step.position, atol=1e-12)
    assert np.array_equal(path[:ia], running._feet[step.limb][:ia])
    for later in adjusted._steps[j + 1 :]:
        lift, land = round(later.lift_s / dt), round(later.land_s / dt)
        half = lift + int(np.ceil(0.5 * (land - lift)))
        sole = plan.wbt.end_effectors[later.limb].position + adjusted._feet[later.limb]
        assert np.allclose(sole[half : land + 1, :2], later.position, atol=1e-12)


@pytest.mark.slow
def test_momentum_capture_moves_the_foothold_for_the_dcm_the_tilts_momentum_will_give() -> None:
    """``momentum_capture`` 1: the step adjustment moves the foothold as it would, without it, for
    the measured DCM shifted by what the base's torso tilt's angular momentum gives back to the COG
    when the tilt stops, (I_p θ̇_p, −I_r θ̇_r) / (m z_c ω), i.e. for a COG velocity larger by ω
    times that shift (independently: the plan's upper body); a roll turning the torso towards the
    DCM error (−y, positive roll) moves the foothold further out, one turning it back less."""
    running, info, plan = _mid_swing(step_adjustment=0.0, momentum_capture=1.0)
    now = info["time_s"]
    j = next(k for k, s in enumerate(running._steps) if s.land_s > now + 0.15)
    assert running._steps[j].limb == "right_leg"
    upper = UpperBody.of_plan(plan)
    z = info["cog_height_m"]
    omega = np.sqrt(GRAVITY / z)
    velocity = np.array([0.0, -0.25])

    def moved_y(rate: tuple[float, float], extra_velocity: np.ndarray, momentum: float) -> float:
        controller = _same_state(running)
        controller.params = replace(controller.params, momentum_capture=momentum)
        controller._tilt_rate = np.array(rate)
        controller._adjust_step(info, now, np.zeros(2), velocity + extra_velocity)
        return controller._steps[j].position[1] - controller._planned_steps[j].position[1]

    without = moved_y((0.0, 0.0), np.zeros(2), 1.0)
    assert without < -0.01
    for rate in ((0.0, 1.5), (0.0, -1.5), (1.0, 1.0)):
        lx, ly = upper.inertia_kgm2[1] * rate[1], upper.inertia_kgm2[0] * rate[0]
        shift = np.array([ly, -lx]) / (upper.mass_kg * z * omega)
        assert moved_y(rate, np.zeros(2), 1.0) == pytest.approx(
            moved_y((0.0, 0.0), omega * shift, 0.0), abs=1e-12
        )
    assert (
        moved_y((0.0, 1.5), np.zeros(2), 1.0)
        < without - 0.005
        < moved_y((0.0, -1.5), np.zeros(2), 1.0) - 0.01
    )
    assert moved_y((0.0, 1.5), np.zeros(2), 0.0) == without


@pytest.mark.slow
def test_a_replan_that_fails_halves_a_pending_move_but_never_a_landed_one() -> None:
    """The swinging right step's foothold moved 4 cm forward, then every re-equilibration fails
    (the legs cannot follow): the replan halves that move at each failed attempt (``MAX_SHRINKS``
    times) while the sole has not landed; once the measured forces say it has
    (``contact_timing``), before its clock touchdown, the foothold stays where it is and the replan
    keeps the previous path."""
    running, info, _ = _mid_swing(step_adjustment=1.0, state_weight=0.0, contact_timing=1.0)
    now = info["time_s"]
    j = next(k for k, s in enumerate(running._steps) if s.lift_s < now < s.land_s)
    shifts = {}
    for landed in (False, True):
        controller = _same_state(running)
        controller._contact = copy.deepcopy(running._contact)
        controller._halved = {}
        controller.params = replace(controller.params, step_adjustment=0.0)  # no new move
        controller.move_footholds(j, (0.04, 0.0), now)
        controller._own_moves[j] = np.array([0.04, 0.0])
        assert controller._contact is not None
        if landed:
            controller._contact.state[j].landed_s = now - 0.01

        def fail(*args: object) -> None:
            raise H5GymError("legs out of reach")

        controller._reequilibrate = fail  # type: ignore[method-assign]
        controller._replan(info)
        shift = np.array(controller._steps[j].position) - np.array(controller._planned_steps[j].position)
        shifts[landed] = (shift, controller._report["replan_status"])
    assert shifts[False][0][:2] == pytest.approx([0.04 / 2**MAX_SHRINKS, 0.0], abs=1e-12)
    assert shifts[True][0][:2] == pytest.approx([0.04, 0.0], abs=1e-12)
    assert shifts[True][1].startswith("previous path kept")


@pytest.mark.slow
def test_fast_capture_moves_the_foothold_at_a_control_step_between_replans() -> None:
    """``fast_capture`` 1: at a control step that is not a replan's, a measured COG velocity the
    planned step cannot capture moves the next foothold along it (the LIPM prediction,
    independently: the measured DCM carried to the touchdown with the ZMP clipped into the stance
    sole) just far enough that the moved support holds it ``capture_margin_m`` inside; without
    it, that control step moves nothing and makes no replan. A move a replan has halved grows no
    further."""
    running, info, plan = _mid_swing(step_adjustment=1.0, state_weight=0.0)
    now = info["time_s"]
    velocity = np.array([0.45, 0.0])
    pushed = _pushed(info, plan, velocity)
    j = next(k for k, s in enumerate(running._steps) if s.land_s > now + 0.15)
    step = running._steps[j]
    k = round(step.land_s / plan.traj.dt)
    predicted, dcm = _predicted_error(running, info, velocity, step.land_s)
    margin = running.params.capture_margin_m
    assert (
        float(np.linalg.norm(predicted)) > _touchdown_reserve(plan, k, np.zeros(2), dcm, predicted) - margin
    )
    for fast in (0.0, 1.0):
        controller = _same_state(running)
        controller.params = replace(controller.params, fast_capture=fast)
        controller._k = 0  # the next command is not a replan's (every 20th control step at 10 Hz)
        replans = controller._report["replans"]
        controller.command(pushed)
        assert controller._report["replans"] == replans
        shift = np.array(controller._steps[j].position) - np.array(controller._planned_steps[j].position)
        if fast == 0.0:
            assert not shift.any()
            continue
        assert shift[0] > 0.01  # forward, along the push
        assert (
            float(np.linalg.norm(predicted))
            <= _touchdown_reserve(plan, k, shift, dcm, predicted) - margin + 1e-6
        )
        assert (
            float(np.linalg.norm(predicted))
            > _touchdown_reserve(plan, k, 0.9 * shift, dcm, predicted) - margin
        )
    # A move a replan has halved (the legs could not follow it) grows no further.
    capped = _same_state(running)
    capped.params = replace(capped.params, fast_capture=1.0)
    capped._k, capped._halved = 0, {j: np.array([0.02, 0.0])}
    capped.command(pushed)
    shift = np.array(capped._steps[j].position) - np.array(capped._planned_steps[j].position)
    assert shift[0] == pytest.approx(0.02, abs=1e-12) and shift[1] == 0.0


@pytest.mark.slow
def test_retarget_brings_a_moved_swing_sole_to_its_foothold_within_retarget_s() -> None:
    """``retarget_s`` 0.1: a foothold moved mid-swing by the step adjustment is reached (x, y)
    0.1 s after the move and held there to the touchdown; in between the sole is the running one
    blended towards it, r + w (f − r) with w the smoothstep of the time since the move (half-way:
    the midpoint); the path before the move kept, the heights the plugin's rebuilt ones."""
    running, info, plan = _mid_swing(step_adjustment=0.0, retarget_s=0.1)
    now, dt = info["time_s"], plan.traj.dt
    j = next(k for k, s in enumerate(running._steps) if s.lift_s < now < s.land_s)
    step = running._steps[j]
    controller = _same_state(running)
    before = controller._feet[step.limb]
    controller.move_footholds(j, (0.1, -0.05), now, retarget=True)
    target = np.array(step.position) + np.array([0.1, -0.05])
    planned = plan.wbt.end_effectors[step.limb].position
    sole = planned[:, :2] + controller._feet[step.limb][:, :2]
    old = planned[:, :2] + before[:, :2]
    ia, ib = int(np.ceil(now / dt - 1e-9)), round(step.land_s / dt)
    reach = int(np.ceil((now + 0.1) / dt - 1e-9))
    assert reach < ib
    assert np.allclose(sole[reach : ib + 1], target, atol=1e-12)
    assert np.array_equal(controller._feet[step.limb][:ia], before[:ia])
    for m in range(ia, reach):
        w = (plan.t[m] - now) / 0.1
        w = w * w * (3.0 - 2.0 * w)
        assert np.allclose(sole[m], old[m] + w * (target - old[m]), atol=1e-12)
    assert np.allclose(sole[ia], old[ia], atol=0.002)  # continuous at the move
    assert controller._feet_weight(now + dt) == 1.0  # no blend from the old path
    assert running._stepping is not None
    plugin, params = running._stepping
    rebuilt = plugin.with_footholds(
        params, plan.robot, list(plan.scene), dt, controller._steps, balance=False
    )
    height = rebuilt.end_effectors[step.limb].position[: len(plan.t), 2] - planned[:, 2]
    assert np.allclose(controller._feet[step.limb][ia:, 2], height[ia:], atol=1e-12)
    # Without ``retarget`` (a touchdown's re-footing) the sole takes the plugin's rebuilt path.
    plain = _same_state(running)
    plain.move_footholds(j, (0.1, -0.05), now)
    assert abs(planned[reach, 0] + plain._feet[step.limb][reach, 0] - target[0]) > 0.02


def test_touchdown_settle_lowers_an_early_landed_sole_to_the_floor_ending_at_rest() -> None:
    """``touchdown_settle_s`` 0.05: a sole that lands mid-swing (1.55 s of a 1.0-1.8 s swing, 4 cm
    high: commanded 3.3 cm up) goes down to its planned landing height, the floor, in 0.05 s
    along h(t) = h₀ (1 − s(u)), s the smoothstep, u the time since the touchdown over 0.05 s (in
    the test: half-way at 0.025 s), its vertical velocity zero at both ends, x, y held where it
    touched down; without it the sole stays at its touchdown height until the clock's touchdown."""
    dt, right = 0.005, 1
    steps = (Foothold("right_leg", 1.0, 1.8, (0.15, -0.09)), Foothold("left_leg", 2.0, 2.8, (0.3, 0.09)))

    def sole_at(k: int, t: float) -> np.ndarray:
        step, start, y = (steps[0], 0.0, -0.09) if k == right else (steps[1], 0.15, 0.09)
        tau = min(max((t - step.lift_s) / (step.land_s - step.lift_s), 0.0), 1.0)
        return np.array([start + 0.15 * tau, y, 0.04 * np.sin(np.pi * tau)])

    def commanded(settle_s: float) -> dict[float, np.ndarray]:
        timing = ContactTiming(
            OnlineGains(contact_timing=1.0, touchdown_settle_s=settle_s), {"left_leg": 0, "right_leg": right}
        )
        timing.reset(len(steps))
        out = {}
        for n in range(round(0.9 / dt), round(1.8 / dt)):
            t = n * dt
            force = np.array([320.0, 0.0 if t < 1.55 - 1e-9 else 60.0])
            clock = np.array([True, not 1.0 < t < 1.8])
            _, offsets, _ = timing.update(t, force, steps, clock, sole_at, lambda k: 0.05)
            out[round(t, 3)] = sole_at(right, t) + offsets.get(right, np.zeros(3))
        return out

    touch = sole_at(right, 1.55)
    assert touch[2] > 0.03
    held, settled = commanded(0.0), commanded(0.05)
    for t in (1.6, 1.7, 1.795):
        assert held[t] == pytest.approx(touch, abs=1e-12)
    assert settled[1.55] == pytest.approx(touch, abs=1e-12)
    assert settled[1.575][2] == pytest.approx(0.5 * touch[2], abs=1e-12)
    for t in (1.6, 1.65, 1.795):
        assert settled[t][2] == pytest.approx(0.0, abs=1e-12)
        assert settled[t][:2] == pytest.approx(touch[:2], abs=1e-12)
    heights = [settled[round(1.55 + m * dt, 3)][2] for m in range(11)]
    assert all(b < a for a, b in itertools.pairwise(heights))  # down, never up
    # At rest at both ends: the first and last 5 ms go under 0.3 of a straight descent's speed
    # (the smoothstep's: 0.028 of h₀ in each, against 0.1 for a straight line).
    assert heights[0] - heights[1] < 0.3 * touch[2] * dt / 0.05
    assert heights[9] - heights[10] < 0.3 * touch[2] * dt / 0.05


@pytest.mark.slow
def test_tilt_yield_takes_the_bases_tilt_off_while_the_moved_step_swings() -> None:
    """``tilt_yield`` 1: the step adjustment's move at a control step (``fast_capture``) takes the
    base's commanded torso tilt off, half of it ``blend_s``/2 after the move, all of it from
    ``blend_s`` after the move to the moved step's touchdown on the clock, half of it back
    ``blend_s``/2 after that, all of it ``blend_s`` after; the command's tilt is the base's times
    that share; ``tilt_yield`` 0.5 takes half; a value above 1 is a clear error."""
    with pytest.raises(H5GymError, match="tilt_yield"):
        OnlineGains(tilt_yield=1.5)
    running, info, plan = _mid_swing(step_adjustment=1.0, state_weight=0.0, fast_capture=1.0)
    now = info["time_s"]
    pushed = _pushed(info, plan, np.array([0.45, 0.0]))
    for share in (1.0, 0.5):
        controller = _same_state(running)
        controller.params = replace(controller.params, tilt_yield=share)
        assert controller.tilt_share(now) == 1.0
        controller._k = 0
        controller.command(pushed)
        assert controller._report["footholds_moved"] > running._report["footholds_moved"]
        j = next(k for k, s in enumerate(controller._steps) if s.land_s > now + 0.15)
        land, blend = controller._steps[j].land_s, controller.params.blend_s
        expected = {
            now: 1.0,
            now + 0.5 * blend: 1.0 - 0.5 * share,
            now + blend: 1.0 - share,
            land: 1.0 - share,
            land + 0.5 * blend: 1.0 - 0.5 * share,
            land + blend: 1.0,
        }
        for t, value in expected.items():
            assert controller.tilt_share(t) == pytest.approx(value, abs=1e-12)
        tilt = np.array([0.2, -0.3])
        at = {**pushed, "time_s": now + blend}
        command = controller._compose(
            at, Command(np.zeros(2), torso_tilt_rad=tilt), controller._references(now + blend)
        )
        assert np.allclose(command.torso_tilt_rad, (1.0 - share) * tilt, atol=1e-12)


def test_online_bad_settings_are_one_clear_error() -> None:
    with pytest.raises(H5GymError, match="shorter than one step"):
        _online_env(horizon_s=0.5).reset(seed=0)
    with pytest.raises(H5GymError, match="must divide the control rate"):
        _online_env(rate_hz=30.0).reset(seed=0)
    with pytest.raises(H5GymError, match="unknown gain"):
        make_controller("online", horizon=1.6)
    with pytest.raises(H5GymError, match="swing_lead must be positive"):
        make_controller("online", swing_lead=0.0)
    with pytest.raises(H5GymError, match="no motion plan"):
        make_controller("online").reset({"contact_names": (), "contact_size_m": np.zeros((0, 2))}, 0.005)


def test_a_replan_that_fails_keeps_the_previous_path_and_says_so() -> None:
    """A measured state no leg can follow (the COG 40 cm off) fails the replan's IK: the episode goes
    on with the previous path, and info says why."""
    env = _online_env()
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape)
    for _ in range(25):
        info = env.step(zero)[4]
    controller = env.controller
    far = dict(info)
    far["cog"] = info["cog"] + np.array([0.4, 0.0, 0.0])
    path = controller._path
    controller._replan(far)
    assert controller._path is path
    assert controller._report["replan_ok"] is False
    assert "previous path kept" in controller._report["replan_status"]


@pytest.mark.slow
def test_online_controller_walks_at_zero_action(short_walk: Path) -> None:
    """Physics: the online controller plays a walk without a fall, replanning at its rate, and its
    horizons meet the tolerance."""
    env = make_env(short_walk, controller="online")
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape)
    errors, replans = [], set()
    terminated = truncated = False
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(zero)
        errors.append(np.linalg.norm(info["zmp_measured"][:2] - info["zmp_desired"][:2]))
        replans.add(info["replan_time_s"])
        assert info["replan_ok"], info["replan_status"]
        assert info["replan_error_after_mm"] <= 1.0 + 1e-9
    assert not terminated
    assert np.sqrt(np.nanmean(np.square(errors))) < 0.015
    assert len(replans) >= int(info["time_s"] * 10) - 1


def test_video_overlay_draws_the_capture_point_and_the_coming_footholds() -> None:
    """The online controller's coming footholds are its soles where the plan lands them (none moved
    here) and reach the env's overlay with the measured capture point; drawn, the cross and the
    outlines sit at the pixels the camera projects them to, in their colours."""
    env = make_env("walk", controller="online", render_mode="rgb_array", render_width=320, render_height=240)
    zero = np.zeros(env.action_space.shape)
    env.reset(seed=0)
    for _ in range(10):
        info = env.step(zero)[4]
    base = env.unwrapped
    marks = base.overlay_marks
    assert np.allclose(marks["capture_point"], info["dcm"])
    controller = env.controller
    assert isinstance(controller, OnlineReequilibration)
    plan = controller._plan
    assert plan is not None
    names = list(plan.robot.contacts)
    coming = [s for s in controller._planned_steps if s.land_s > info["time_s"]][:2]
    assert len(marks["footholds"]) == 2
    for (corners, rgb), step in zip(marks["footholds"], coming, strict=True):
        contact = plan.robot.limbs[step.limb].end_effector
        i = round(step.land_s / plan.traj.dt)
        k = names.index(contact)
        expected = plan.robot.contacts[contact].corners(
            plan.contact_position[i, k], plan.contact_rotation[i, k]
        )
        assert np.allclose(corners, expected[:, :2], atol=1e-9)
        assert rgb == part_rgb(step.limb)
    # Drawn on a white image from above: the cross's centre and each outline's edge midpoints.
    camera = Camera(
        target_m=(0.4, 0.0, 0.0), width=320, height=240, distance_m=2.0, yaw_deg=90.0, pitch_deg=-89.0
    )
    overlay = frame_overlay(
        0.0, np.full(3, np.nan), np.full(3, np.nan), [], 0.0, "", np.array([0.4, 0.0]), marks["footholds"]
    )
    image = draw_overlay(np.full((240, 320, 3), 255, dtype=np.uint8), camera, overlay).astype(int)
    col, row = np.round(camera.project(np.array([0.4, 0.0, 0.0]))[0][0]).astype(int)
    assert np.abs(image[row, col] - CAPTURE_POINT_RGB).max() < 40
    for corners, rgb in marks["footholds"]:
        edge = 0.5 * (corners[0] + corners[1])
        col, row = np.round(camera.project(np.r_[edge, 0.0])[0][0]).astype(int)
        assert np.abs(image[row - 1 : row + 2, col - 1 : col + 2] - rgb).max(axis=2).min() < 40
    env.close()
