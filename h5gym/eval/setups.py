"""The benchmark's setups: ways of playing a built-in motion in its registered environment.

- ``input``: the statically stable input motion played at speed, bare (``equilibrate=False``,
  ``controller=None``);
- ``open_loop``: the equilibrated motion, bare (``controller=None``);
- ``compensator``: the equilibrated motion with the paper's torso compliance
  (``controller="torso_compliance"``, the default);
- ``residual``: the compensator plus a trained RL residual (deterministic, with its
  ``VecNormalize`` statistics and its training's controller gains).

The labels are those of the benchmark's rows since before controllers were chosen by name.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym

from h5gym.controllers import DEFAULT_CONTROLLER
from h5gym.eval.rollout import Policy, rollout

if TYPE_CHECKING:
    from h5gym.rl.policy import ResidualPolicy

#: The setups, in the order of the benchmark's rows.
SETUPS = (
    "input",
    "open_loop",
    "compensator",
    "residual",
    "dcm",
    "online",
    "online_step",
    "online_timing",
    "online_contact",
    "online_lead",
    "online_push_lead",
    "online_fast_capture",
    "online_fast_capture_lead",
)
#: The setups the benchmark compares unless told otherwise.
DEFAULT_SETUPS = ("input", "open_loop", "compensator", "residual")
#: The online controller's gains of ``online_contact``: step adjustment on the contact schedule
#: from the measured sole forces (``online_lead`` adds a swing over its foothold by 60 % of the
#: swing, replans at 20 Hz; ``online_push_lead`` leads them only from the step adjustment's first
#: move on, so that a walk it never moves a foothold of is ``online_contact``'s at 20 Hz;
#: ``online_fast_capture`` adds the step adjustment at the control rate and a moved swing sole
#: over its foothold within 0.1 s; ``online_fast_capture_lead`` the step adjustment at the control
#: rate only, the moved swing led as ``online_push_lead`` leads it).
_CONTACT_GAINS = {"step_adjustment": 1.0, "state_weight": 0.0, "contact_timing": 1.0, "foot_blend_s": 0.1}
#: online_lead's gains with the swing led only once the step adjustment has moved a foothold.
_PUSH_LEAD_GAINS = {**_CONTACT_GAINS, "swing_lead": 0.6, "rate_hz": 20.0, "lead_after_push": 1.0}
#: Environment kwargs of the setups played by ``gymnasium.make`` (the residual's are its policy's).
SETUP_KWARGS: dict[str, dict[str, Any]] = {
    "input": {"equilibrate": False, "controller": None},
    "open_loop": {"controller": None},
    "compensator": {"controller": DEFAULT_CONTROLLER},
    "dcm": {"controller": "dcm"},
    "online": {"controller": "online"},
    "online_step": {
        "controller": "online",
        "controller_gains": {"step_adjustment": 1.0, "state_weight": 0.0},
    },
    "online_timing": {
        "controller": "online",
        "controller_gains": {"step_adjustment": 1.0, "state_weight": 0.0, "step_timing": 1.0},
    },
    "online_contact": {"controller": "online", "controller_gains": dict(_CONTACT_GAINS)},
    "online_lead": {
        "controller": "online",
        "controller_gains": {**_CONTACT_GAINS, "swing_lead": 0.6, "rate_hz": 20.0},
    },
    "online_push_lead": {"controller": "online", "controller_gains": dict(_PUSH_LEAD_GAINS)},
    "online_fast_capture": {
        "controller": "online",
        "controller_gains": {**_PUSH_LEAD_GAINS, "fast_capture": 1.0, "retarget_s": 0.1},
    },
    "online_fast_capture_lead": {
        "controller": "online",
        "controller_gains": {**_PUSH_LEAD_GAINS, "fast_capture": 1.0},
    },
}

_POLICIES: dict[str, ResidualPolicy] = {}


def residual_policy(directory: str | Path) -> ResidualPolicy:
    """The residual policy of ``directory``, loaded once per process (torch on one thread)."""
    key = str(directory)
    if key not in _POLICIES:
        import torch

        from h5gym.rl import load_policy

        torch.set_num_threads(1)
        _POLICIES[key] = load_policy(directory)
    return _POLICIES[key]


def setup_policy(setup: str, policy_dir: str | Path) -> Policy | None:
    """The action source of ``setup``: the residual policy, or None (zero action)."""
    return residual_policy(policy_dir) if setup == "residual" else None


def setup_env(setup: str, env_id: str, kwargs: Mapping[str, Any], policy_dir: str | Path) -> gym.Env:
    """The environment of ``setup`` for ``env_id`` with the scenario's H5MotionEnv ``kwargs``.

    Raises:
        ValueError: an unknown setup.
    """
    if setup == "residual":
        return residual_policy(policy_dir).make_env(env_id, **kwargs)
    if setup not in SETUP_KWARGS:
        raise ValueError(f"unknown controller {setup!r} (known: {', '.join(SETUPS)})")
    return gym.make(env_id, **SETUP_KWARGS[setup], **kwargs)


def play_setup(
    setup: str, env_id: str, kwargs: Mapping[str, Any], seed: int, policy_dir: str | Path
) -> dict[str, Any]:
    """One episode of ``setup`` (:func:`setup_env`, :func:`setup_policy`); its metrics
    (:meth:`~h5gym.eval.EpisodeRecord.metrics`)."""
    env = setup_env(setup, env_id, kwargs, policy_dir)
    try:
        record, _ = rollout(env, setup_policy(setup, policy_dir), seed=seed)
    finally:
        env.close()
    return record.metrics()
