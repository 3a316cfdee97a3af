"""The built-in motions (``motions/*.yaml``, plugins of ``h5gym_plugins``): what every input motion owes.

Each motion file is loaded and built by its plugin as the CLI does, then checked for the contract of
:class:`~h5gym.motion.plugin.MotionPlugin`: inverse kinematics within the joint limits, end
effectors where the trajectory puts them and contacts that do not slide, static stability at every
sample (COG over the desired ZMP, inside the support polygon of the active contacts), C2-smooth
paths, a desired ZMP on the support plane of the moment, and an equilibration that reaches a mean
multibody ZMP error of 1 mm. Then the facts of each motion: the walk advances, the step down ends on
the floor past its platform's edge, the stand-up is carried by the hands on a slanted plane.

Static stability: with the body at rest the contact forces are vertical, so a posture is statically
stable when the vertical through the COG meets the convex hull of the active contact patches'
corners projected vertically (for contacts on one plane: the support polygon; for contacts on
several planes, e.g. soles and palms, the same hull projected along gravity onto their slanted plane).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from h5gym.dynamics.kinematics import frame_poses
from h5gym.dynamics.robot import Robot
from h5gym.dynamics.support import zmp_margin_on_floor
from h5gym.dynamics.wbt import WholeBodyTrajectory
from h5gym.dynamics.zmp import cog_positions
from h5gym.equilibrium.generator import EquilibrationResult, equilibrate
from h5gym.motion.authoring import contact_plane, smoothstep
from h5gym.motion.loader import LoadedMotion, load_motion
from h5gym.motion.registry import build_motion, get_plugin

MOTIONS_DIR = Path(__file__).resolve().parents[1] / "motions"
#: Motion name -> plugin class name in ``h5gym_plugins.<name>``.
PLUGIN_CLASSES = {"walk": "Walk", "step_down": "StepDown", "squat": "Squat", "stand_up_arms": "StandUpArms"}
MOTIONS = list(PLUGIN_CLASSES)
#: Smallest distance of the COG inside the support polygon, m.
MIN_MARGIN_M = 0.01
#: Largest third time difference over Δt³ of any path (m/s³ for positions), and its largest growth when Δt
#: halves: a C2 path's stays (its jerk is bounded), a path with an acceleration jump doubles.
JERK_LIMIT = 5000.0
JERK_GROWTH = 1.4
#: Joint-limit and pose tolerances, rad and m.
LIMIT_TOL = 1e-9
POSE_TOL_M = 1e-6


@dataclass(frozen=True)
class Built:
    """A built-in motion: its file, its input trajectory (at the file's Δt and at Δt/2), equilibration.

    Attributes:
        loaded: the loaded motion file.
        wbt: the plugin's trajectory at the file's Δt.
        fine: the same at Δt / 2.
        q: generalized positions of ``wbt``.
        cog: COG of ``wbt``, world, m, (T, 3).
        result: ``equilibrate`` with the file's gain and tolerance.
    """

    loaded: LoadedMotion
    wbt: WholeBodyTrajectory
    fine: WholeBodyTrajectory
    q: np.ndarray
    cog: np.ndarray
    result: EquilibrationResult


@cache
def built_motion(name: str) -> Built:
    """Build and equilibrate ``motions/<name>.yaml`` once per test session."""
    loaded = load_motion(MOTIONS_DIR / f"{name}.yaml")
    wbt = build_motion(loaded)
    fine = build_motion(loaded, 0.5 * loaded.generator.dt)
    q = wbt.configurations()
    result = equilibrate(wbt, gain=loaded.generator.gain, tol_mm=loaded.generator.tol_mm, progress=False)
    return Built(loaded, wbt, fine, q, cog_positions(wbt.robot, q), result)


@pytest.fixture(params=MOTIONS)
def built(request: pytest.FixtureRequest) -> Built:
    """Each built-in motion in turn."""
    return built_motion(request.param)


def contact_corners(wbt: WholeBodyTrajectory) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Contact names, their patches' world corners (T, k, 4, 3) along the trajectory, activity (T, k)."""
    robot = wbt.robot
    names = list(wbt.contacts)
    corners = np.stack(
        [robot.contacts[n].corners(*_pose(wbt, n)) for n in names],
        axis=1,
    )
    return names, corners, np.stack([wbt.contacts[n] for n in names], axis=1)


def _pose(wbt: WholeBodyTrajectory, contact: str) -> tuple[np.ndarray, np.ndarray]:
    ee = wbt.end_effectors[wbt.robot.contacts[contact].limb]
    return ee.position, ee.rotation


def static_margin(wbt: WholeBodyTrajectory, cog: np.ndarray) -> np.ndarray:
    """Distance, m, (T,), of the COG's vertical inside the hull of the active contacts' corners (< 0: out)."""
    _, corners, active = contact_corners(wbt)
    return zmp_margin_on_floor(cog, corners, active)


def max_jerk(x: np.ndarray, dt: float) -> float:
    """max |third difference| / Δt³ of a sampled path (T, ...)."""
    flat = x.reshape(len(x), -1)
    return float(np.abs(np.diff(flat, 3, axis=0)).max() / dt**3)


def is_c2(coarse: np.ndarray, fine: np.ndarray, dt: float) -> bool:
    """Whether a path sampled every Δt (``coarse``) and Δt/2 (``fine``) has a bounded jerk (not ~ 1/Δt)."""
    j, j_fine = max_jerk(coarse, dt), max_jerk(fine, 0.5 * dt)
    return j < JERK_LIMIT and j_fine < JERK_GROWTH * j + 1.0


def paths(wbt: WholeBodyTrajectory) -> dict[str, np.ndarray]:
    """Every authored path of a trajectory by name: torso pose, end-effector poses, desired ZMP, normal."""
    out = {
        "torso_pos": wbt.torso_pos,
        "torso_rot": wbt.torso_rot,
        "zmp_ref": wbt.zmp_ref,
        "support_normal": wbt.support_normal,
    }
    for name, ee in wbt.end_effectors.items():
        out[f"{name}.position"] = ee.position
        out[f"{name}.rotation"] = ee.rotation
    return out


def check_joint_limits(robot: Robot, q: np.ndarray) -> None:
    for limb in robot.limbs.values():
        angles = q[:, limb.q_index]
        assert np.all(angles >= limb.lower - LIMIT_TOL), f"{limb.name} below its joint limits"
        assert np.all(angles <= limb.upper + LIMIT_TOL), f"{limb.name} above its joint limits"


def check_end_effectors(wbt: WholeBodyTrajectory, q: np.ndarray, stride: int = 10) -> None:
    """The end-effector frames of ``q`` are at the trajectory's poses (every ``stride``-th sample)."""
    robot = wbt.robot
    limbs = list(wbt.end_effectors)
    pos, rot = frame_poses(robot, q[::stride], [robot.limbs[n].end_effector for n in limbs])
    for k, name in enumerate(limbs):
        ee = wbt.end_effectors[name]
        np.testing.assert_allclose(pos[:, k], ee.position[::stride], atol=POSE_TOL_M, err_msg=name)
        np.testing.assert_allclose(rot[:, k], ee.rotation[::stride], atol=POSE_TOL_M, err_msg=name)


@pytest.mark.parametrize("name", MOTIONS)
def test_plugin_is_discovered_by_entry_point(name: str) -> None:
    expected = getattr(importlib.import_module(f"h5gym_plugins.{name}"), PLUGIN_CLASSES[name])
    assert get_plugin(name) is expected
    assert expected.name == name


def test_builtin_motion_files_are_the_motions_folder_and_keep_their_old_names() -> None:
    import h5gym.motions
    from h5gym.errors import MotionSpecError
    from h5gym.motion.builtin_files import builtin_motion_files, motion_file_path

    files = builtin_motion_files()
    assert {n: p.read_bytes() for n, p in files.items()} == {
        p.stem: p.read_bytes() for p in MOTIONS_DIR.glob("*.yaml")
    }
    assert set(MOTIONS) <= set(files)
    assert motion_file_path("walk") == files["walk"]
    assert motion_file_path(MOTIONS_DIR / "squat.yaml") == MOTIONS_DIR / "squat.yaml"
    with pytest.raises(MotionSpecError, match=r"no motion file 'wlak'.*walk"):
        motion_file_path("wlak")
    assert h5gym.motions.builtin_motions is builtin_motion_files
    assert h5gym.motions.motion_path is motion_file_path


def test_ik_within_joint_limits_and_on_target(built: Built) -> None:
    for wbt, q in ((built.wbt, built.q), (built.result.wbt, built.result.q)):
        check_joint_limits(wbt.robot, q)
        check_end_effectors(wbt, q)


def test_contacts_do_not_slide(built: Built) -> None:
    for name, active in built.wbt.contacts.items():
        position, rotation = _pose(built.wbt, name)
        edges = np.flatnonzero(np.diff(active.astype(int))) + 1
        for run in np.split(np.arange(len(active)), edges):
            if active[run[0]]:
                assert np.ptp(position[run], axis=0).max() < 1e-12, f"{name} slides while supporting"
                assert np.ptp(rotation[run], axis=0).max() < 1e-12, f"{name} turns while supporting"


def test_statically_stable(built: Built) -> None:
    wbt = built.wbt
    np.testing.assert_allclose(built.cog[:, :2], wbt.zmp_ref[:, :2], atol=1e-6)
    margin = static_margin(wbt, built.cog)
    worst = int(np.argmin(margin))
    assert margin[worst] > MIN_MARGIN_M, (
        f"COG {margin[worst]:.4f} m inside the support at t = {wbt.t[worst]:.3f} s"
    )


def test_paths_are_c2(built: Built) -> None:
    dt = built.wbt.dt
    coarse, fine = paths(built.wbt), paths(built.fine)
    for key in coarse:
        assert is_c2(coarse[key], fine[key], dt), (
            f"{key}: jerk {max_jerk(coarse[key], dt):.0f} at Δt, {max_jerk(fine[key], 0.5 * dt):.0f} at Δt/2"
        )


def test_c2_check_rejects_an_acceleration_jump() -> None:
    def blend(dt: float, profile: Any) -> np.ndarray:
        t = np.arange(0.0, 3.0 + dt / 2, dt)
        return 0.2 * profile(np.clip(t - 1.0, 0.0, 1.0))

    def cubic(tau: np.ndarray) -> np.ndarray:
        return tau * tau * (3.0 - 2.0 * tau)

    dt = 0.005
    assert is_c2(blend(dt, smoothstep), blend(0.5 * dt, smoothstep), dt)
    assert not is_c2(blend(dt, cubic), blend(0.5 * dt, cubic), dt)


def test_desired_zmp_on_the_support_plane(built: Built) -> None:
    """zmp_ref lies on the plane of the active contacts, its normal that plane's, most of the time.

    The exceptions are the turns of the support plane, when the normal blends from one plane to the
    next while the ZMP rests on both (both are C2 paths: ``test_paths_are_c2``).
    """
    wbt = built.wbt
    names, _, active = contact_corners(wbt)
    on_plane = []
    for i in range(0, len(wbt), 10):
        poses = {
            n: (_pose(wbt, n)[0][i], _pose(wbt, n)[1][i]) for n, a in zip(names, active[i], strict=True) if a
        }
        origin, normal = contact_plane(wbt.robot, poses)
        if np.allclose(wbt.support_normal[i], normal, atol=1e-6):
            assert abs(normal @ (wbt.zmp_ref[i] - origin)) < 1e-9, f"zmp_ref off its plane at t = {wbt.t[i]}"
            on_plane.append(i)
    assert len(on_plane) >= 0.8 * len(range(0, len(wbt), 10))


def test_equilibration_reaches_1_mm(built: Built) -> None:
    result = built.result
    assert result.stop_reason == "tolerance", result.error_history_mm
    assert result.final_error_mm <= 1.0
    assert result.error_history_mm[0] > result.final_error_mm


def test_walk_moves_forward() -> None:
    wbt = built_motion("walk").wbt
    assert all(ee.position[-1, 0] >= 0.8 for ee in wbt.end_effectors.values())
    assert wbt.torso_pos[-1, 0] - wbt.torso_pos[0, 0] >= 0.8


def test_step_down_leaves_the_platform_for_the_floor() -> None:
    built = built_motion("step_down")
    wbt, scene = built.wbt, built.loaded.scene
    platforms = [box for box in scene if box.name == "platform"]
    assert len(platforms) == 1
    box = platforms[0]
    height = built.loaded.params.platform_height  # type: ignore[attr-defined]
    assert box.top == pytest.approx(height)
    edge = box.position[0] + 0.5 * box.size[0]
    _, corners, active = contact_corners(wbt)
    # Starts standing on the platform, ends on the floor past the edge, both feet supporting.
    assert np.allclose(corners[0, ..., 2], height) and active[0].all()
    assert np.allclose(corners[-1, ..., 2], 0.0) and active[-1].all()
    assert corners[-1, ..., 0].min() > edge
    assert wbt.zmp_ref[0, 2] == pytest.approx(height) and wbt.zmp_ref[-1, 2] == pytest.approx(0.0)
    # No sole corner ever inside the platform.
    lo = np.array(box.position) - 0.5 * np.array(box.size)
    hi = np.array(box.position) + 0.5 * np.array(box.size)
    inside = np.all((corners > lo + 1e-9) & (corners < hi - 1e-9), axis=-1)
    assert not inside.any(), (
        f"a sole enters the platform at t = {wbt.t[np.argmax(inside.any(axis=(1, 2)))]:.3f} s"
    )
    # A double support with one sole up and one down: ZMP on the slanted plane through both.
    sole_z = corners[..., 0, 2]
    mixed = active.all(axis=1) & (np.abs(sole_z[:, 0] - sole_z[:, 1]) > 0.5 * height)
    assert mixed.any()
    assert np.all(wbt.support_normal[mixed, 2] < 1.0 - 1e-4)
    centres = corners[mixed].mean(axis=2)  # (M, 2, 3)
    for c in range(2):
        np.testing.assert_allclose(
            np.einsum("ti,ti->t", wbt.support_normal[mixed], wbt.zmp_ref[mixed] - centres[:, c]),
            0.0,
            atol=1e-9,
        )


def test_stand_up_is_carried_by_the_hands_on_a_slanted_plane() -> None:
    built = built_motion("stand_up_arms")
    wbt, scene = built.wbt, built.loaded.scene
    seat = next(box for box in scene if box.name == "seat")
    robot = wbt.robot
    palms = [robot.limbs[arm].end_effector for arm in ("left_arm", "right_arm")]
    soles = [robot.limbs[leg].end_effector for leg in ("left_leg", "right_leg")]
    for palm in palms:
        on = wbt.contacts[palm]
        assert on[0] and not on[-1] and 0.2 < on.mean() < 0.8
        position, rotation = _pose(wbt, palm)
        np.testing.assert_allclose(position[on, 2], seat.top)
        np.testing.assert_allclose(rotation[on][:, :, 2], np.tile([0.0, 0.0, 1.0], (on.sum(), 1)), atol=1e-12)
        assert np.all(position[~on, 2] > seat.top)
    hands_on = wbt.contacts[palms[0]]
    tilt = np.degrees(np.arccos(wbt.support_normal[:, 2]))
    assert np.all(tilt[: int(0.8 * np.argmin(hands_on))] > 10.0)
    assert tilt[-1] == pytest.approx(0.0)
    # At the start the feet alone cannot carry the body; feet and hands together can.
    names, corners, _ = contact_corners(wbt)
    feet_only = np.array([[n in soles for n in names]])
    margin_feet = zmp_margin_on_floor(built.cog[:1], corners[:1], feet_only)
    assert margin_feet[0] < 0.0 < static_margin(wbt, built.cog)[0]
    # Ends standing upright at the robot's standing height.
    np.testing.assert_allclose(wbt.torso_rot[-1], np.eye(3), atol=1e-12)
    assert wbt.torso_pos[-1, 2] == pytest.approx(robot.standing_torso_height)


#: Parameters that fit the second humanoid (longer legs, nearly straight when standing; longer soles).
SECOND_HUMANOID_PARAMS: dict[str, dict[str, Any]] = {
    "walk": {"torso_height": 0.9},
    "step_down": {"torso_height": 0.9, "down_step_length": 0.32},
    "squat": {},
    "stand_up_arms": {},
}


@pytest.mark.parametrize("name", MOTIONS)
def test_plugins_need_no_h5_names(name: str, second_humanoid: Robot) -> None:
    plugin = get_plugin(name)()
    params = plugin.Params(**SECOND_HUMANOID_PARAMS[name])
    wbt = plugin.build(params, second_humanoid, plugin.default_scene(params), 0.005)
    q = wbt.configurations()
    check_joint_limits(second_humanoid, q)
    assert static_margin(wbt, cog_positions(second_humanoid, q)).min() > MIN_MARGIN_M
    result = equilibrate(wbt, progress=False)
    assert result.stop_reason == "tolerance"


def test_unreachable_squat_names_the_file_and_the_parameters(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """IK out of reach while building: the message names the motion file and the pose parameters."""
    from dataclasses import replace

    from h5gym.cli import main
    from h5gym.errors import InfeasibleMotionError

    squat = MOTIONS_DIR / "squat.yaml"
    loaded = load_motion(squat)
    too_deep = replace(loaded, params=loaded.params.model_copy(update={"depth": 0.28}))  # past the schema
    with pytest.raises(InfeasibleMotionError) as info:
        build_motion(too_deep)
    message = str(info.value)
    assert message.startswith(f"{squat}: squat depth=0.28: limb left_leg, t = ")
    assert message.endswith(
        "(parameters that set this pose: step_length, step_width, step_height, depth, torso_height)"
    )
    assert info.value.limb == "left_leg" and info.value.time_s is not None
    # The same through `h5gym validate`, with values the schema accepts (a lower torso, as deep).
    code = main(["validate", str(squat), "--set", "depth=0.2", "--set", "torso_height=0.69"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert f"{squat}: squat depth=0.2 torso_height=0.69: limb " in err and "depth, torso_height)" in err
