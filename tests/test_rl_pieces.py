"""The RL residual's pieces of issue 15: action spaces by name, the balance observation, the
randomization per episode, several motions, the base controller a policy records and the refusals.

A tiny training run (PPO, 128 steps) gives a policy for the refusal tests; it needs
stable-baselines3 (``make setup-rl``) and is skipped without it.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from h5gym.errors import EnvConfigError, H5GymError
from h5gym.rl import (
    BalanceObservation,
    MultiMotionEnv,
    PerturbationRandomizer,
    Randomization,
    make_residual_env,
)
from h5gym.rl.observation import BALANCE_OBSERVATION, ContactSchedule
from h5gym.rl.policy import base_of, policy_base

ROOT = Path(__file__).resolve().parents[1]


def _distal(env: gym.Env, limb: str, kind: str) -> int:  # type: ignore[type-arg]
    """Column of a leg's distal pitch or roll joint in the robot's joint order."""
    robot = env.unwrapped.plan.robot  # type: ignore[attr-defined]
    joints = robot.limbs[limb].joints
    name = joints[-2] if kind == "pitch" else joints[-1]
    return list(robot.joint_names).index(name)


def test_default_action_space_is_unchanged_and_names_are_checked() -> None:
    """``actions`` defaults to the torso's 2 entries; the other names add 4 (feet) or 2 (step); an
    unknown name is an EnvConfigError naming the field."""
    shapes = {a: gym.make("H5Walk-v0", actions=a).action_space.shape for a in ("torso", "torso+feet")}
    assert gym.make("H5Walk-v0").action_space.shape == (2,) == shapes["torso"]
    assert shapes["torso+feet"] == (6,)
    assert gym.make("H5Walk-v0", controller="online", actions="torso+step").action_space.shape == (4,)
    with pytest.raises(EnvConfigError, match="actions"):
        gym.make("H5Walk-v0", actions="torso+hands")
    with pytest.raises(H5GymError, match="controller 'dcm' cannot"):
        gym.make("H5Walk-v0", controller="dcm", actions="torso+step")


def test_feet_action_tilts_each_sole_by_its_scale() -> None:
    """A left-pitch action of 1 adds ``foot_action_rad`` to the left leg's distal pitch joint target
    (and nothing to the right leg's); the right-roll entry moves the right distal roll joint."""
    env = gym.make("H5Walk-v0", controller=None, actions="torso+feet", foot_action_rad=0.04)
    base = env.unwrapped
    env.reset(seed=0)
    env.step(np.zeros(6, np.float32))
    zero = base._correction.copy()  # type: ignore[attr-defined]
    env.reset(seed=0)
    env.step(np.array([0, 0, 1, 0, 0, -0.5], np.float32))
    change = base._correction - zero  # type: ignore[attr-defined]
    assert change[_distal(env, "left_leg", "pitch")] == pytest.approx(0.04, abs=1e-9)
    assert change[_distal(env, "right_leg", "roll")] == pytest.approx(-0.02, abs=1e-9)
    assert change[_distal(env, "right_leg", "pitch")] == pytest.approx(0.0, abs=1e-12)
    env.close()


def test_step_action_moves_the_next_foothold_within_the_bounds() -> None:
    """With the online controller, a constant step request moves the next foothold once by the
    request (scaled by ``step_action_m``), clipped to the controller's ``max_step_shift_m``."""
    env = gym.make(
        "H5Walk-v0",
        controller="online",
        controller_gains={"max_step_shift_m": 0.03},
        actions="torso+step",
        step_action_m=0.05,
    )
    env.reset(seed=0)
    info: dict = {}  # type: ignore[type-arg]
    for _ in range(40):
        _, _, _, _, info = env.step(np.array([0, 0, 1.0, 0.2], np.float32))
    assert info["footholds_moved"] == 1
    assert np.allclose(info["foothold_shift_m"], [0.03, 0.01])  # x clipped from 0.05, y 0.2 * 0.05
    assert np.allclose(info["step_request_m"], [0.05, 0.01])
    env.close()


def test_contact_schedule_phase_and_time_to_touchdown() -> None:
    """On a hand-made schedule (Δt 0.1 s): phase counts through each interval, the time to the next
    touchdown counts down to it and is capped after the last one."""
    loaded = np.array([[1, 1], [1, 0], [1, 0], [1, 0], [1, 1], [1, 1]], dtype=bool)
    limbs = ("left_leg", "left_arm", "right_leg", "right_arm")
    flags = np.zeros((6, 4), dtype=bool)
    flags[:, 0], flags[:, 2] = loaded[:, 0], loaded[:, 1]
    s = ContactSchedule.of(flags, limbs, 0.1)
    assert s.loaded.tolist() == loaded.tolist()
    assert np.allclose(s.phase[:, 1], [0, 0, 1 / 3, 2 / 3, 0, 0.5])
    assert np.allclose(s.phase[:, 0], np.arange(6) / 6)
    assert np.allclose(s.to_touchdown_s, [0.4, 0.3, 0.2, 0.1, 1.0, 1.0])
    with pytest.raises(H5GymError, match="no contact on right_leg"):
        ContactSchedule.of(flags[:, :2], limbs[:2], 0.1)


def test_balance_observation_measures_the_dcm_against_the_support() -> None:
    """At the settled start the DCM is inside the double support (positive margin, under the
    hull's vertex mean within a few cm), the soles are loaded and the walk's one-hot is set."""
    env = make_residual_env("H5Walk-v0")
    obs, _ = env.reset(seed=0)
    extra = dict(zip(BALANCE_OBSERVATION, obs[-len(BALANCE_OBSERVATION) :], strict=True))
    assert 0.03 < extra["dcm_support_margin_m"] <= 0.2
    assert abs(extra["dcm_minus_support_centre_x_m"]) < 0.03
    assert extra["left_sole_loaded"] == extra["right_sole_loaded"] == 1.0
    assert extra["motion_walk"] == 1.0 and extra["motion_squat"] == 0.0
    assert 0.0 < extra["time_to_touchdown_s"] <= 1.0
    assert isinstance(env, BalanceObservation)
    env.close()


def test_randomization_ranges_are_checked_at_construction() -> None:
    """An empty or inverted range, a probability outside [0, 1] or an unknown field is one line
    naming the field."""
    for kwargs, field in (
        ({"floor_friction": (1.2, 0.5)}, "floor_friction"),
        ({"push_impulse_Ns": (10.0, 5.0)}, "push_impulse_Ns"),
        ({"actuation_delay_steps": (2, 1)}, "actuation_delay_steps"),
        ({"actuation_delay_steps": (0, 1.5)}, "actuation_delay_steps"),
        ({"sensor_noise_scale": (0.0,)}, "sensor_noise_scale"),
        ({"push_probability": 1.5}, "push_probability"),
        ({"floor_friction": (0.0, 1.0)}, "floor_friction"),
    ):
        with pytest.raises(H5GymError, match=field) as err:
            Randomization(**kwargs)  # type: ignore[arg-type]
        assert "\n" not in str(err.value)
    with pytest.raises(H5GymError, match="unknown field push_impluse"):
        Randomization.from_dict({"push_impluse": 3})
    assert Randomization.from_dict(Randomization().to_dict()) == Randomization()


def test_randomization_reaches_the_episode_and_is_seeded() -> None:
    """Friction, noise, masses, delay and push come from the seed, are reported in info and reach
    the environment's episode; each switch off gives its neutral value."""
    r = Randomization(push_probability=1.0, push_impulse_Ns=(5.0, 8.0), push_curriculum=False)
    env = PerturbationRandomizer(gym.make("H5Walk-v0", controller=None), r)
    draws = [env.reset(seed=s)[1]["randomization"] for s in (4, 5, 4)]
    assert draws[0] == draws[2] and draws[0] != draws[1]
    d, episode = draws[2], env.unwrapped.episode  # type: ignore[attr-defined]
    assert 0.5 <= d["floor_friction"] <= 1.2 and episode.friction == d["floor_friction"]
    assert episode.noise.zmp_m == pytest.approx(0.005 * d["sensor_noise_scale"])
    assert 0.9 <= d["link_mass_factor_min"] <= d["link_mass_factor_max"] <= 1.1
    assert d["actuation_delay_steps"] in (0, 1, 2)
    assert episode.pushes[0].duration_s == d["push_duration_s"]
    assert np.linalg.norm(episode.pushes[0].force_N) * d["push_duration_s"] == pytest.approx(
        d["push_impulse_Ns"]
    )
    off = Randomization(
        push_probability=0.0,
        floor_probability=0.0,
        floor_friction=None,
        link_mass_error=None,
        sensor_noise_scale=None,
        actuation_delay_steps=None,
    )
    quiet = PerturbationRandomizer(gym.make("H5Walk-v0", controller=None), off)
    d = quiet.reset(seed=4)[1]["randomization"]
    assert d["push_impulse_Ns"] == 0 and d["actuation_delay_steps"] == 0 and math.isnan(d["floor_friction"])
    assert quiet.unwrapped.episode.friction is None and quiet.unwrapped.episode.mass == 1.0  # type: ignore[attr-defined]
    env.close()
    quiet.close()


def test_actuation_delay_holds_the_action_back() -> None:
    """With a delay of 2 control steps the torso offset of an action appears two steps later."""
    r = Randomization(
        push_probability=0.0,
        floor_probability=0.0,
        floor_friction=None,
        link_mass_error=None,
        sensor_noise_scale=None,
        actuation_delay_steps=(2, 2),
    )
    env = PerturbationRandomizer(gym.make("H5Walk-v0", controller=None), r)
    env.reset(seed=0)
    offsets = [env.step(np.ones(2, np.float32))[4]["torso_offset_m"][0] for _ in range(4)]
    assert offsets[0] == offsets[1] == 0.0 and offsets[2] == offsets[3] == pytest.approx(0.03)
    env.close()


def test_curriculum_widens_with_the_success_rate() -> None:
    """The high end grows by a step after a window at the success rate, not after a failing one,
    and stops at the range's top."""
    r = Randomization(
        push_probability=1.0,
        push_impulse_Ns=(4.0, 15.0),
        curriculum_start_Ns=10.0,
        curriculum_step_Ns=3.0,
        curriculum_window=4,
    )
    env = PerturbationRandomizer(gym.make("H5Walk-v0", controller=None), r)
    assert env.push_high_Ns == 10.0
    for outcome in (True, True, True, False):  # 75 % >= curriculum_success
        env._record(outcome)
    assert env.push_high_Ns == 13.0
    for outcome in (True, False, False, False):
        env._record(outcome)
    assert env.push_high_Ns == 13.0
    for _ in range(8):
        env._record(True)
    assert env.push_high_Ns == 15.0
    assert 4.0 <= env.draw()["push_impulse_Ns"] <= 15.0
    env.close()


def test_multi_motion_env_draws_the_motion_from_the_seed() -> None:
    """The motion is a function of the seed, ``options["motion"]`` chooses it, and the one-hot of the
    observation names it."""
    env = make_residual_env(["H5Walk-v0", "H5Squat-v0"], controller=None)
    assert isinstance(env.unwrapped, MultiMotionEnv)
    names = [env.reset(seed=s)[1]["motion"] for s in range(6)]
    assert set(names) == {"walk", "squat"} and names == [env.reset(seed=s)[1]["motion"] for s in range(6)]
    obs, info = env.reset(seed=0, options={"motion": "squat"})
    onehot = dict(zip(BALANCE_OBSERVATION, obs[-len(BALANCE_OBSERVATION) :], strict=True))
    assert info["motion"] == "squat" and onehot["motion_squat"] == 1.0 and onehot["motion_walk"] == 0.0
    with pytest.raises(H5GymError, match="no motion 'run'"):
        env.reset(options={"motion": "run"})
    env.close()


def test_base_of_records_the_controller_and_every_gain() -> None:
    """The base under the residual's stack is named with all its gains; bare playback is 'none'."""
    base = base_of(make_residual_env("H5Walk-v0", controller="dcm", controller_gains={"k_p": 2.0}))
    assert base["controller"] == "dcm" and base["gains"]["k_p"] == 2.0 and "force_gain" in base["gains"]
    assert base_of(make_residual_env("H5Walk-v0", controller=None)) == {"controller": "none", "gains": {}}
    assert policy_base({"env_kwargs": {"compensator_gains": {}}}) == "torso_compliance"
    assert policy_base({"env_kwargs": {"controller": None}}) == "none"


def _script(name: str, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(ROOT / "scripts" / name), *args], capture_output=True, text=True, cwd=ROOT
    )


def _one_line(run: subprocess.CompletedProcess[str]) -> str:
    lines = [
        ln
        for ln in run.stderr.splitlines()
        if ln.strip() and not ln.startswith(("argv[0]", "pybullet build"))
    ]
    assert len(lines) == 1, run.stderr
    return lines[0]


def test_train_script_refuses_bad_combinations(tmp_path: Path) -> None:
    """torso+step without the online base, and an inverted randomization range: one line, exit 2,
    nothing written."""
    out = tmp_path / "p"
    run = _script("train_residual.py", "--base", "dcm", "--actions", "torso+step", "--out", str(out))
    assert run.returncode == 2 and "needs --base online" in _one_line(run)
    run = _script("train_residual.py", "--randomization", '{"floor_friction": [1.2, 0.5]}', "--out", str(out))
    assert run.returncode == 2 and "floor_friction" in _one_line(run)
    assert not out.exists()


def test_benchmark_refuses_a_policy_of_another_base(tmp_path: Path) -> None:
    """A policy trained on the DCM stabilizer is not compared with the compensator's rows."""
    (tmp_path / "model.zip").write_bytes(b"")
    (tmp_path / "settings.json").write_text(
        json.dumps({"base": {"controller": "dcm", "gains": {}}, "env_kwargs": {}})
    )
    run = _script(
        "benchmark.py",
        "--quick",
        "--controllers",
        "compensator",
        "residual",
        "--policy",
        str(tmp_path),
        "--out",
        str(tmp_path / "o"),
    )
    assert run.returncode == 2 and "trained on base 'dcm'" in _one_line(run)
    assert not (tmp_path / "o").exists()


@pytest.fixture(scope="module")
def tiny_policy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A policy of a tiny PPO run (128 steps) on the DCM stabilizer with the feet action."""
    pytest.importorskip("stable_baselines3")
    from h5gym.rl import training

    out = tmp_path_factory.mktemp("policy")
    hyper = training.Hyperparameters(
        n_envs=1, n_steps=64, batch_size=32, n_epochs=1, eval_episodes=0, checkpoint_freq=10**6
    )
    training.train(
        training.TrainingRun(
            env_id="H5Walk-v0",
            env_kwargs={"controller": "dcm", "actions": "torso+feet"},
            randomization=Randomization(),
            out=out,
            work=out / "work",
            timesteps=128,
            hyper=hyper,
            progress_bar=False,
        )
    )
    return out


def test_tiny_training_records_its_base_and_layout(tiny_policy: Path) -> None:
    """settings.json names the base with every gain, the action space, the observation layout and a
    learning curve; the policy plays its own environment within bounds."""
    from h5gym.controllers import DcmGains
    from h5gym.rl import load_policy

    settings = json.loads((tiny_policy / "settings.json").read_text())
    assert settings["base"] == {"controller": "dcm", "gains": DcmGains().__dict__}
    assert settings["actions"] == "torso+feet" and settings["observation"]["layout"] == "balance"
    policy = load_policy(tiny_policy)
    env = policy.make_env()
    assert settings["observation"]["size"] == env.observation_space.shape[0]
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        action = policy(obs)
        assert action.shape == (6,) and np.abs(action).max() <= 1.0
        obs, *_ = env.step(action)
    env.close()


def test_policy_refuses_another_base_gains_actions_or_layout(tiny_policy: Path) -> None:
    """Each mismatch is one line naming it."""
    from h5gym.rl import load_policy

    policy = load_policy(tiny_policy)
    with pytest.raises(H5GymError, match="trained on base 'dcm', not 'torso_compliance'"):
        policy.make_env(controller="torso_compliance")
    with pytest.raises(H5GymError, match="trained with actions 'torso\\+feet', not 'torso'"):
        policy.make_env(actions="torso")
    with pytest.raises(H5GymError, match=r"k_p 3\.0 -> 4\.0"):
        policy.check(
            make_residual_env(
                "H5Walk-v0", controller="dcm", controller_gains={"k_p": 4.0}, actions="torso+feet"
            )
        )
    with pytest.raises(H5GymError, match="observation layout differs"):
        policy.check(
            make_residual_env("H5Walk-v0", controller="dcm", actions="torso+feet", observation="compensator")
        )


def test_play_policy_refuses_a_directory_without_a_policy(tmp_path: Path) -> None:
    """``h5gym play --policy DIR`` on a directory holding no policy is one line naming the file."""
    run = subprocess.run(
        [str(Path(sys.executable).parent / "h5gym"), "play", "walk", "--policy", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert run.returncode != 0 and "holds no model.zip" in _one_line(run)


@pytest.mark.parametrize("name", ["walk_dcm_feet", "multi_dcm_feet"])
def test_committed_dcm_policies_load_and_name_their_base(name: str) -> None:
    """The committed residuals on the DCM stabilizer: trained on the DcmGains defaults of their day
    (force difference gain 2e-4 in both phases, no hip strategy; today's defaults differ in that
    only), played on that base whatever today's defaults, their layout matching their environment,
    another base refused."""
    pytest.importorskip("stable_baselines3")
    from h5gym.controllers import DcmGains
    from h5gym.controllers.dcm import HIP_GAINS
    from h5gym.rl import load_policy
    from h5gym.rl.policy import base_of

    policy = load_policy(ROOT / "policies" / name)
    recorded = policy.settings["base"]["gains"]
    defaults = DcmGains().__dict__
    assert policy.base == "dcm" and recorded["force_gain"] == 2e-4
    changed = {"force_gain", "swing_force_gain", *HIP_GAINS}  # the hip strategy came later
    assert {k for k in defaults if recorded.get(k) != defaults[k]} == changed
    env = policy.make_env(engine="pybullet")
    hip_off = {**{k: defaults[k] for k in HIP_GAINS}, "hip_gain": 0.0}
    assert base_of(env)["gains"] == {**recorded, "swing_force_gain": recorded["force_gain"], **hip_off}
    obs, _ = env.reset(seed=0)
    action = policy(obs)
    assert action.shape == (6,) and np.abs(action).max() <= 1.0
    env.close()
    with pytest.raises(H5GymError, match="trained on base 'dcm'"):
        policy.make_env(controller="torso_compliance")
