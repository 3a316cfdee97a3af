"""What holds in both physics engines: the same tests, parametrised over PyBullet and MuJoCo (the
MuJoCo cases skip where the extra is not installed)."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from test_sim_world import cog_of, standing

import h5gym
import h5gym.sim.engine as engine_module
from h5gym.dynamics.robot import Robot
from h5gym.dynamics.zmp import GRAVITY
from h5gym.sim import ENGINES, EngineUnavailableError, FallCriterion, engine_available, world_class

_MISSING = "the mujoco extra is not installed (make setup-mujoco installs it)"
ENGINE_PARAMS = [
    pytest.param(e, marks=pytest.mark.skipif(not engine_available(e), reason=_MISSING)) for e in ENGINES
]


def zmp_rms_mm(infos: list[dict]) -> float:
    """RMS horizontal distance of the measured ZMP from the desired one over the steps with
    contact (the ZMP is NaN when airborne), mm."""
    errors = [np.linalg.norm(i["zmp_measured"][:2] - i["zmp_desired"][:2]) for i in infos]
    return float(1e3 * np.sqrt(np.nanmean(np.square(errors))))


def episode(env: gym.Env, seed: int = 0, steps: int | None = None) -> tuple[list[dict], bool]:
    """One zero-action episode (or its first ``steps``): the step infos and whether it fell."""
    env.reset(seed=seed)
    infos = []
    while steps is None or len(infos) < steps:
        _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        infos.append(info)
        if terminated or truncated:
            return infos, bool(terminated)
    return infos, False


@pytest.mark.parametrize("engine", ENGINE_PARAMS)
def test_standing_zmp_is_the_cog_projection(engine: str, h5: Robot) -> None:
    """Held 2 s on the floor: the measured ZMP is the COG's projection to 1 mm over the last
    0.5 s, each sole carries half the weight, the torso has not sagged."""
    q = standing(h5)
    with world_class(engine)(h5) as world:
        world.reset(q)
        errors = []
        for k in range(2000):
            world.step(q[7:])
            if k >= 1500:
                zmp = world.sensing().zmp
                errors.append(np.linalg.norm(zmp[:2] - cog_of(h5, world.configuration())[:2]))
        sensing = world.sensing()
        q_end = world.configuration()
    assert max(errors) < 0.001
    assert abs(q_end[2] - q[2]) < 0.001
    soles = [k for k, name in enumerate(sensing.contact_names) if h5.contacts[name].limb.endswith("leg")]
    np.testing.assert_allclose(sensing.normal_force[soles], h5.mass * GRAVITY / 2, rtol=0.05)
    np.testing.assert_allclose(sensing.cell_forces.sum(axis=(1, 2)), sensing.normal_force, atol=1e-9)


@pytest.mark.parametrize("engine", ENGINE_PARAMS)
def test_limp_robot_falls(engine: str, h5: Robot) -> None:
    """Without its servo the robot collapses in either engine (the fall criterion sees it)."""
    q = standing(h5)
    with world_class(engine)(h5, kp=0.0, kd=0.0) as world:
        world.reset(q)
        for _ in range(1500):
            world.step(q[7:])
        assert FallCriterion.for_robot(h5).fallen(world.configuration())


@pytest.mark.slow
@pytest.mark.parametrize("engine", ENGINE_PARAMS)
def test_zero_action_walk_does_not_fall(engine: str) -> None:
    """The built-in walk, bare playback: no fall, ZMP RMS ≤ 15 mm, the planned distance walked."""
    env = gym.make("H5Walk-v0", engine=engine, controller=None)
    infos, fell = episode(env)
    env.close()
    assert not fell
    assert zmp_rms_mm(infos) <= 15.0
    end = infos[-1]
    assert np.linalg.norm(end["torso_position"][:2] - end["torso_position_desired"][:2]) < 0.03


#: PyBullet's episodes take 5 s each here: its cases are slow, MuJoCo's run in the fast suite.
SLOW_PYBULLET = [
    pytest.param(p.values[0], marks=[*p.marks, *([pytest.mark.slow] if p.values[0] == "pybullet" else [])])
    for p in ENGINE_PARAMS
]


@pytest.mark.parametrize("engine", SLOW_PYBULLET)
def test_a_controller_runs_on_either_engine(engine: str, short_walk: Path) -> None:
    """The same controllers, the same code, either engine: under a sideways push on the one-step
    walk, each controller acts and brings the ZMP error below bare playback's, without a fall;
    a reset repeats the episode bit for bit."""
    push = {"time_s": 1.0, "force_N": [0.0, 40.0, 0.0], "duration_s": 0.1}
    rms = {}
    for controller in (None, "torso_compliance", "dcm"):
        env = gym.make("H5Motion-v0", motion=str(short_walk), engine=engine, controller=controller, push=push)
        infos, fell = episode(env)
        again, _ = episode(env, steps=250)  # past the push
        env.close()
        assert not fell, controller
        rms[controller] = zmp_rms_mm(infos)
        if controller is not None:
            assert max(np.abs(i["compensation_m"]).max() for i in infos) > 1e-3  # the controller acted
        for a, b in zip(infos, again, strict=False):
            np.testing.assert_array_equal(a["zmp_measured"], b["zmp_measured"])
            np.testing.assert_array_equal(a["torso_position"], b["torso_position"])
    assert rms["torso_compliance"] < rms[None] and rms["dcm"] < rms[None], rms


def test_missing_extra_is_one_line_naming_the_make_target(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(engine_module, "engine_available", lambda engine: engine == "pybullet")
    with pytest.raises(EngineUnavailableError, match="make setup-mujoco") as error:
        gym.make("H5Walk-v0", engine="mujoco")
    assert "\n" not in str(error.value)
    with pytest.raises(h5gym.errors.EnvConfigError, match="engine"):
        gym.make("H5Walk-v0", engine="bullet")
