"""Trained residual policies: the environment they act in, and loading them for deterministic use.

A trained policy is a directory written by ``scripts/train_residual.py``:

- ``model.zip``: the stable-baselines3 model (``PPO`` or ``SAC``), saved by ``model.save``;
- ``vecnormalize.pkl``: the observation statistics of its ``VecNormalize``, saved by ``.save``;
- ``settings.json``: how it was trained (environment id and kwargs, algorithm, hyperparameters,
  seed, timesteps, wall time, versions, the command).

stable-baselines3 is imported by :func:`load_policy` only (the ``rl`` extra, ``make setup-rl``).
"""

from __future__ import annotations

import json
import pickle
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from h5gym.errors import H5GymError
from h5gym.rl.observation import CompensatorObservation
from h5gym.rl.randomization import PerturbationRandomizer, Randomization
from h5gym.rl.smoothing import DEFAULT_OMEGA_RAD_S, ResidualFilter

#: Environment kwargs of a training that choose the base controller under the residual; a trained
#: policy's environment takes them from its ``settings.json`` (the others are the training's
#: perturbations).
BASE_CONTROLLER_KWARGS = ("controller", "controller_gains", "compensator", "compensator_gains")

if TYPE_CHECKING:
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.vec_env import VecNormalize


def make_residual_env(
    env_id: str,
    randomization: Randomization | None = None,
    *,
    omega_rad_s: float = DEFAULT_OMEGA_RAD_S,
    **kwargs: Any,
) -> gym.Env[np.ndarray, np.ndarray]:
    """The environment a residual acts in.

    ``gymnasium.make(env_id, **kwargs)`` (with its balance controller: the torso compliance unless
    ``controller=`` says otherwise), domain-randomised when ``randomization`` is given
    (:class:`PerturbationRandomizer`), the action smoothed (:class:`ResidualFilter`, natural
    frequency ``omega_rad_s``, rad/s) and the observation extended with the compensator's state
    (:class:`CompensatorObservation`).
    """
    env: gym.Env[np.ndarray, np.ndarray] = gym.make(env_id, **kwargs)
    if randomization is not None:
        env = PerturbationRandomizer(env, randomization)
    return CompensatorObservation(ResidualFilter(env, omega_rad_s))


@dataclass(frozen=True)
class ResidualPolicy:
    """A trained residual as a deterministic function of the raw observation.

    Attributes:
        model: the stable-baselines3 model.
        normalizer: its ``VecNormalize`` (observation statistics, not training), or None.
        settings: the training settings (``settings.json``).
    """

    model: BaseAlgorithm
    normalizer: VecNormalize | None
    settings: dict[str, Any]

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """The observation(s) as the model sees them: normalised and clipped by the saved statistics."""
        obs = np.asarray(obs, dtype=np.float32)
        if self.normalizer is None:
            return obs
        return np.asarray(self.normalizer.normalize_obs(obs), dtype=np.float32)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic action(s) for raw observation(s) (obs_dim,) or (batch, obs_dim), float32."""
        action, _ = self.model.predict(self.normalize(obs), deterministic=True)
        return np.asarray(action, dtype=np.float32)

    def make_env(self, env_id: str | None = None, **kwargs: Any) -> gym.Env[np.ndarray, np.ndarray]:
        """The environment this policy acts in, not randomised: :func:`make_residual_env` of
        ``env_id`` (default: the training's) with the training's residual filter frequency and
        base controller (:data:`BASE_CONTROLLER_KWARGS` of its environment kwargs), plus ``kwargs``
        (further H5MotionEnv kwargs, e.g. a perturbation)."""
        trained = self.settings["env_kwargs"]
        # Gains left empty are the defaults; a controller of None (bare) is kept.
        base = {
            k: trained[k] for k in BASE_CONTROLLER_KWARGS if k in trained and (trained[k] or "gains" not in k)
        }
        return make_residual_env(
            env_id or self.settings["env_id"],
            None,
            omega_rad_s=self.settings["residual_omega_rad_s"],
            **base,
            **kwargs,
        )


def load_policy(directory: str | Path) -> ResidualPolicy:
    """Load a trained residual from its directory (see the module docstring), on the CPU.

    Raises:
        H5GymError: the directory lacks ``model.zip`` or ``settings.json``, or names an unknown
            algorithm.
        ImportError: stable-baselines3 is not installed (``make setup-rl``).
    """
    from stable_baselines3 import PPO, SAC

    algorithms: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC}
    directory = Path(directory)
    for name in ("model.zip", "settings.json"):
        if not (directory / name).is_file():
            raise H5GymError(
                f"{directory} holds no {name}: not a policy written by scripts/train_residual.py"
            )
    settings = json.loads((directory / "settings.json").read_text())
    algo = str(settings.get("algo", "")).lower()
    if algo not in algorithms:
        raise H5GymError(f"{directory}/settings.json: unknown algo {algo!r} (known: {', '.join(algorithms)})")
    model = algorithms[algo].load(directory / "model.zip", device="cpu")
    normalizer = None
    if (directory / "vecnormalize.pkl").is_file():
        # VecNormalize.load without an environment: the file is the pickled wrapper minus its venv.
        with open(directory / "vecnormalize.pkl", "rb") as f:
            normalizer = pickle.load(f)
        normalizer.training = False
    return ResidualPolicy(model, normalizer, settings)
