"""The RL layer: the residual's wrappers, training, save/load, and the committed policy.

The wrapper tests need only Gymnasium; the others need stable-baselines3 (``make setup-rl``) and
are skipped without it.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from h5gym.rl import (
    CompensatorObservation,
    PerturbationRandomizer,
    Randomization,
    ResidualFilter,
    load_policy,
    make_residual_env,
)

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "policies" / "walk_residual"


@pytest.fixture(scope="module")
def sb3():  # type: ignore[no-untyped-def]
    """stable-baselines3, or skip."""
    return pytest.importorskip("stable_baselines3")


def test_zero_residual_plays_the_compensator() -> None:
    """With zero actions the residual's stack is the registered environment, bit for bit."""
    plain = gym.make("H5Walk-v0")
    residual = make_residual_env("H5Walk-v0")
    obs_a, _ = plain.reset(seed=3)
    obs_b, _ = residual.reset(seed=3)
    n = plain.observation_space.shape[0]
    assert np.array_equal(obs_a, obs_b[:n])
    for _ in range(40):
        obs_a, reward_a, *_ = plain.step(np.zeros(2, np.float32))
        obs_b, reward_b, *_ = residual.step(np.zeros(2, np.float32))
        assert np.array_equal(obs_a, obs_b[:n]) and reward_a == reward_b
    plain.close()
    residual.close()


def test_filter_follows_a_step_without_overshoot() -> None:
    """A constant action is reached in about 5 / ω without overshoot; the offset starts smoothly."""
    env = ResidualFilter(gym.make("H5Walk-v0", compensator=False), omega_rad_s=15.0)
    env.reset(seed=0)
    offsets = []
    for _ in range(round(1.0 / env.dt)):  # 1 s
        _, _, terminated, _, info = env.step(np.ones(2, np.float32))
        assert not terminated
        offsets.append(info["torso_offset_m"][0])
    scale = env.unwrapped.action_scale_m  # type: ignore[attr-defined]
    y = np.array(offsets) / scale
    assert y[0] < 0.01  # one step of a critically damped filter: ≈ (ω Δt)² = 0.56 %
    assert np.all(np.diff(y) >= -1e-12) and y.max() <= 1.0 + 1e-9
    assert y[round(5 / 15.0 / env.dt)] > 0.95
    env.close()


def test_observation_holds_the_next_compensation() -> None:
    """The compensator offset in the observation is the one the next step applies."""
    env = make_residual_env("H5Walk-v0", observation="compensator")
    obs, _ = env.reset(seed=0)
    k = slice(-4, -2)  # compensation_x_m, compensation_y_m (CompensatorObservation.EXTRA order)
    for _ in range(30):
        expected = obs[k].copy()
        obs, _, _, _, info = env.step(np.zeros(2, np.float32))
        assert np.allclose(info["compensation_m"], expected, atol=1e-7)
    assert np.abs(obs[k]).max() > 0  # the compensator did act
    env.close()


def test_randomizer_is_a_function_of_the_seed() -> None:
    """Same seed, same perturbations; other seeds, other perturbations; all inside the ranges."""
    r = Randomization(
        push_probability=1.0,
        push_impulse_Ns=(5.0, 10.0),
        floor_probability=1.0,
        floor_height_error_m=(0.005, 0.01),
    )
    env = PerturbationRandomizer(gym.make("H5Walk-v0", compensator=False), r)
    draws = [env.reset(seed=s)[1]["randomization"] for s in (1, 2, 1)]
    assert draws[0] == draws[2] and draws[0] != draws[1]
    duration = env.unwrapped.plan.duration_s  # type: ignore[attr-defined]
    for d in draws:
        assert 5.0 <= d["push_impulse_Ns"] <= 10.0 and 0.005 <= d["floor_height_error_m"] <= 0.01
        assert 0.0 < d["push_time_s"] < duration
    box = env.unwrapped.episode.box  # type: ignore[attr-defined]
    assert box is not None and box.size[2] == draws[2]["floor_height_error_m"]  # built for this episode
    assert Randomization.from_dict(r.to_dict()) == r
    env.close()


def _train(sb3, tmp_path: Path):  # type: ignore[no-untyped-def]
    """A few hundred PPO steps on one in-process environment; saved as a policy directory."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = VecNormalize(DummyVecEnv([lambda: make_residual_env("H5Walk-v0", Randomization())]))
    venv.seed(0)
    model = sb3.PPO(
        "MlpPolicy",
        venv,
        n_steps=64,
        batch_size=32,
        n_epochs=2,
        seed=0,
        device="cpu",
        policy_kwargs={"net_arch": [16, 16], "log_std_init": -2.3},
    )
    obs = venv.reset()
    initial, _ = model.predict(obs, deterministic=True)
    model.learn(total_timesteps=256)
    model.save(tmp_path / "model.zip")
    venv.save(str(tmp_path / "vecnormalize.pkl"))
    (tmp_path / "settings.json").write_text(json.dumps({"algo": "ppo", "env_id": "H5Walk-v0"}))
    return model, venv, initial


@pytest.mark.slow
def test_train_save_load_gives_the_same_actions(sb3, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """The loaded policy's deterministic actions equal the trained one's exactly; it starts near 0."""
    model, venv, initial = _train(sb3, tmp_path)
    assert np.abs(initial).max() < 0.05  # starts from the compensator (SB3's 0.01 action-net gain)
    venv.training = False  # keep the saved statistics while collecting observations
    raw = []
    for _ in range(16):
        venv.step(np.zeros((1, 2), np.float32))
        raw.append(venv.get_original_obs()[0])
    batch = np.array(raw, dtype=np.float32)
    expected, _ = model.predict(venv.normalize_obs(batch), deterministic=True)
    policy = load_policy(tmp_path)
    assert np.array_equal(policy(batch), expected)
    # The same through stable-baselines3's own loaders.
    from stable_baselines3.common.vec_env import VecNormalize

    loaded_norm = VecNormalize.load(str(tmp_path / "vecnormalize.pkl"), venv.venv)
    again, _ = sb3.PPO.load(tmp_path / "model.zip", device="cpu").predict(
        loaded_norm.normalize_obs(batch), deterministic=True
    )
    assert np.array_equal(again, expected)
    venv.close()


def train_script(args: list[str], expect_line: str | None = None) -> int:
    """Run scripts/train_residual.py as a program; with ``expect_line``, stderr must be that one line."""
    run = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "train_residual.py"), *args], capture_output=True, text=True
    )
    if expect_line is not None:
        lines = [line for line in run.stderr.splitlines() if "pybullet build time" not in line]
        assert len(lines) == 1 and expect_line in lines[0], run.stderr
    return run.returncode


@pytest.mark.slow
def test_train_script_writes_a_policy(sb3, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """scripts/train_residual.py end to end, tiny: model, statistics and settings, loadable."""
    out = tmp_path / "policy"
    code = train_script(
        [
            "--timesteps",
            "128",
            "--n-envs",
            "1",
            "--n-steps",
            "64",
            "--batch-size",
            "32",
            "--n-epochs",
            "1",
            "--eval-episodes",
            "0",
            "--checkpoint-freq",
            "64",
            "--out",
            str(out),
            "--work",
            str(tmp_path / "work"),
            "--no-progress-bar",
        ]
    )
    assert code == 0
    settings = json.loads((out / "settings.json").read_text())
    assert settings["timesteps"] >= 128 and settings["seed"] == 0 and settings["algo"] == "ppo"
    assert settings["env_kwargs"]["compensator_gains"] and settings["versions"]["stable_baselines3"]
    assert list((tmp_path / "work" / "checkpoints").glob("ppo_*_steps.zip"))
    assert load_policy(out).model.num_timesteps == settings["timesteps"]


@pytest.mark.slow
def test_train_script_resumes_from_a_checkpoint(sb3, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """``--resume``: the run continues from the checkpoint's step count to ``--timesteps``, not from 0,
    with the checkpoint's normalisation statistics, and keeps the interrupted run's records."""
    from h5gym.rl.training import checkpoint_statistics

    common = ["--n-envs", "1", "--n-steps", "64", "--batch-size", "32", "--n-epochs", "1"]
    common += ["--eval-episodes", "0", "--checkpoint-freq", "64", "--no-progress-bar"]
    common += ["--work", str(tmp_path / "work")]
    assert train_script([*common, "--timesteps", "128", "--out", str(tmp_path / "first")]) == 0
    first = json.loads((tmp_path / "first" / "settings.json").read_text())
    checkpoint = tmp_path / "work" / "checkpoints" / "ppo_64_steps.zip"
    statistics = checkpoint_statistics(checkpoint)
    assert statistics.is_file()
    out = tmp_path / "resumed"
    assert train_script([*common, "--timesteps", "256", "--out", str(out), "--resume", str(checkpoint)]) == 0
    settings = json.loads((out / "settings.json").read_text())
    assert settings["timesteps"] == 256
    assert [s["from_timesteps"] for s in settings["segments"]] == [0, 64]
    assert settings["initial_policy"] == first["initial_policy"]
    assert load_policy(out).model.num_timesteps == 256


def test_train_script_refuses_a_resume_it_cannot_continue(sb3, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """A missing checkpoint, missing statistics or a missing run record: one line, exit 2, nothing written."""
    from h5gym.rl.training import checkpoint_statistics

    work, out = tmp_path / "work", tmp_path / "policy"
    checkpoint = work / "checkpoints" / "ppo_64_steps.zip"
    args = ["--work", str(work), "--out", str(out), "--resume", str(checkpoint), "--no-progress-bar"]
    assert train_script(args, expect_line="no such checkpoint") == 2
    checkpoint.parent.mkdir(parents=True)
    checkpoint.write_bytes(b"")
    assert train_script(args, expect_line="ppo_vecnormalize_64_steps.pkl are missing") == 2
    checkpoint_statistics(checkpoint).write_bytes(b"")
    assert train_script(args, expect_line="run.json of the interrupted run is missing") == 2
    assert not out.exists()


def test_committed_policy_was_trained_with_the_default_compensator() -> None:
    """The residual in policies/ learnt on top of the compensator the environments apply by default:
    a policy trained against other gains would be benchmarked against the wrong base controller."""
    from h5gym.wrappers import DEFAULT_GAINS

    settings = json.loads((COMMITTED / "settings.json").read_text())
    assert settings["env_kwargs"]["compensator_gains"] == DEFAULT_GAINS


def test_committed_policy_acts_within_bounds(sb3) -> None:  # type: ignore[no-untyped-def]
    """policies/walk_residual loads and its actions on its own environment are finite and in [-1, 1]."""
    policy = load_policy(COMMITTED)
    s = policy.settings
    assert sum(f.stat().st_size for f in COMMITTED.iterdir()) < 5e6
    env = policy.make_env()
    assert s["env_kwargs"]["compensator_gains"] and policy.base == "torso_compliance"
    assert policy.model.observation_space.shape == env.observation_space.shape
    obs, _ = env.reset(seed=0)
    for _ in range(50):
        action = policy(obs)
        assert action.shape == (2,) and np.isfinite(action).all() and np.abs(action).max() <= 1.0
        obs, *_ = env.step(action)
    env.close()
    assert isinstance(env, CompensatorObservation)


def test_train_script_takes_the_base_controller_by_name(tmp_path: Path) -> None:
    """--base (older name --controller) names the base controller; an unknown name is one line and
    exit 2, nothing written."""
    out = tmp_path / "policy"
    assert train_script(["--controller", "torso_complience", "--out", str(out)], expect_line="--base") == 2
    assert train_script(["--base", "dcn", "--out", str(out)], expect_line="unknown --base 'dcn'") == 2
    assert not out.exists()
