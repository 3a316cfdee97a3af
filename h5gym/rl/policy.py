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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from h5gym.controllers import DEFAULT_CONTROLLER
from h5gym.envs import BUILTIN_ENVS, motion_controller_gains
from h5gym.errors import H5GymError
from h5gym.rl.multi import MultiMotionEnv
from h5gym.rl.observation import BalanceObservation, CompensatorObservation
from h5gym.rl.randomization import PerturbationRandomizer, Randomization
from h5gym.rl.smoothing import DEFAULT_OMEGA_RAD_S, ResidualFilter
from h5gym.wrappers import ControlledEnv

#: Environment kwargs of a training that choose the base controller under the residual; a trained
#: policy's environment takes them from its ``settings.json`` (the others are the training's
#: perturbations).
BASE_CONTROLLER_KWARGS = ("controller", "controller_gains", "compensator", "compensator_gains")

if TYPE_CHECKING:
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.vec_env import VecNormalize


#: The observation layouts a residual's environment can have: ``compensator`` (the environment's,
#: the filter's state and :data:`~h5gym.rl.observation.EXTRA_OBSERVATION`; the first policies) and
#: ``balance`` (that plus :data:`~h5gym.rl.observation.BALANCE_OBSERVATION`).
OBSERVATIONS = ("compensator", "balance")
#: The name ``--base none`` and the settings give bare playback (``controller=None``).
NO_BASE = "none"


def make_residual_env(
    env_id: str | Sequence[str],
    randomization: Randomization | None = None,
    *,
    omega_rad_s: float = DEFAULT_OMEGA_RAD_S,
    observation: str = "balance",
    base_gains: Mapping[str, float] | None = None,
    **kwargs: Any,
) -> gym.Env[np.ndarray, np.ndarray]:
    """The environment a residual acts in.

    ``gymnasium.make(env_id, **kwargs)`` (with its balance controller: the torso compliance unless
    ``controller=`` says otherwise), domain-randomised when ``randomization`` is given
    (:class:`PerturbationRandomizer`); several ids make one :class:`~h5gym.rl.multi.MultiMotionEnv`
    (a motion per episode). Then the action smoothed (:class:`ResidualFilter`, natural frequency
    ``omega_rad_s``, rad/s) and the observation extended with the compensator's state
    (:class:`CompensatorObservation`) and, for ``observation="balance"``, the balance state
    (:class:`BalanceObservation`). ``base_gains``, without ``controller_gains``: each
    environment's controller gains are these under its motion file's ``controller:`` block (in
    place of the controller's defaults).

    Raises:
        H5GymError: an unknown observation layout, or what the environments refuse.
    """
    if observation not in OBSERVATIONS:
        raise H5GymError(f"unknown observation layout {observation!r} (known: {', '.join(OBSERVATIONS)})")
    ids = [env_id] if isinstance(env_id, str) else list(env_id)
    envs: list[gym.Env[np.ndarray, np.ndarray]] = []
    for one in ids:
        given = dict(kwargs)
        if base_gains is not None and given.get("controller_gains") is None:
            controller = given.get("controller", DEFAULT_CONTROLLER)
            motion = given.get("motion", BUILTIN_ENVS.get(one))
            on_file = motion_controller_gains(motion, controller) if motion and controller else {}
            given["controller_gains"] = {**base_gains, **on_file}
        env: gym.Env[np.ndarray, np.ndarray] = gym.make(one, **given)
        envs.append(PerturbationRandomizer(env, randomization) if randomization is not None else env)
    env = envs[0] if len(envs) == 1 else MultiMotionEnv(envs)
    env = CompensatorObservation(ResidualFilter(env, omega_rad_s))
    return BalanceObservation(env) if observation == "balance" else env


def base_of(env: gym.Env[Any, Any]) -> dict[str, Any]:
    """The base controller under a residual's environment: ``{"controller": name or "none",
    "gains": {...}}`` (every gain, the defaults included; for several motions, the first's)."""
    while True:
        if isinstance(env, MultiMotionEnv):
            env = env.envs[0]
        elif isinstance(env, ControlledEnv):
            return {"controller": env.controller.name, "gains": dict(env.controller.gains())}
        elif isinstance(env, gym.Wrapper):
            env = env.env
        else:
            return {"controller": NO_BASE, "gains": {}}


def recorded_gains(base: Mapping[str, Any]) -> dict[str, float] | None:
    """Every gain of a recorded base (``settings.json``'s ``base``): its controller built from the
    record, so that a gain added after the training takes the value its controller gives such a
    record (the DCM stabilizer's ``swing_force_gain`` that of ``force_gain``); None when the
    controller cannot be built from the record (bare playback, the online controller's
    ``base.*`` entries)."""
    from h5gym.controllers import make_controller

    try:
        return dict(make_controller(str(base["controller"]), **base["gains"]).gains())
    except (H5GymError, TypeError):
        return None


def gains_mismatch(trained: Mapping[str, float], now: Mapping[str, float]) -> str | None:
    """The gains that differ between two bases' gains ("k_p 3 -> 4, ..."), or None."""
    keys = sorted(set(trained) | set(now))
    diff = [f"{k} {trained.get(k)} -> {now.get(k)}" for k in keys if trained.get(k) != now.get(k)]
    return ", ".join(diff) if diff else None


def policy_base(settings: Mapping[str, Any]) -> str:
    """The base controller's name a policy's ``settings.json`` records (``"none"``: bare playback;
    the first policies, without a ``base`` entry: from their environment kwargs)."""
    base = settings.get("base")
    if base is not None:
        return str(base["controller"])
    kwargs = settings["env_kwargs"]
    if kwargs.get("compensator", True) is False or ("controller" in kwargs and kwargs["controller"] is None):
        return NO_BASE
    return str(kwargs.get("controller") or "torso_compliance")


@dataclass(frozen=True)
class ResidualPolicy:
    """A trained residual as a deterministic function of the raw observation.

    Attributes:
        model: the stable-baselines3 model.
        normalizer: its ``VecNormalize`` (observation statistics, not training), or None.
        settings: the training settings (``settings.json``).
        directory: where it was loaded from (named in the refusals), or None.
    """

    model: BaseAlgorithm
    normalizer: VecNormalize | None
    settings: dict[str, Any]
    directory: Path | None = None

    @property
    def base(self) -> str:
        """The base controller's name it was trained on (``"none"``: bare playback)."""
        return policy_base(self.settings)

    @property
    def actions(self) -> str:
        """The action space's name (``H5MotionEnv``'s ``actions``)."""
        return str(self.settings["env_kwargs"].get("actions", "torso"))

    @property
    def env_ids(self) -> list[str]:
        """The environments it was trained on (several: one motion per episode)."""
        return list(self.settings.get("env_ids") or [self.settings["env_id"]])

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

    def _refuse(self, what: str) -> H5GymError:
        return H5GymError(f"policy {self.directory or '(in memory)'}: {what}")

    def make_env(self, env_id: str | None = None, **kwargs: Any) -> gym.Env[np.ndarray, np.ndarray]:
        """The environment this policy acts in, not randomised: :func:`make_residual_env` of
        ``env_id`` (default: the training's) with the training's residual filter frequency, base
        controller (:data:`BASE_CONTROLLER_KWARGS` of its environment kwargs), action space,
        engine and observation layout, plus ``kwargs`` (further H5MotionEnv kwargs, e.g. a
        perturbation).

        Raises:
            H5GymError: ``kwargs`` ask for another base controller or its gains, another action
                space, or the environment's observation or action differs from the model's
                (one line naming the mismatch).
        """
        trained = self.settings["env_kwargs"]
        if "controller" in kwargs or "compensator" in kwargs:
            asked = kwargs.pop(
                "controller", None if kwargs.pop("compensator", True) is False else "torso_compliance"
            )
            if (asked or NO_BASE) != self.base:
                raise self._refuse(f"trained on base {self.base!r}, not {asked or NO_BASE!r}")
        for key in ("controller_gains", "compensator_gains"):
            if key in kwargs and kwargs.pop(key) not in (None, trained.get(key)):
                raise self._refuse(f"trained on base {self.base!r} with its gains; {key} cannot change")
        if kwargs.get("actions", self.actions) != self.actions:
            raise self._refuse(f"trained with actions {self.actions!r}, not {kwargs['actions']!r}")
        # Gains left empty are the defaults; a controller of None (bare) is kept.
        base = {
            k: trained[k] for k in BASE_CONTROLLER_KWARGS if k in trained and (trained[k] or "gains" not in k)
        }
        for key in ("actions", "engine"):
            if key in trained:
                base.setdefault(key, trained[key])
        # The training's base gains under the motion files', whatever the defaults are now.
        record = self.settings.get("base")
        pinned = (
            record is not None
            and not {"controller_gains", "compensator_gains"} & set(base)
            and bool(record["gains"])
            and recorded_gains(record) is not None
        )
        env = make_residual_env(
            env_id or self.env_ids,
            None,
            omega_rad_s=self.settings["residual_omega_rad_s"],
            observation=self.settings.get("observation", {}).get("layout", "compensator"),
            base_gains=dict(record["gains"]) if pinned and record is not None else None,
            **{**base, **kwargs},
        )
        try:
            self.check(env)
        except H5GymError:
            env.close()
            raise
        return env

    def check(self, env: gym.Env[Any, Any]) -> None:
        """Refuse an environment whose base controller, gains, observation or action differ from
        the training's.

        Raises:
            H5GymError: one line naming the mismatch.
        """
        recorded = self.settings.get("base")
        if recorded is not None:
            now = base_of(env)
            if now["controller"] != recorded["controller"]:
                raise self._refuse(f"trained on base {recorded['controller']!r}, not {now['controller']!r}")
            diff = gains_mismatch(recorded_gains(recorded) or recorded["gains"], now["gains"])
            if diff is not None:
                raise self._refuse(f"trained on base {recorded['controller']!r} with other gains: {diff}")
        obs_shape, act_shape = self.model.observation_space.shape, self.model.action_space.shape
        if env.observation_space.shape != obs_shape:
            raise self._refuse(
                f"observation layout differs: the model takes {obs_shape}, the environment gives "
                f"{env.observation_space.shape}"
            )
        if env.action_space.shape != act_shape:
            raise self._refuse(
                f"action space differs: the model gives {act_shape}, "
                f"the environment takes {env.action_space.shape}"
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
    return ResidualPolicy(model, normalizer, settings, directory)
