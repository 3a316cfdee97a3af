"""The environment's pieces: the validated config, per-episode perturbations in the world, the
controller interface, and an import of h5gym that does no work."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import yaml
from short_motions import LONG_STEP

from h5gym.cli import main as cli_main
from h5gym.controllers import Command, controller_names
from h5gym.envs.h5_motion import H5MotionEnv
from h5gym.errors import EnvConfigError, H5GymError
from h5gym.rl import PerturbationRandomizer, Randomization
from h5gym.wrappers import ControlledEnv, TorsoCompliance


def _box_bodies(env: H5MotionEnv) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """(id, AABB min, AABB max) of every body of the world other than the robot and the floor."""
    world = env.world
    assert world is not None
    client = world.client
    out = []
    for i in range(client.getNumBodies()):
        body = client.getBodyUniqueId(i)
        if body == world.body_id:
            continue
        low, high = (np.asarray(v) for v in client.getAABB(body))
        if high[2] - low[2] < 1.0:  # the floor plane's box is huge; scene boxes are small
            out.append((body, low, high))
    return out


@pytest.mark.slow
def test_randomized_early_touchdown_is_in_the_world_and_the_foot_lands_on_it() -> None:
    """The RL randomizer's early touchdown reaches PyBullet: a box of the drawn height lies under
    a clean touchdown, and a sole touches it (before the fix the box was built only from the
    constructor's value, so randomized episodes never had one)."""
    height = 0.012
    randomization = Randomization(
        push_probability=0.0, floor_probability=1.0, floor_height_error_m=(height, height)
    )
    env = PerturbationRandomizer(gym.make("H5Walk-v0", compensator=False), randomization)
    base = env.unwrapped
    assert isinstance(base, H5MotionEnv)
    _, info = env.reset(seed=5)
    assert info["randomization"]["floor_height_error_m"] == height
    boxes = _box_bodies(base)
    assert len(boxes) == 1, "one early-touchdown box in the world"
    body, low, high = boxes[0]
    assert high[2] - low[2] == pytest.approx(height, abs=2e-3)  # PyBullet's AABB has a margin
    spots = [
        s for s in base.touchdown_spots if (low[:2] < s.bounds[0]).all() and (s.bounds[1] < high[:2]).all()
    ]
    assert len(spots) == 1, "the box lies under one of the motion's clean touchdowns"
    world = base.world
    assert world is not None
    touched = False
    zero = np.zeros(2, dtype=np.float32)
    for _ in range(base.max_episode_steps):
        _, _, terminated, truncated, _ = env.step(zero)
        if world.client.getContactPoints(bodyA=world.body_id, bodyB=body):
            touched = True
            break
        if terminated or truncated:
            break
    assert touched, "a foot lands on the box"
    env.close()


def test_reset_options_build_a_box_of_any_height_per_episode(short_walk: Path, tmp_path: Path) -> None:
    """A box height given per episode (reset option) is built into the world; the next episode
    without it has no box; an unknown option gets a "did you mean"."""
    long_step = tmp_path / "long_step.yaml"
    long_step.write_text(yaml.safe_dump(LONG_STEP))
    env = H5MotionEnv(long_step)  # no floor error in the constructor
    env.reset(seed=0, options={"floor_height_error_m": 0.021, "floor_error_landing": 1})
    ((_, low, high),) = _box_bodies(env)
    assert high[2] - low[2] == pytest.approx(0.021, abs=2e-3)
    assert 0.5 * (low[1] + high[1]) == pytest.approx(-0.09, abs=1e-6)  # the second landing: right foot
    env.reset(seed=0)
    assert _box_bodies(env) == []
    with pytest.raises(AttributeError):  # setting it once did nothing, silently
        env.floor_height_error_m = 0.01  # type: ignore[misc]
    with pytest.raises(EnvConfigError, match="did you mean floor_height_error_m"):
        env.reset(options={"floor_height_eror_m": 0.01})
    with pytest.raises(EnvConfigError, match="floor_height_error_m"):
        env.reset(options={"floor_height_error_m": -0.01})
    env.close()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"push_impuls_Ns": 5}, "did you mean push_impulse_Ns"),
        ({"action_scale_m": -1}, "action_scale_m"),
        ({"push_impulse_Ns": "abc"}, "push_impulse_Ns"),
        ({"link_mass_error": 1.5}, "link_mass_error"),
        ({"gain": 1.5}, "gain"),
    ],
)
def test_bad_kwargs_are_one_named_error(kwargs: dict[str, Any], match: str) -> None:
    """Misspelt or out-of-range kwargs fail at gym.make with the field's name, before any motion
    is built."""
    with pytest.raises(EnvConfigError, match=match):
        gym.make("H5Walk-v0", **kwargs)


def test_cli_play_bad_env_value_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli_main(["play", "walk", "--env", "push_impulse_Ns=abc"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "push_impulse_Ns" in err[0] and "Traceback" not in err[0]


def test_nan_action_is_an_error(short_walk: Path) -> None:
    env = H5MotionEnv(short_walk)
    env.reset(seed=0)
    with pytest.raises(H5GymError, match="non-finite"):
        env.step(np.array([math.nan, 0.0], dtype=np.float32))
    env.close()


@pytest.mark.slow
def test_controller_by_name_matches_the_public_wrapper(short_walk: Path) -> None:
    """controller="torso_compliance" is TorsoCompliance; None and compensator=False are bare; a
    custom Controller object plugs into ControlledEnv and its command reaches the torso."""
    assert "torso_compliance" in controller_names()
    named = gym.make("H5Motion-v0", motion=str(short_walk), controller="torso_compliance")
    wrapped = TorsoCompliance(H5MotionEnv(short_walk))
    zero = np.zeros(2, dtype=np.float32)
    for env in (named, wrapped):
        env.reset(seed=1)
    for _ in range(100):
        a, b = named.step(zero)[4], wrapped.step(zero)[4]
        np.testing.assert_array_equal(a["torso_position"], b["torso_position"])
    assert np.abs(a["compensation_m"]).max() > 0
    for env in (
        gym.make("H5Motion-v0", motion=str(short_walk), controller=None),
        gym.make("H5Motion-v0", motion=str(short_walk), compensator=False),
    ):
        assert isinstance(env.unwrapped, H5MotionEnv) and not any(
            isinstance(w, ControlledEnv) for w in _chain(env)
        )
    with pytest.raises(H5GymError, match="did you mean torso_compliance"):
        gym.make("H5Walk-v0", controller="torso_complience")

    class Lean:
        """Leans the torso 1 cm forward, ramped over 60 steps (a jump would tip the feet)."""

        name = "lean"

        def reset(self, info: Any, control_dt_s: float) -> Command:
            self.k = 0
            return self.command(info)

        def command(self, info: Any) -> Command:
            self.k += 1
            return Command(np.array([0.01 * min(1.0, self.k / 60), 0.0]), {"lean": True})

        def gains(self) -> dict[str, float]:
            return {}

    lean, bare = ControlledEnv(H5MotionEnv(short_walk), Lean()), H5MotionEnv(short_walk)
    lean.reset(seed=0)
    bare.reset(seed=0)
    for _ in range(100):  # the 0.6 s standing at the start of the motion
        info, reference = lean.step(zero)[4], bare.step(zero)[4]
    assert info["lean"] and info["torso_offset_m"][0] == pytest.approx(0.01)
    assert info["torso_position"][0] - reference["torso_position"][0] == pytest.approx(0.01, abs=2e-3)


def _chain(env: gym.Env) -> list[gym.Env]:
    out = [env]
    while isinstance(env, gym.Wrapper):
        env = env.env
        out.append(env)
    return out


def test_import_h5gym_does_no_work_and_writes_nothing(tmp_path: Path) -> None:
    """`import h5gym` registers the ids without building a motion or importing the dynamics, and
    writes nothing (neither the cache nor the home folder)."""
    home, cache = tmp_path / "home", tmp_path / "cache"
    home.mkdir()
    code = (
        "import sys, gymnasium as gym, h5gym\n"
        "assert 'H5Walk-v0' in gym.registry and 'H5Motion-v0' in gym.registry\n"
        "print(sorted(m for m in ('pinocchio', 'pybullet', 'scipy') if m in sys.modules))\n"
    )
    env = {**os.environ, "HOME": str(home), "H5GYM_CACHE": str(cache)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    assert not cache.exists() and list(home.iterdir()) == []


def test_load_plan_validates_its_generator_overrides(short_walk: Path) -> None:
    """The generator overrides of an environment are validated like the motion file's (pydantic's
    model_copy did not validate, so gain=1.5 reached the generator)."""
    from h5gym.envs.plan import load_plan

    with pytest.raises(H5GymError, match="gain"):
        load_plan(short_walk, gain=1.5)
    with pytest.raises(H5GymError, match="tol_mm"):
        load_plan(short_walk, tol_mm=-1.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"controller": "torso_compliance", "controller_gains": {"k_zpm": 0.5}}, "did you mean k_zmp"),
        ({"controller": "dcm", "controller_gains": {"force_gian": 1e-4}}, "did you mean force_gain"),
        ({"controller": "dcm", "controller_gains": {"k_p": -1.0}}, "non-negative"),
        ({"controller": None, "controller_gains": {"k_zmp": 0.5}}, "bare playback"),
        ({"compensator": False, "controller": "dcm"}, "contradicts"),
    ],
)
def test_bad_controller_arguments_are_named(kwargs: dict[str, Any], match: str) -> None:
    """A misspelt gain gets "did you mean", an out-of-range gain and contradicting arguments are
    one H5GymError each, at gym.make."""
    with pytest.raises(H5GymError, match=match):
        gym.make("H5Walk-v0", **kwargs)
