"""The vectorised MuJoCo environment with the torso compliance against N single environments with it.

The reference is Gymnasium's :class:`~gymnasium.vector.SyncVectorEnv` of the single environment
with ``controller="torso_compliance"`` and the vectorised one's physics
(``world_options={"cold_start_runs": True}``). The controller feeds the measured ZMP back into
the physics, and the vectorised environment's ZMP comes from MuJoCo's contact sensors, summed in
another order than the single world's contact list: the two differ in the last bits from the first
step on, so the episodes agree to rounding that the closed loop carries along (about 1e-14 m in
the offsets and positions over one and a half episodes here), not bit for bit. The terminations
and truncations are the same.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from h5gym.errors import H5GymError
from h5gym.sim import engine_available

if not engine_available("mujoco"):
    pytest.skip("the mujoco extra is not installed (make setup-mujoco)", allow_module_level=True)

#: Agreement with the single environments of the environments that do not fall: positions and
#: offsets (m), the filtered ZMP (m), velocities (m/s), rewards, and the observations (float32:
#: relative, a difference of rounding can flip the last of their 24 bits; absolute).
POSITION_TOL, ZMP_TOL, VELOCITY_TOL, REWARD_TOL = 1e-12, 1e-11, 1e-10, 1e-10
OBS_RTOL, OBS_ATOL = 1e-6, 1e-8
#: The controller's ``info`` entries compared, with their tolerances.
CONTROLLER_KEYS = {
    "torso_position": POSITION_TOL,
    "torso_offset_m": POSITION_TOL,
    "compensation_m": POSITION_TOL,
    "compensation_next_m": POSITION_TOL,
    "zmp_command": POSITION_TOL,
    "cog": POSITION_TOL,
    "zmp_filtered": ZMP_TOL,
    "cog_velocity": VELOCITY_TOL,
}


def make(mode: str, motion: Path, num_envs: int, **kwargs: Any) -> gym.vector.VectorEnv:
    extra = {"world_options": {"cold_start_runs": True}} if mode == "sync" else {}
    return gym.make_vec(
        "H5Motion-v0", num_envs=num_envs, vectorization_mode=mode, motion=str(motion), engine="mujoco",
        controller="torso_compliance", **extra, **kwargs,
    )  # fmt: skip


def test_same_episodes_as_single_envs_with_the_controller(short_walk: Path) -> None:
    """Five environments, three with white-noise actions (they fall), two with a held action,
    random pushes, one and a half episodes' worth of steps: the same terminations and truncations
    as five single environments with the torso compliance, through falls and autoresets; for the
    two that walk on, the same states, offsets, controller entries and rewards to rounding (a
    falling robot's tiny differences grow as it topples: there, only the ends are compared)."""
    n, walking = 5, [3, 4]
    kwargs = {"push_impulse_Ns": 8.0}
    venv, senv = make("vector_entry_point", short_walk, n, **kwargs), make("sync", short_walk, n, **kwargs)
    steps = int(venv.unwrapped.template.max_episode_steps * 1.5)  # type: ignore[attr-defined]
    rng = np.random.default_rng(2)
    actions = np.repeat(rng.uniform(-0.3, 0.3, (1, n, 2)), steps, axis=0).astype(np.float32)
    actions[:, :3] = rng.uniform(-1.0, 1.0, (steps, 3, 2))
    obs_v, info_v = venv.reset(seed=4)
    obs_s, info_s = senv.reset(seed=4)
    assert np.array_equal(obs_v, obs_s)
    ends = {"terminated": 0, "truncated": 0}
    moved = 0.0
    for a in actions:
        obs_v, rew_v, term_v, trunc_v, info_v = venv.step(a)
        obs_s, rew_s, term_s, trunc_s, info_s = senv.step(a)
        assert np.array_equal(term_v, term_s) and np.array_equal(trunc_v, trunc_s)
        np.testing.assert_allclose(obs_v[walking], obs_s[walking], rtol=OBS_RTOL, atol=OBS_ATOL)
        np.testing.assert_allclose(rew_v[walking], rew_s[walking], rtol=0, atol=REWARD_TOL)
        for key, tol in CONTROLLER_KEYS.items():
            np.testing.assert_allclose(
                info_v[key][walking], info_s[key][walking], rtol=0, atol=tol, err_msg=key
            )
        for key in ("cog_height_m", "k_cog"):
            assert np.array_equal(info_v[key], info_s[key]), key
        moved = max(moved, float(np.abs(info_v["compensation_m"][walking]).max()))
        ends["terminated"] += int(term_v.sum())
        ends["truncated"] += int(trunc_v.sum())
    assert ends["terminated"] > 0 and ends["truncated"] > 0, ends
    assert moved > 1e-3  # the controller moved the torso by millimetres
    venv.close()
    senv.close()


def test_no_zmp_gain_is_bare_playback(short_walk: Path) -> None:
    """With k_zmp = 0 the torso compliance commands no offset: the states and observations of the
    bare vectorised environment, bit for bit, with random actions."""
    controlled = make("vector_entry_point", short_walk, 3, controller_gains={"k_zmp": 0.0})
    bare = gym.make_vec(
        "H5Motion-v0", num_envs=3, vectorization_mode="vector_entry_point", motion=str(short_walk),
        engine="mujoco",
    )  # fmt: skip
    obs_c, _ = controlled.reset(seed=1)
    obs_b, _ = bare.reset(seed=1)
    rng = np.random.default_rng(3)
    for _ in range(200):
        a = rng.uniform(-0.3, 0.3, (3, 2)).astype(np.float32)
        obs_c, *_, info = controlled.step(a)
        obs_b, *_ = bare.step(a)
        assert np.array_equal(obs_c, obs_b)
        assert not info["compensation_next_m"].any()
    controlled.close()
    bare.close()


def test_unknown_gain_fails_in_one_line(short_walk: Path) -> None:
    with pytest.raises(H5GymError) as refused:
        make("vector_entry_point", short_walk, 2, controller_gains={"k_zpm": 0.5})
    message = str(refused.value)
    assert "k_zpm" in message and "k_zmp" in message and "\n" not in message, message
