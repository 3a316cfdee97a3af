"""The online torso-position compliance (TorsoCompliance): its limits, its sign, and what it buys.

The perturbation comparison plays a four-step walk with and without the compensator on the same
seeds (the same perturbation draws) and prints the fall counts and ZMP errors.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import yaml

from h5gym.controllers import Command, TorsoComplianceController, TorsoComplianceGains
from h5gym.envs import make_env
from h5gym.envs.h5_motion import H5MotionEnv
from h5gym.errors import H5GymError
from h5gym.wrappers import DEFAULT_GAINS, ControlledEnv, TorsoCompliance

#: A four-step walk: long enough for a push in single support and a clean early touchdown.
WALK4: dict[str, Any] = {"plugin": "walk", "params": {"steps": 4}}
#: Standing still for 1.4 s, then a one-step walk.
STAND: dict[str, Any] = {"plugin": "walk", "params": {"steps": 1, "settle_time": 1.4, "step_time": 0.6}}


def _motion(tmp_path_factory: pytest.TempPathFactory, name: str, content: dict) -> Path:
    path = tmp_path_factory.mktemp("motions") / f"{name}.yaml"
    path.write_text(yaml.safe_dump(content))
    return path


@pytest.fixture(scope="module")
def walk4(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _motion(tmp_path_factory, "walk4", WALK4)


@pytest.fixture(scope="module")
def stand(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _motion(tmp_path_factory, "stand", STAND)


def episode(env: gym.Env, seed: int = 0, steps: int | None = None) -> dict[str, np.ndarray]:
    base = env.unwrapped
    assert isinstance(base, H5MotionEnv)
    env.reset(seed=seed)
    zero = np.zeros(env.action_space.shape or (), np.float32)
    rows = []
    for _ in range(steps or base.max_episode_steps):
        _, _, terminated, truncated, info = env.step(zero)
        rows.append(info)
        if terminated or truncated:
            break
    out = {
        k: np.array([r[k] for r in rows])
        for k in ("torso_position", "zmp_measured", "zmp_desired", "compensation_m", "time_s")
    }
    out["fell"] = np.array(bool(terminated))
    return out


def zmp_error(log: dict[str, np.ndarray]) -> np.ndarray:
    return np.asarray(np.linalg.norm(log["zmp_measured"][:, :2] - log["zmp_desired"][:, :2], axis=1))


@pytest.mark.slow
def test_zero_gain_is_bare_playback(stand: Path) -> None:
    """With k_zmp = 0 the offset stays exactly zero: the wrapped episode is the bare one, bit for bit."""
    bare = episode(make_env(stand, compensator=False))
    still = episode(make_env(stand, compensator_gains={"k_zmp": 0.0}))
    assert not still["compensation_m"].any()
    np.testing.assert_array_equal(still["torso_position"], bare["torso_position"])


def test_bad_gains_and_env_are_rejected(stand: Path) -> None:
    with pytest.raises(H5GymError, match="non-negative"):
        TorsoCompliance(H5MotionEnv(stand), k_zmp=-0.1)
    with pytest.raises(H5GymError, match="H5MotionEnv"):
        TorsoCompliance(gym.make("Pendulum-v1"))


def test_offset_is_bounded(stand: Path) -> None:
    """A hard, long push drives the offset to its bound and no further."""
    push = {"time_s": 0.2, "force_N": [0.0, 60.0, 0.0], "duration_s": 1.0}
    log = episode(make_env(stand, push=push, compensator_gains={"max_offset_m": 0.02}), steps=200)
    assert np.abs(log["compensation_m"]).max() == pytest.approx(0.02)


class ReversedController(TorsoComplianceController):
    """The law with the sign of its ZMP-tracking term reversed (a wrong implementation)."""

    def command(self, info: Any) -> Command:
        return super().command({**info, "k_cog": -np.asarray(info["k_cog"])})


class Reversed(ControlledEnv):
    """The compensator wrapper playing :class:`ReversedController`."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env, ReversedController())


def test_zmp_tracking_moves_the_zmp_toward_the_desired_one(stand: Path) -> None:
    """A forward push on the standing robot shifts the measured ZMP forward; 0.05-0.2 s after its
    onset the compensator (the torso accelerated against the ZMP error, eq. 14) has brought the
    measured ZMP back toward the desired one. With the sign of the ZMP-tracking term reversed
    (:class:`Reversed`) the error grows instead."""
    push = {"time_s": 0.5, "force_N": [20.0, 0.0, 0.0], "duration_s": 0.5}
    window = slice(110, 140)  # steps after 0.55 s .. 0.7 s

    def error(wrapper: type[ControlledEnv] | None) -> float:
        env = H5MotionEnv(stand, push=push)
        log = episode(env if wrapper is None else wrapper(env), steps=140)
        env.close()
        return float(zmp_error(log)[window].mean())

    bare, tracked, reversed_ = error(None), error(TorsoCompliance), error(Reversed)
    print(
        f"\nmean ZMP error 0.05-0.2 s into a 20 N forward push: bare {1000 * bare:.1f} mm, "
        f"compensated {1000 * tracked:.1f} mm, reversed sign {1000 * reversed_:.1f} mm"
    )
    assert tracked < 0.85 * bare
    assert reversed_ > 1.2 * bare


@pytest.mark.slow
def test_compensator_prevents_falls_under_perturbations(walk4: Path) -> None:
    """Same seeds, same perturbation draws: the equilibrated walk falls more often without the
    compensator than with it (early touchdown on a 1 cm box, a lateral push in single support,
    ±10 % link masses)."""
    scenarios: dict[str, tuple[dict[str, Any], range]] = {  # kwargs, seeds
        "touchdown 10 mm": ({"floor_height_error_m": 0.01}, range(2)),
        "lateral push 6 N s": ({"push_impulse_Ns": 6.0, "push_direction": "lateral"}, range(2)),
        "link masses ±10 %": ({"link_mass_error": 0.1}, range(1)),
    }
    falls = {False: 0, True: 0}
    for label, (kwargs, seeds) in scenarios.items():
        for compensator in (False, True):
            env = make_env(walk4, compensator=compensator, **kwargs)
            logs = [episode(env, seed) for seed in seeds]
            env.close()
            fell = sum(bool(log["fell"]) for log in logs)
            rms = [1000 * math.sqrt(float(np.nanmean(zmp_error(log) ** 2))) for log in logs]
            falls[compensator] += fell
            print(
                f"\n{label}, compensator {'on ' if compensator else 'off'}: falls {fell}/{len(seeds)}, "
                f"ZMP RMS {', '.join(f'{r:.0f}' for r in rms)} mm"
            )
    assert falls[True] < falls[False]


def test_default_gains_are_documented() -> None:
    doc = TorsoComplianceGains.__doc__ or ""
    for name, value in DEFAULT_GAINS.items():
        assert name in doc and f"default {value:g}" in doc.replace("(default ", "default ")
