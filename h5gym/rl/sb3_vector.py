"""A Gymnasium vector environment presented as a stable-baselines3 ``VecEnv`` (the ``rl`` extra).

stable-baselines3 (SB3) trains on its own :class:`~stable_baselines3.common.vec_env.VecEnv`, not
on a :class:`gymnasium.vector.VectorEnv`; :class:`SB3VecEnv` turns one into the other, so that
PPO steps the vectorised MuJoCo environment (:class:`~h5gym.envs.vector.H5MotionVectorEnv`, N
worlds per Python call) directly::

    venv = gymnasium.make_vec("H5Walk-v0", num_envs=16, vectorization_mode="vector_entry_point",
                              engine="mujoco")
    model = PPO("MlpPolicy", VecMonitor(SB3VecEnv(venv)))

The two APIs differ in

- ``reset``: SB3's returns the observations only (the infos go to ``reset_infos``) and takes its
  seeds and options from :meth:`~stable_baselines3.common.vec_env.VecEnv.seed` and
  :meth:`~stable_baselines3.common.vec_env.VecEnv.set_options`;
- ``step``: SB3's is ``step_async`` then ``step_wait``, returns ``dones`` (terminated or
  truncated) and one info dict per environment (Gymnasium: one dict of arrays with ``_key``
  masks), with ``TimeLimit.truncated`` (truncated and not terminated);
- the autoreset: Gymnasium 1.x resets an environment at the step *after* its episode ended
  (next-step mode: that step ignores its action and returns the new episode's first
  observation, reward 0); SB3 resets it in the same step: the observation returned with
  ``done`` is the new episode's first one and the last one of the ended episode is
  ``info["terminal_observation"]``. The adapter resets the ended environments at once, through
  Gymnasium's ``reset(options={"reset_mask": ...})`` (which also cancels their pending
  next-step reset), so no step of SB3's is spent on an autoreset.

The vector environment must use the next-step autoreset and take ``reset_mask``
(:class:`~h5gym.envs.vector.H5MotionVectorEnv`, Gymnasium's ``SyncVectorEnv``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv

from h5gym.errors import H5GymError

try:
    from stable_baselines3.common.vec_env import VecEnv
    from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn
except ImportError as error:  # the rl extra
    raise H5GymError(
        "h5gym.rl.sb3_vector needs stable-baselines3: install the rl extra with `make setup-rl`"
    ) from error

__all__ = ["SB3VecEnv", "infos_per_env"]


class SB3VecEnv(VecEnv):
    """A Gymnasium :class:`~gymnasium.vector.VectorEnv` with next-step autoreset as an SB3 ``VecEnv``.

    See the module docstring for the conversion. Rewards come out as float32 (as SB3's
    ``DummyVecEnv`` gives them), observations as the vector environment's.

    Args:
        venv: the vector environment (next-step autoreset, ``reset_mask`` supported).
        info_keys: the keys of the vector environment's ``info`` copied into the per-environment
            dicts (None: all); ``TimeLimit.truncated`` and ``terminal_observation`` are always
            there.

    Raises:
        H5GymError: a vector environment with another autoreset mode.
    """

    def __init__(self, venv: VectorEnv, info_keys: Sequence[str] | None = None) -> None:
        mode = venv.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        if mode != AutoresetMode.NEXT_STEP:
            raise H5GymError(
                f"SB3VecEnv: the vector environment's autoreset mode is {mode}, it converts the "
                "next-step one (Gymnasium's default)"
            )
        self.venv = venv
        self.info_keys = None if info_keys is None else tuple(info_keys)
        self._actions: np.ndarray | None = None
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)

    # ----------------------------------------------------------------------------------------------
    # stepping

    def reset(self) -> VecEnvObs:
        """Reset every environment with the seeds and options set since the last reset."""
        options = [o for o in self._options if o]
        if options and (len(options) != self.num_envs or any(o != options[0] for o in options)):
            raise H5GymError(
                "SB3VecEnv: the vector environment takes one set of reset options for all environments"
            )
        # Gymnasium's vector environments take one seed per environment (typed as an int only).
        seeds: Any = list(self._seeds)
        obs, info = self.venv.reset(seed=seeds, options=dict(options[0]) if options else None)
        self.reset_infos = infos_per_env(info, self.num_envs, self.info_keys)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Keep the actions (N, ...) for :meth:`step_wait`."""
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        """Step every environment; those whose episode ended are reset in this step (SB3's
        convention): their returned observation is the new episode's first, the ended one's last
        is their info's ``terminal_observation``."""
        if self._actions is None:
            raise H5GymError("SB3VecEnv: step_wait() without step_async()")
        obs, reward, terminated, truncated, info = self.venv.step(self._actions)
        self._actions = None
        dones = np.logical_or(terminated, truncated)
        infos = infos_per_env(info, self.num_envs, self.info_keys)
        for i, (term, trunc) in enumerate(zip(terminated.tolist(), truncated.tolist(), strict=True)):
            infos[i]["TimeLimit.truncated"] = trunc and not term
        if dones.any():
            obs = np.array(obs, copy=True)
            ended = np.flatnonzero(dones).tolist()
            for i in ended:
                infos[i]["terminal_observation"] = obs[i].copy()
            first, reset_info = self.venv.reset(options={"reset_mask": dones.copy()})
            obs[dones] = first[dones]
            reset_infos = infos_per_env(reset_info, self.num_envs, self.info_keys)
            for i in ended:
                self.reset_infos[i] = reset_infos[i]
        return obs, np.asarray(reward, dtype=np.float32), dones, infos

    def close(self) -> None:
        """Close the vector environment."""
        self.venv.close()

    # ----------------------------------------------------------------------------------------------
    # the sub-environments

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """An attribute of each environment ``indices``: the sub-environments' through
        Gymnasium's ``get_attr`` where the vector environment has one (``SyncVectorEnv``), else
        the vector environment's own, the same for all (its sub-environments are not objects)."""
        rows = list(self._get_indices(indices))
        get = getattr(self.venv, "get_attr", None)
        if get is not None:
            values = get(attr_name)
            return [values[i] for i in rows]
        return [getattr(self.venv, attr_name)] * len(rows)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute of environments ``indices`` (of the vector environment itself when
        its sub-environments are not objects: then for all of them only)."""
        rows = list(self._get_indices(indices))
        get, set_ = getattr(self.venv, "get_attr", None), getattr(self.venv, "set_attr", None)
        if get is not None and set_ is not None:
            values = list(get(attr_name))
            for i in rows:
                values[i] = value
            set_(attr_name, values)
        elif sorted(rows) == list(range(self.num_envs)):
            setattr(self.venv, attr_name, value)
        else:
            raise H5GymError(
                f"SB3VecEnv: {attr_name} is the vector environment's: set it for all environments"
            )

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        """Call a method of environments ``indices`` (the sub-environments of a ``SyncVectorEnv``;
        of the vector environment itself, once, when its sub-environments are not objects and
        ``indices`` is all of them)."""
        rows = list(self._get_indices(indices))
        envs = getattr(self.venv, "envs", None)
        if envs is not None:
            return [envs[i].get_wrapper_attr(method_name)(*method_args, **method_kwargs) for i in rows]
        if sorted(rows) != list(range(self.num_envs)):
            raise H5GymError(
                f"SB3VecEnv: {method_name} is the vector environment's (its sub-environments are not "
                "objects): call it for all environments"
            )
        return [getattr(self.venv, method_name)(*method_args, **method_kwargs)] * len(rows)

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """Whether environments ``indices`` are wrapped in ``wrapper_class`` (False for
        sub-environments that are not objects)."""
        from stable_baselines3.common.env_util import is_wrapped

        rows = list(self._get_indices(indices))
        envs = getattr(self.venv, "envs", None)
        if envs is None:
            return [False] * len(rows)
        return [is_wrapped(envs[i], wrapper_class) for i in rows]


def infos_per_env(
    info: dict[str, Any], num_envs: int, keys: Sequence[str] | None = None
) -> list[dict[str, Any]]:
    """Gymnasium's vector ``info`` (a dict of arrays, each with its ``_key`` mask; nested dicts
    the same) as one dict per environment, SB3's form: each key's entry for the environments
    its mask selects (all of them without a mask). ``keys``: the top-level keys kept (None: all)."""
    out: list[dict[str, Any]] = [{} for _ in range(num_envs)]
    for key, value in info.items():
        if key.startswith("_") or (keys is not None and key not in keys):
            continue
        mask = info.get("_" + key)
        rows = range(num_envs) if mask is None else np.flatnonzero(mask).tolist()
        if isinstance(value, dict):
            nested = infos_per_env(value, num_envs)
            for i in rows:
                out[i][key] = nested[i]
        else:
            for i in rows:
                out[i][key] = value[i]
    return out
