"""The Gymnasium environments: API checks, registration, determinism, perturbations and the physics.

The physics tests play each built-in motion whole with a zero action and print their figures (ZMP
RMS error, share of samples with the measured ZMP inside the support polygon, distance walked).
"""

from __future__ import annotations

import math
import os
from functools import partial
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from gymnasium.utils.env_checker import check_env
from short_motions import LONG_STEP, SHORT_WALK

import h5gym
from h5gym.dynamics.kinematics import frame_poses
from h5gym.envs import BUILTIN_ENVS, make_env
from h5gym.envs import cache as cache_module
from h5gym.envs import plan as plan_module
from h5gym.envs.h5_motion import H5MotionEnv
from h5gym.envs.plan import load_plan
from h5gym.errors import H5GymError
from h5gym.motion.builtin_files import builtin_motion_files
from h5gym.sim import DisplayUnavailableError, H5World, play
from h5gym.wrappers import TorsoCompliance


def run_episode(env: gym.Env, seed: int = 0) -> dict[str, np.ndarray]:
    """Zero-action episode: per-step info arrays, plus ``fell``."""
    env.reset(seed=seed)
    action = np.zeros(env.action_space.shape or (), dtype=np.float32)
    rows = []
    while True:
        _, _, terminated, truncated, info = env.step(action)
        rows.append(info)
        if terminated or truncated:
            break
    out = {
        key: np.array([r[key] for r in rows])
        for key in (
            "time_s",
            "zmp_measured",
            "zmp_desired",
            "zmp_margin_m",
            "torso_position",
            "compensation_m",
        )
    }
    out["fell"] = np.array(terminated)
    return out


def zmp_rms_mm(log: dict[str, np.ndarray]) -> float:
    err = np.linalg.norm(log["zmp_measured"][:, :2] - log["zmp_desired"][:, :2], axis=1)
    return 1000.0 * math.sqrt(float(np.nanmean(err**2)))


# --------------------------------------------------------------------------------------------------
# API


def test_registration_and_make() -> None:
    """Every id is registered on import h5gym; the compensator is on by default; registration adds
    no TimeLimit (it builds no motion): the environment truncates itself after its control steps."""
    for env_id in [*BUILTIN_ENVS, "H5Motion-v0"]:
        assert env_id in gym.registry
    env = gym.make("h5gym:H5Walk-v0")
    try:
        assert any(isinstance(w, TorsoCompliance) for w in _wrappers(env))
        assert isinstance(env.unwrapped, H5MotionEnv)
        assert env.spec is not None and env.spec.max_episode_steps is None
        assert env.unwrapped.max_episode_steps == round(env.unwrapped.plan.duration_s * 200)
    finally:
        env.close()
    bare = gym.make("H5Walk-v0", compensator=False)
    assert not any(isinstance(w, TorsoCompliance) for w in _wrappers(bare))
    bare.close()


def _wrappers(env: gym.Env) -> list[gym.Wrapper]:
    out: list[gym.Wrapper] = []
    while isinstance(env, gym.Wrapper):
        out.append(env)
        env = env.env
    return out


@pytest.mark.parametrize("compensator", [False, True])
def test_gymnasium_check_env(short_walk: Path, compensator: bool) -> None:
    env = gym.make("H5Motion-v0", motion=str(short_walk), compensator=compensator, render_mode="rgb_array")
    try:
        check_env(env.unwrapped if not compensator else env)
    finally:
        env.close()
    assert "human" not in H5MotionEnv.metadata["render_modes"] or os.environ.get("DISPLAY")


def test_sb3_check_env(short_walk: Path) -> None:
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    for env in (make_env(short_walk), make_env(short_walk, compensator=False, joint_residual=True)):
        try:
            sb3_checker.check_env(env, warn=True)
        finally:
            env.close()


@pytest.mark.slow
def test_subproc_vec_env_matches_in_process(short_walk: Path) -> None:
    """Environments in SB3's SubprocVecEnv workers play exactly as the same ones in this process."""
    vec_env = pytest.importorskip("stable_baselines3.common.vec_env")
    push = {"time_s": 0.1, "force_N": [0.0, 60.0, 0.0], "duration_s": 0.1}
    factories = [partial(make_env, short_walk), partial(make_env, short_walk, push=push)]
    sub, here = vec_env.SubprocVecEnv(factories), vec_env.DummyVecEnv(factories)
    try:
        sub.seed(3)
        here.seed(3)
        obs_sub, obs_here = sub.reset(), here.reset()
        np.testing.assert_array_equal(obs_sub, obs_here)
        zero = np.zeros((2, *sub.action_space.shape), dtype=np.float32)
        for _ in range(120):
            obs_sub, reward_sub, _, _ = sub.step(zero)
            obs_here, reward_here, _, _ = here.step(zero)
            np.testing.assert_array_equal(obs_sub, obs_here)
            # DummyVecEnv keeps rewards in float32, SubprocVecEnv as the environments return them.
            np.testing.assert_array_equal(reward_sub.astype(np.float32), reward_here)
        assert not np.array_equal(obs_sub[0], obs_sub[1])  # the push reached only the second
    finally:
        sub.close()
        here.close()


@pytest.mark.slow
def test_record_video(short_walk: Path, tmp_path: Path) -> None:
    pytest.importorskip("moviepy")
    env = gym.wrappers.RecordVideo(
        gym.make("H5Motion-v0", motion=str(short_walk), render_mode="rgb_array", control_hz=50.0),
        str(tmp_path),
        episode_trigger=lambda _: True,
        disable_logger=True,
    )
    run_episode(env)
    env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 1000


def test_human_render_without_display_is_a_clear_error(
    monkeypatch: pytest.MonkeyPatch, short_walk: Path
) -> None:
    from h5gym.envs import h5_motion

    monkeypatch.setattr(h5_motion, "_HAS_DISPLAY", False)
    with pytest.raises(DisplayUnavailableError, match="display"):
        H5MotionEnv(short_walk, render_mode="human")


def test_bad_kwargs_are_named(short_walk: Path) -> None:
    with pytest.raises(H5GymError, match="multiple of control_hz"):
        H5MotionEnv(short_walk, control_hz=300.0)
    with pytest.raises(H5GymError, match="push"):
        H5MotionEnv(short_walk, push={"time_s": 1.0})
    with pytest.raises(H5GymError, match="sensor_noise"):
        H5MotionEnv(short_walk, sensor_noise={"zmp": 0.01})


# --------------------------------------------------------------------------------------------------
# playback, determinism, perturbations


@pytest.mark.slow
def test_zero_action_is_open_loop_playback(short_walk: Path) -> None:
    """Without feed-forward, a zero action gives exactly the joint targets of sim.play: the same
    trajectory, bit for bit, on a fresh world."""
    env = H5MotionEnv(short_walk, feedforward=False)
    log = run_episode(env)
    plan = env.plan
    env.close()
    with H5World(plan.robot, scene=plan.scene) as world:
        reference = play(world, plan.traj)
    assert not log["fell"] and not reference.fell.any()
    np.testing.assert_array_equal(log["torso_position"], reference.q[1:, :3])
    # the ZMP only to rounding: numpy's reductions may round differently with memory alignment
    np.testing.assert_allclose(log["zmp_measured"], reference.zmp[1:], rtol=0, atol=1e-12)


@pytest.mark.slow
def test_episodes_are_deterministic_and_seeded(short_walk: Path) -> None:
    env = H5MotionEnv(short_walk, push_impulse_Ns=3.0, sensor_noise=0.002)
    first, second = run_episode(env, seed=5), run_episode(env, seed=5)
    other = run_episode(env, seed=6)
    env.close()
    for key in ("torso_position", "zmp_measured"):
        np.testing.assert_array_equal(first[key], second[key])
    assert not np.array_equal(first["torso_position"], other["torso_position"])


@pytest.mark.slow
def test_envs_in_one_process_do_not_interfere(short_walk: Path) -> None:
    alone = H5MotionEnv(short_walk)
    reference = run_episode(alone)
    alone.close()
    a, b = (
        H5MotionEnv(short_walk),
        H5MotionEnv(short_walk, push={"time_s": 0.1, "force_N": [0, 50, 0], "duration_s": 0.2}),
    )
    a.reset(seed=0)
    b.reset(seed=0)
    zero = np.zeros(2, np.float32)
    torso = []
    for _ in range(len(reference["torso_position"])):
        b.step(zero)
        torso.append(a.step(zero)[4]["torso_position"])
    a.close()
    b.close()
    np.testing.assert_array_equal(np.array(torso), reference["torso_position"])


def test_action_moves_the_torso_and_keeps_the_feet(short_walk: Path) -> None:
    """An action ramped smoothly to +1 along y while the robot stands moves the torso by
    action_scale_m (within the servo's error) and leaves the soles where they were. (A step of
    the action accelerates the torso so hard that the feet tip: agents should move smoothly.)"""
    env = H5MotionEnv(short_walk, action_scale_m=0.02)
    env.reset(seed=0)
    world = env.world
    assert world is not None
    soles = ["l_sole", "r_sole"]
    feet = frame_poses(env.plan.robot, world.configuration()[None], soles)[0]
    for k in range(100):  # 0.5 s of the 0.6 s standing at the start of the motion
        ramp = min(1.0, (k + 1) / 60)
        action = np.array([0.0, ramp * ramp * (3 - 2 * ramp)], np.float32)
        _, _, _, _, info = env.step(action)
    offset = info["torso_position"] - info["torso_position_desired"]
    assert offset[1] == pytest.approx(0.02, abs=0.003)
    assert abs(offset[0]) < 0.003
    np.testing.assert_allclose(
        frame_poses(env.plan.robot, world.configuration()[None], soles)[0], feet, atol=2e-3
    )
    assert info["reward_action"] == pytest.approx(-env.ctrl_cost_weight * 1.0)
    env.close()


def test_perturbations_change_the_world(tmp_path: Path) -> None:
    """Link masses are drawn per seed; the early-touchdown box lies under a clean touchdown only."""
    short = tmp_path / "short.yaml"
    short.write_text(yaml.safe_dump(SHORT_WALK))
    # both feet of the short walk land near where they stood: no clean touchdown
    assert H5MotionEnv(short, floor_height_error_m=0.01).touchdown_boxes == ()
    long_step = tmp_path / "long_step.yaml"
    long_step.write_text(yaml.safe_dump(LONG_STEP))
    env = H5MotionEnv(long_step, link_mass_error=0.1, floor_height_error_m=0.01)
    assert [b.position[:2] for b in env.touchdown_boxes] == [
        pytest.approx((0.26, 0.09), abs=1e-9),
        pytest.approx((0.26, -0.09), abs=1e-9),
    ]
    masses = set()
    for seed in range(3):
        env.reset(seed=seed)
        assert env.world is not None
        masses.add(round(env.world.mass, 9))
        assert abs(env.world.mass / env.plan.robot.mass - 1.0) < 0.1
        box = env.episode.box
        assert box is not None and box.size[2] == 0.01
    assert len(masses) == 3  # a new draw per seed
    env.close()


def test_trajectory_files_and_the_disk_cache(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, short_walk: Path
) -> None:
    """A motion is generated once: the second load (memo cleared) reads the cache, not the generator;
    a trajectory file plays as it is."""
    monkeypatch.setenv(cache_module.CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.setattr(plan_module, "_MEMO", {})
    assert load_plan(short_walk, equilibrate=False).equilibrated is False
    first = load_plan(short_walk)
    assert first.equilibrated
    cached = list((tmp_path / "cache").glob("*.npz"))
    assert len(cached) == 2  # the input and the equilibrated motion
    monkeypatch.setattr(plan_module, "_MEMO", {})

    def no_generation(*args: object, **kwargs: object) -> None:
        raise AssertionError("generated again despite the cache")

    monkeypatch.setattr(plan_module, "generate", no_generation)
    second = load_plan(short_walk)
    np.testing.assert_array_equal(first.traj.q, second.traj.q)
    from_file = load_plan(str(next(f for f in cached if load_plan(str(f)).equilibrated)))
    np.testing.assert_array_equal(from_file.traj.q, first.traj.q)


def test_feedforward_carries_the_body_on_the_stance_leg() -> None:
    """In single support the stance knee's feed-forward torque carries the body, the swing knee's
    only the swinging shank and foot."""
    plan = load_plan("walk")
    assert plan.torque_ff.shape == plan.joints.shape
    i = int(np.flatnonzero(plan.traj.contacts.sum(axis=1) == 1)[50])
    stance = (
        "l_knee_pitch"
        if plan.traj.contacts[i, list(plan.traj.contact_names).index("l_sole")]
        else "r_knee_pitch"
    )
    swing = "r_knee_pitch" if stance == "l_knee_pitch" else "l_knee_pitch"
    names = plan.robot.joint_names
    assert abs(plan.torque_ff[i, names.index(stance)]) > 5 * abs(plan.torque_ff[i, names.index(swing)])


# --------------------------------------------------------------------------------------------------
# physics


@pytest.mark.parametrize("env_id", list(BUILTIN_ENVS))
@pytest.mark.slow
def test_builtin_motion_plays_without_falling(env_id: str) -> None:
    assert BUILTIN_ENVS[env_id] in builtin_motion_files(), (
        f"built-in motion file {BUILTIN_ENVS[env_id]} missing"
    )
    env = gym.make(env_id)
    base = env.unwrapped
    assert isinstance(base, H5MotionEnv)
    log = run_episode(env)
    plan = base.plan
    env.close()
    inside = float(np.mean(log["zmp_margin_m"] > 0.0))
    rms = zmp_rms_mm(log)
    walked = float(log["torso_position"][-1, 0] - plan.torso[0, 0])
    print(
        f"\n{env_id}: fell={bool(log['fell'])}, ZMP RMS {rms:.1f} mm, inside {100 * inside:.1f} %, "
        f"torso travel x {walked:.3f} m of {plan.torso[-1, 0] - plan.torso[0, 0]:.3f} m"
    )
    assert not log["fell"], f"{env_id} fell at t = {log['time_s'][-1]:.2f} s"
    assert len(log["time_s"]) == base.max_episode_steps
    assert inside >= 0.95
    if env_id == "H5Walk-v0":
        assert walked >= 0.9 * plan.distance_m
        assert rms <= 15.0


@pytest.mark.slow
def test_raw_input_played_at_speed_is_far_worse() -> None:
    """The statically stable input, played at speed, misses the desired ZMP by far more (or falls)."""
    logs = {}
    for equilibrate in (True, False):
        env = gym.make("H5Walk-v0", equilibrate=equilibrate, compensator=False)
        logs[equilibrate] = run_episode(env)
        env.close()
    eq, raw = zmp_rms_mm(logs[True]), zmp_rms_mm(logs[False])
    print(
        f"\nwalk, no compensator: equilibrated ZMP RMS {eq:.1f} mm; raw input {raw:.1f} mm, "
        f"fell={bool(logs[False]['fell'])}"
    )
    assert not logs[True]["fell"]
    assert logs[False]["fell"] or raw > 3.0 * eq


def test_h5gym_exports_the_registration() -> None:
    assert callable(h5gym.envs.register_envs)
