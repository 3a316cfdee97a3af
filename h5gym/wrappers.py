"""Gymnasium wrappers of the H5 environments: a balance controller beside the environment.

:class:`ControlledEnv` runs any :class:`~h5gym.controllers.Controller`: after ``reset`` and after
every step it hands the controller the step's ``info`` and applies the returned command during the
next step (the torso offset goes to the environment's ``compensation_m``, added to the agent's
action; the foot adjustments and the torso tilt to ``foot_adjustment`` and ``torso_tilt_rad``).
:class:`TorsoCompliance` is the paper's online torso-position compliance (section 4.4) as such a
wrapper, kept under its public name.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, SupportsFloat

import gymnasium as gym
import numpy as np

from h5gym.controllers import DEFAULT_GAINS, Command, Controller, TorsoComplianceController
from h5gym.envs.h5_motion import H5MotionEnv
from h5gym.envs.plan import MotionPlan
from h5gym.errors import H5GymError

if TYPE_CHECKING:
    from h5gym.envs.mujoco_step import CompiledStep

__all__ = ["DEFAULT_GAINS", "ControlledEnv", "FootholdOffset", "TorsoCompliance"]

#: A foothold is moved again only when the request differs from its last move by more, m.
FOOTHOLD_TOLERANCE_M = 0.005


class FootholdOffset:
    """The ``torso+step`` action's foothold offset, applied through a stepping controller's
    ``move_footholds(first, move, time_s)`` (:class:`~h5gym.controllers.OnlineReequilibration`).

    At each step, the next foothold (the first whose touchdown is at least the controller's
    ``min_adjust_time_s`` away) is put at the plan's position plus the request (world x, y, m),
    each axis bounded by the controller's ``max_step_shift_m`` and the lateral distance to the other
    sole's planned landing kept at least ``min_step_width_m``; it moves only when the request
    changed by more than :data:`FOOTHOLD_TOLERANCE_M` since its last move. The offsets add to the
    controller's own step adjustment, if any.
    """

    def __init__(self, move: Callable[[int, tuple[float, float], float], None], plan: MotionPlan, gains: Any):
        from h5gym.motion.registry import get_plugin

        meta = plan.traj.meta
        try:
            plugin = get_plugin(str(meta["plugin"]))()
            params = plugin.Params.model_validate(meta.get("params", {}))
        except (KeyError, H5GymError, ValueError):
            self.steps: tuple[Any, ...] = ()
        else:
            self.steps = tuple(plugin.footholds(params, plan.robot, list(plan.scene)))
        self._move, self._gains = move, gains
        self.reset()

    def reset(self) -> None:
        """No foothold moved."""
        self._offsets = np.zeros((len(self.steps), 2))

    def request(self, offset: np.ndarray, time_s: float) -> None:
        """Move the next foothold to the plan's plus ``offset`` (world x, y, m), within the bounds."""
        g = self._gains
        j = next((k for k, s in enumerate(self.steps) if s.land_s - time_s >= g.min_adjust_time_s), None)
        if j is None:
            return
        step = self.steps[j]
        wanted = np.clip(np.asarray(offset, dtype=float), -g.max_step_shift_m, g.max_step_shift_m)
        other = next((s for s in reversed(self.steps[:j]) if s.limb != step.limb), None)
        if other is not None:
            side = 1.0 if step.position[1] > other.position[1] else -1.0
            inward = side * (step.position[1] - other.position[1]) - g.min_step_width_m
            wanted[1] = max(side * wanted[1], -max(inward, 0.0)) * side
        move = wanted - self._offsets[j]
        if np.abs(move).max() <= FOOTHOLD_TOLERANCE_M:
            return
        self._move(j, (float(move[0]), float(move[1])), time_s)
        self._offsets[j:] += move  # the controller moves the later footholds with it (shift_later)


class ControlledEnv(gym.Wrapper[np.ndarray, np.ndarray, np.ndarray, np.ndarray]):
    """An H5 environment with a balance controller: the agent's action adds to the controller's command.

    ``info`` gains the controller's entries (see each controller) and ``controller`` (its name);
    ``info["compensation_m"]`` is the controller's torso offset applied during the step. A
    controller with a ``bind(plan)`` method (one that re-plans, like ``"online"``) gets the
    environment's :class:`~h5gym.envs.plan.MotionPlan` once, here.

    The plain torso compliance (:class:`~h5gym.controllers.TorsoComplianceController`) on the
    MuJoCo environment's compiled step (:mod:`h5gym.envs.mujoco_step`) runs in its kernel: at each
    reset its state is handed to the compiled step (:meth:`CompiledStep.take_law
    <h5gym.envs.mujoco_step.CompiledStep.take_law>`), which computes the same command in compiled
    code; a step that takes the environment's Python path hands it back, and the controller's
    ``command`` goes on for the rest of the episode. Meanwhile the controller's tracker holds the
    state of the hand-off.

    Args:
        env: an :class:`~h5gym.envs.h5_motion.H5MotionEnv`, possibly wrapped.
        controller: the controller (:func:`h5gym.controllers.make_controller` makes one by name).

    Raises:
        H5GymError: ``env`` is not an H5 environment.
    """

    def __init__(self, env: gym.Env[np.ndarray, np.ndarray], controller: Controller) -> None:
        super().__init__(env)
        if not isinstance(env.unwrapped, H5MotionEnv):
            raise H5GymError(
                f"{type(self).__name__} wraps an H5MotionEnv, got {type(env.unwrapped).__name__}"
            )
        self.controller = controller
        self._base: H5MotionEnv = env.unwrapped
        self.dt = 1.0 / self._base.control_hz
        bind = getattr(controller, "bind", None)
        if callable(bind):
            bind(self._base.plan)
        #: The ``torso+step`` action's foothold offsets (None for the other action spaces).
        self.footholds: FootholdOffset | None = None
        if self._base.actions == "torso+step":
            move = getattr(controller, "move_footholds", None)
            if not callable(move):
                raise H5GymError(
                    f"actions='torso+step' moves footholds: controller {controller.name!r} cannot "
                    "(use controller='online')"
                )
            self.footholds = FootholdOffset(move, self._base.plan, getattr(controller, "params", None))
        #: The compiled step running the controller's law this episode (None: its ``command``).
        self._law: CompiledStep | None = None

    def _apply(self, command: Command, info: dict[str, Any]) -> None:
        info.update(command.entries)
        info["controller"] = self.controller.name
        self._base.compensation_m = np.asarray(command.torso_offset_m, dtype=float)
        self._base.foot_adjustment = dict(command.feet)
        self._base.torso_tilt_rad = np.asarray(command.torso_tilt_rad, dtype=float)
        self._base.torso_tilt_pivot = command.torso_tilt_pivot
        if self._base.render_mode is not None and self._base.config.render_overlay:
            # The video draws the measured capture point and the coming footholds, where known.
            marks: dict[str, Any] = {}
            if "dcm" in info:
                marks["capture_point"] = np.asarray(info["dcm"], dtype=float)[:2]
            footholds = getattr(self.controller, "overlay_footholds", None)
            if callable(footholds):
                marks["footholds"] = footholds(float(info["time_s"]))
            self._base.overlay_marks = marks

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the environment, then the controller from the first ``info``."""
        self._base.compensation_m = np.zeros(2)
        if self.footholds is not None:
            self.footholds.reset()
        if self._law is not None:
            self._law.drop_law(self.controller)  # type: ignore[arg-type]
            self._law = None
        obs, info = self.env.reset(seed=seed, options=options)
        self._apply(self.controller.reset(info, self.dt), info)
        base, compiled = self._base, self._base._compiled
        if (
            compiled is not None
            and type(self.controller) is TorsoComplianceController
            and base.use_compiled_step
            and base._noiseless
        ):
            compiled.take_law(self.controller)
            self._law = compiled
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step with the current command, then compute the next one from the step's measurements."""
        law = self._law
        if law is not None:
            law.law_ran = False
        obs, reward, terminated, truncated, info = self.env.step(action)
        if law is not None:
            if law.law_ran:  # the command computed and applied in the compiled step
                return obs, reward, terminated, truncated, info
            law.drop_law(self.controller)  # type: ignore[arg-type]
            self._law = None
        if self.footholds is not None and not (terminated or truncated):
            self.footholds.request(self._base.step_request_m, float(info["time_s"]))
        self._apply(self.controller.command(info), info)
        return obs, reward, terminated, truncated, info


class TorsoCompliance(ControlledEnv):
    """The paper's online torso-position compliance as a wrapper (:mod:`h5gym.controllers.torso_compliance`).

    ``info`` gains ``zmp_filtered`` (p̄, m, (2,)), ``zmp_command`` (p_cmd, m, (2,)) and
    ``compensation_next_m`` (the offset of the next step, m, (2,)).

    Args:
        env: an :class:`~h5gym.envs.h5_motion.H5MotionEnv`, possibly wrapped.
        **gains: :class:`~h5gym.controllers.TorsoComplianceGains` (``k_zmp``, ``k_p``, ``k_d``,
            ``zmp_filter_s``, ``leak_rad_s``, ``leak_damping``, ``max_offset_m``).
    """

    def __init__(self, env: gym.Env[np.ndarray, np.ndarray], **gains: float) -> None:
        super().__init__(env, TorsoComplianceController(**gains))

    def __getattr__(self, name: str) -> Any:
        """The gains by name (``wrapper.k_zmp``), as before the controller interface."""
        if name in DEFAULT_GAINS:
            return getattr(self.controller.params, name)  # type: ignore[attr-defined]
        raise AttributeError(f"{type(self).__name__} has no attribute {name!r}")
