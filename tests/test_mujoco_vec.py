"""The vectorised MuJoCo environment plays the same episodes as N single MuJoCo environments.

The reference is Gymnasium's own :class:`~gymnasium.vector.SyncVectorEnv` (``vectorization_mode="sync"``)
of the single environment in bare playback with the vectorised one's physics
(``world_options={"cold_start_runs": True}``): the same seeds and actions give the same states,
terminations and truncations bit for bit, with Gymnasium's next-step autoreset, and the same
rewards to 1e-12 (the ZMP's contact wrench comes from MuJoCo's contact sensor there and from
MuJoCo's contact list here, summed in another order, and the COG from compiled forward
kinematics there and Pinocchio's here: they differ in the last bits); on these walks the float32
observations are equal bit for bit too.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from h5gym.errors import EnvConfigError, H5GymError
from h5gym.sim import engine_available

if not engine_available("mujoco"):
    pytest.skip("the mujoco extra is not installed (make setup-mujoco)", allow_module_level=True)

from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

import h5gym.envs.vector as vector
from h5gym.envs import make_env

#: Reward agreement with the single environments (see the module docstring).
REWARD_TOL = 1e-12
#: COG agreement, m: the compiled forward kinematics against Pinocchio's, another order of operations.
COG_TOL = 1e-12


def vector_env(motion: Path, num_envs: int, **kwargs: Any) -> gym.vector.VectorEnv:
    return gym.make_vec(
        "H5Motion-v0",
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        motion=str(motion),
        engine="mujoco",
        **kwargs,
    )


def single_envs(motion: Path, num_envs: int, **kwargs: Any) -> gym.vector.VectorEnv:
    return gym.make_vec(
        "H5Motion-v0",
        num_envs=num_envs,
        vectorization_mode="sync",
        motion=str(motion),
        engine="mujoco",
        controller=None,
        world_options={"cold_start_runs": True},
        **kwargs,
    )


def actions(num_envs: int, steps: int, moving: list[int], seed: int = 0, held: float = 0.0) -> np.ndarray:
    """(steps, N, 2) float32: white noise over the whole action box for the ``moving`` envs (it
    makes the walk fall), for the others zero or, with ``held``, one action in ± ``held`` of the
    box held for the whole run (a torso offset the walk survives)."""
    rng = np.random.default_rng(seed)
    out = np.zeros((steps, num_envs, 2), dtype=np.float32)
    out[:] = rng.uniform(-held, held, (1, num_envs, 2))
    out[:, moving] = rng.uniform(-1.0, 1.0, (steps, len(moving), 2))
    return out


@pytest.mark.parametrize(
    ("held", "control_hz"),
    [(0.0, 200.0), (0.3, 250.0)],
    ids=["one still, on the plan's grid", "one held, between the plan's samples"],
)
def test_same_episodes_as_single_envs(short_walk: Path, held: float, control_hz: float) -> None:
    """Seven environments, six with white-noise actions and one still or with a held action (the
    batched IK: six or more moving torsos, or all seven), random pushes, one and a half
    episodes' worth of steps: the same observations, terminations and truncations as seven
    single environments bit for bit, through falls, truncations and autoresets, and the same
    rewards and sensed quantities to rounding. At 200 Hz every control step ends on the plan's
    5 ms grid (the IK solves one sample); at 250 Hz most end between two samples (it solves both
    and blends them)."""
    n = 7
    kwargs = {"push_impulse_Ns": 8.0, "control_hz": control_hz}
    venv, senv = vector_env(short_walk, n, **kwargs), single_envs(short_walk, n, **kwargs)
    steps = int(venv.unwrapped.template.max_episode_steps * 1.5)  # type: ignore[attr-defined]
    obs_v, info_v = venv.reset(seed=11)
    obs_s, info_s = senv.reset(seed=11)
    assert np.array_equal(obs_v, obs_s)
    ends = {"terminated": 0, "truncated": 0}
    for a in actions(n, steps, list(range(1, n)), held=held):
        obs_v, rew_v, term_v, trunc_v, info_v = venv.step(a)
        obs_s, rew_s, term_s, trunc_s, info_s = senv.step(a)
        assert np.array_equal(obs_v, obs_s)
        assert np.array_equal(term_v, term_s) and np.array_equal(trunc_v, trunc_s)
        np.testing.assert_allclose(rew_v, rew_s, rtol=0, atol=REWARD_TOL)
        for key in ("torso_position", "torso_offset_m", "zmp_desired", "ik_failed", "fallen"):
            assert np.array_equal(info_v[key], info_s[key]), key
        np.testing.assert_allclose(info_v["cog"], info_s["cog"], rtol=0, atol=COG_TOL)
        np.testing.assert_allclose(info_v["zmp_measured"], info_s["zmp_measured"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(info_v["normal_force"], info_s["normal_force"], rtol=1e-12, atol=1e-9)
        ends["terminated"] += int(term_v.sum())
        ends["truncated"] += int(trunc_v.sum())
    # The run went through both kinds of ends (and so through autoresets).
    assert ends["terminated"] > 0 and ends["truncated"] > 0, ends
    venv.close()
    senv.close()


def test_spaces_and_autoreset_mode(short_walk: Path) -> None:
    """The single spaces are the single environment's, the batched ones Gymnasium's batch of them;
    the autoreset mode is next-step; observations are in their space."""
    venv = vector_env(short_walk, 3)
    single = make_env(short_walk, controller=None, engine="mujoco")
    assert venv.single_observation_space == single.observation_space
    assert venv.single_action_space == single.action_space
    assert venv.observation_space == batch_space(single.observation_space, 3)
    assert venv.action_space == batch_space(single.action_space, 3)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, _ = venv.reset(seed=0)
    assert venv.observation_space.contains(obs)
    single.close()
    venv.close()


def test_a_fall_leaves_the_others_alone(short_walk: Path) -> None:
    """Environment 1 falls under white-noise actions while 0 and 2 stand still: their observations
    are those of a run in which environment 1 stands still too, bit for bit."""
    steps = 400
    falling = actions(3, steps, [1], seed=3)
    runs = []
    for a_run in (falling, np.zeros_like(falling)):
        venv = vector_env(short_walk, 3)
        venv.reset(seed=0)
        observed, fell = [], np.zeros(3, dtype=bool)
        for a in a_run:
            obs, _, terminated, _, _ = venv.step(a)
            observed.append(obs)
            fell |= terminated
        runs.append((np.array(observed), fell))
        venv.close()
    (obs_fall, fell), (obs_still, still_fell) = runs
    assert fell.tolist() == [False, True, False] and not still_fell.any()
    assert np.array_equal(obs_fall[:, [0, 2]], obs_still[:, [0, 2]])
    assert not np.array_equal(obs_fall[:, 1], obs_still[:, 1])


def test_centres_of_pressure_match_the_world(short_walk: Path) -> None:
    """MujocoBatch.cop (from MuJoCo's contact sensors) against the world's sensing (from its contact
    list) after the same steps: the same loaded patches, the points within 0.05 mm (the world's
    centre of pressure is the contact points' own, at their depth in the floor; the sensors' the
    point of the patch plane)."""
    venv = vector_env(short_walk, 1)
    single = make_env(short_walk, controller=None, engine="mujoco", world_options={"cold_start_runs": True})
    venv.reset(seed=0)
    single.reset(seed=0)
    a = np.zeros((1, 2), dtype=np.float32)
    for k in range(300):
        venv.step(a)
        single.step(a[0])
        if k % 25 == 0:
            cop = venv.unwrapped.batch.cop()[0]  # type: ignore[attr-defined]
            world = single.unwrapped.world.sensing().cop  # type: ignore[attr-defined]
            assert np.array_equal(np.isnan(cop), np.isnan(world))
            loaded = ~np.isnan(world)
            assert loaded.any()
            np.testing.assert_allclose(cop[loaded], world[loaded], rtol=0, atol=5e-5)
    single.close()
    venv.close()


def test_unsupported_options_fail_in_one_line(short_walk: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A controller other than the torso compliance, gains without it, another engine, sensor noise,
    a step before reset, a reset option that would change the world or a missing MuJoCo: one clear
    line each."""
    cases: list[tuple[dict[str, Any], type[Exception], str]] = [
        ({"engine": "mujoco", "controller": "dcm"}, H5GymError, "controller=None"),
        ({"engine": "mujoco", "controller": "online"}, H5GymError, "vectorization_mode='sync'"),
        ({"engine": "mujoco", "controller_gains": {"k_zmp": 1.0}}, H5GymError, "bare playback"),
        ({}, H5GymError, "engine='mujoco'"),
        ({"engine": "pybullet", "controller": None}, H5GymError, "engine='mujoco'"),
        ({"engine": "mujoco", "sensor_noise": 0.01}, EnvConfigError, "sensor_noise"),
        ({"engine": "mujoco", "actions": "torso+feet"}, EnvConfigError, "actions"),
    ]
    for kwargs, error, words in cases:
        with pytest.raises(error) as info:
            gym.make_vec(
                "H5Motion-v0",
                num_envs=2,
                vectorization_mode="vector_entry_point",
                motion=str(short_walk),
                **kwargs,
            )
        message = str(info.value)
        assert words in message and "\n" not in message, message
    venv = vector_env(short_walk, 2)
    with pytest.raises(H5GymError, match="reset"):
        venv.step(np.zeros((2, 2), dtype=np.float32))
    for option in ({"sensor_noise": 0.01}, {"link_mass_error": 0.1}, {"floor_friction": 0.5}):
        with pytest.raises(EnvConfigError) as refused:
            venv.reset(seed=0, options=option)
        assert "push" in str(refused.value) and "\n" not in str(refused.value)
    venv.close()
    monkeypatch.setattr(vector, "engine_available", lambda engine: False)
    with pytest.raises(H5GymError, match="make setup-mujoco"):
        vector.make_vector_env(2, short_walk, engine="mujoco")
    monkeypatch.undo()  # mujoco there, numba missing: the same one line
    find_spec = vector.importlib.util.find_spec
    monkeypatch.setattr(
        vector.importlib.util, "find_spec", lambda name, *a: None if name == "numba" else find_spec(name, *a)
    )
    with pytest.raises(H5GymError, match="numba packages\\): run `make setup-mujoco`") as missing:
        vector.make_vector_env(2, short_walk, engine="mujoco")
    assert "\n" not in str(missing.value)


def test_batched_ik_is_the_float_ik(short_walk: Path) -> None:
    """The vectorised environment's torso-offset IK against :func:`limb_ik_sample`, limb by limb
    and sample by sample, bit for bit, with joint limits that exclude the usual proximal
    solution at random (the second solution taken where it fits, as the float IK takes it)."""
    import dataclasses

    from h5gym.dynamics.scalar import limb_ik_sample

    env = make_env(short_walk, controller=None, engine="mujoco").unwrapped
    plan, times = env.plan, env._t_phys  # type: ignore[attr-defined]
    rng = np.random.default_rng(5)
    swapped = 0
    for _ in range(20):
        limbs = []
        for ik in plan.ik_limbs:
            lower, upper = ik.limb.lower.copy(), ik.limb.upper.copy()
            for j in np.flatnonzero(rng.random(3) < 0.5):  # yaw, hip roll, hip pitch
                lower[j], upper[j] = (2.0, 4.0) if rng.random() < 0.5 else (-4.0, -2.0)
            limbs.append(dataclasses.replace(ik, limb=dataclasses.replace(ik.limb, lower=lower, upper=upper)))
        batched = vector._BatchedOffsetIK(
            limbs, np.asarray(plan.torso), plan.traj.dt, times, len(plan.robot.joint_names)
        )
        steps = rng.integers(0, len(times), 12)
        offset = rng.uniform(-0.02, 0.02, (12, 2))
        change, failed = batched.correction(steps, offset)
        assert not failed.any()
        for k, step in enumerate(steps.tolist()):
            samples, weights = env._ik._samples(float(times[step]))  # type: ignore[attr-defined]
            for ik in limbs:
                expected = np.zeros(6)
                for sample, weight in zip(samples, weights, strict=True):
                    x, y, z = plan.torso[sample]
                    row = ik.targets.sample_rows()[sample]
                    angles = limb_ik_sample(ik.limb, row, (x + offset[k, 0], y + offset[k, 1], z))
                    free = dataclasses.replace(ik.limb, lower=ik.limb.lower - 9.0, upper=ik.limb.upper + 9.0)
                    swapped += angles != limb_ik_sample(free, row, (x + offset[k, 0], y + offset[k, 1], z))
                    expected += weight * (np.array(angles) - ik.planned[sample])
                assert np.array_equal(change[k, ik.columns], 0.0 + expected)
    assert swapped > 0
    env.close()
