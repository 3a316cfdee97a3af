"""The vectorised MuJoCo environment as a stable-baselines3 VecEnv (h5gym.rl.sb3_vector).

Gymnasium's next-step autoreset (the step after an episode's end resets that environment) against
SB3's same-step one (the observation returned with ``done`` is the new episode's first, the
ended episode's last is ``info["terminal_observation"]``): the adapter's episodes are those of
the vector environment stepped directly with the same seeds and actions, each environment's
actions shifted past the vector environment's reset steps. Skipped without stable-baselines3
(``make setup-rl``) or MuJoCo (``make setup-mujoco``).
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from h5gym.errors import H5GymError
from h5gym.sim import engine_available

if not engine_available("mujoco"):
    pytest.skip("the mujoco extra is not installed (make setup-mujoco)", allow_module_level=True)
pytest.importorskip("stable_baselines3", reason="the rl extra is not installed (make setup-rl)")

from gymnasium.vector import AutoresetMode
from test_mujoco_vec import vector_env

from h5gym.rl.sb3_vector import SB3VecEnv, infos_per_env

N = 3
SEED = 5


def action_streams(steps: int) -> np.ndarray:
    """(N, steps, 2) float32 per environment: zero (the walk plays to its end: truncations),
    white noise over the box (falls), a held action in ±0.3 (a moved torso, no fall)."""
    rng = np.random.default_rng(0)
    out = np.zeros((N, steps, 2), dtype=np.float32)
    out[1] = rng.uniform(-1.0, 1.0, (steps, 2))
    out[2] = rng.uniform(-0.3, 0.3, (1, 2))
    return out


def direct_run(motion: Path, streams: np.ndarray, **kwargs: Any) -> list[list[tuple[Any, ...]]]:
    """The vector environment stepped directly (Gymnasium's API), each environment taking its
    next action of ``streams`` except at its autoreset steps (action ignored): per environment,
    per action taken, (observation, reward, terminated, truncated, the observation of the
    autoreset step that follows an end or None)."""
    venv = vector_env(motion, N, **kwargs)
    venv.reset(seed=SEED)
    steps = streams.shape[1]
    taken = np.zeros(N, dtype=np.int64)
    resetting = np.zeros(N, dtype=bool)
    runs: list[list[tuple[Any, ...]]] = [[] for _ in range(N)]
    while (taken < steps).any() or resetting.any():
        a = np.zeros((N, 2), dtype=np.float32)
        for i in range(N):
            if not resetting[i] and taken[i] < steps:
                a[i] = streams[i, taken[i]]
        obs, reward, terminated, truncated, _ = venv.step(a)
        for i in range(N):
            if resetting[i]:
                *last, _ = runs[i][-1]
                runs[i][-1] = (*last, obs[i].copy())
            elif taken[i] < steps:
                runs[i].append(
                    (obs[i].copy(), float(reward[i]), bool(terminated[i]), bool(truncated[i]), None)
                )
                taken[i] += 1
        resetting = terminated | truncated
    venv.close()
    return runs


@pytest.mark.parametrize("controller", [None, "torso_compliance"])
def test_episodes_match_the_vector_env_stepped_directly(short_walk: Path, controller: str | None) -> None:
    """Observations, rewards, dones and ``TimeLimit.truncated`` of the adapter equal the vector
    environment's own steps bit for bit (rewards as float32); at each end the returned
    observation is the next episode's first (the vector environment's autoreset observation,
    and the first observation of every episode here) and ``terminal_observation`` the ended
    episode's last; through falls and truncations; in bare playback and with the torso
    compliance (whose episodes restart through ``reset_mask`` in the adapter, through the
    autoreset step directly)."""
    length = vector_env(short_walk, N).unwrapped.template.max_episode_steps  # type: ignore[attr-defined]
    steps = int(length * 1.6)
    streams = action_streams(steps)
    direct = direct_run(short_walk, streams, controller=controller)
    adapter = SB3VecEnv(vector_env(short_walk, N, controller=controller))
    adapter.seed(SEED)
    first = adapter.reset()
    ends = {"terminated": 0, "truncated": 0}
    for k in range(steps):
        adapter.step_async(streams[:, k])
        obs, reward, dones, infos = adapter.step_wait()
        assert reward.dtype == np.float32 and dones.dtype == np.bool_
        for i in range(N):
            d_obs, d_reward, d_term, d_trunc, d_next = direct[i][k]
            assert reward[i] == np.float32(d_reward)
            assert dones[i] == (d_term or d_trunc)
            assert infos[i]["TimeLimit.truncated"] == (d_trunc and not d_term)
            assert bool(infos[i]["fallen"]) == d_term  # the environment's own info kept
            if dones[i]:
                assert np.array_equal(infos[i]["terminal_observation"], d_obs)
                assert np.array_equal(obs[i], d_next)
                assert np.array_equal(obs[i], first[i])  # no pushes: every episode starts there
                assert not np.array_equal(obs[i], d_obs)
                ends["terminated" if d_term else "truncated"] += 1
            else:
                assert "terminal_observation" not in infos[i]
                assert np.array_equal(obs[i], d_obs)
    assert ends["terminated"] > 0 and ends["truncated"] > 0, ends
    adapter.close()


def test_same_as_dummy_vec_env_of_single_envs(short_walk: Path) -> None:
    """The adapter over Gymnasium's SyncVectorEnv of single environments steps as SB3's own
    DummyVecEnv of the same environments: the same observations, rewards, dones and terminal
    observations, bit for bit (an independent reference for the conversion)."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    kwargs = {"motion": str(short_walk), "engine": "mujoco", "controller": None}
    sync = gym.make_vec("H5Motion-v0", num_envs=N, vectorization_mode="sync", **kwargs)
    ours = SB3VecEnv(sync)
    dummy = DummyVecEnv([lambda: gym.make("H5Motion-v0", **kwargs) for _ in range(N)])
    for venv in (ours, dummy):
        venv.seed(SEED)
    assert np.array_equal(ours.reset(), dummy.reset())
    streams = action_streams(int(sync.get_attr("max_episode_steps")[0] * 1.3))
    done_steps = 0
    for k in range(streams.shape[1]):
        a = streams[:, k]
        obs_o, rew_o, done_o, info_o = ours.step(a)
        obs_d, rew_d, done_d, info_d = dummy.step(a)
        assert (
            np.array_equal(obs_o, obs_d) and np.array_equal(rew_o, rew_d) and np.array_equal(done_o, done_d)
        )
        for i in np.flatnonzero(done_d):
            assert np.array_equal(info_o[i]["terminal_observation"], info_d[i]["terminal_observation"])
            assert info_o[i]["TimeLimit.truncated"] == info_d[i]["TimeLimit.truncated"]
        done_steps += int(done_d.any())
    assert done_steps >= 2
    assert ours.get_attr("max_episode_steps", indices=[1]) == dummy.get_attr("max_episode_steps", indices=[1])
    assert ours.env_is_wrapped(gym.wrappers.TimeLimit) == dummy.env_is_wrapped(gym.wrappers.TimeLimit)
    ours.close()
    dummy.close()


def test_ppo_learns_through_autoresets(short_walk: Path) -> None:
    """A short PPO run on the adapter (under VecMonitor) goes through episode ends: its monitor
    records whole episodes whose lengths add up to at most the steps taken, each at most the
    motion's length."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    venv = vector_env(short_walk, N)
    length = venv.unwrapped.template.max_episode_steps  # type: ignore[attr-defined]
    monitored = VecMonitor(SB3VecEnv(venv))
    model = PPO("MlpPolicy", monitored, n_steps=128, batch_size=128, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=N * 128 * 2)
    episodes = list(model.ep_info_buffer)
    assert episodes, "no episode ended"
    assert all(1 <= e["l"] <= length for e in episodes)
    assert sum(e["l"] for e in episodes) <= model.num_timesteps
    monitored.close()


def test_infos_per_env() -> None:
    """Gymnasium's dict of masked arrays becomes one dict per environment, masks honoured."""
    info = {
        "a": np.array([1.0, 2.0, 3.0]),
        "_a": np.array([True, False, True]),
        "b": {"c": np.array([4, 5, 6]), "_c": np.array([False, True, False])},
        "_b": np.array([False, True, True]),
    }
    assert infos_per_env(info, 3) == [{"a": 1.0}, {"b": {"c": 5}}, {"a": 3.0, "b": {}}]
    assert infos_per_env(info, 3, keys=("b",)) == [{}, {"b": {"c": 5}}, {"b": {}}]


def test_refusals(short_walk: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Another autoreset mode, a malformed reset mask and a missing stable-baselines3: one line each."""
    same_step = gym.make_vec(
        "H5Motion-v0",
        num_envs=2,
        vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP},
        motion=str(short_walk),
        engine="mujoco",
        controller=None,
    )
    with pytest.raises(H5GymError, match="next-step") as refused:
        SB3VecEnv(same_step)
    assert "\n" not in str(refused.value)
    same_step.close()
    venv = vector_env(short_walk, N)
    venv.reset(seed=0)
    for mask in (np.ones(N + 1, dtype=bool), np.ones(N), np.zeros(N, dtype=bool)):
        with pytest.raises(H5GymError, match="reset_mask") as bad:
            venv.reset(options={"reset_mask": mask})
        assert "\n" not in str(bad.value)
    venv.close()
    monkeypatch.setitem(sys.modules, "stable_baselines3.common.vec_env", None)
    monkeypatch.delitem(sys.modules, "h5gym.rl.sb3_vector")
    with pytest.raises(H5GymError, match="make setup-rl") as missing:
        importlib.import_module("h5gym.rl.sb3_vector")
    assert "\n" not in str(missing.value)
