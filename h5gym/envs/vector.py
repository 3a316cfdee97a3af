"""The H5 environments vectorised natively in MuJoCo: N worlds stepped per Python call.

``gymnasium.make_vec("H5Walk-v0", num_envs=N, vectorization_mode="vector_entry_point",
engine="mujoco")`` builds :class:`H5MotionVectorEnv`: a :class:`gymnasium.vector.VectorEnv` of N
copies of :class:`~h5gym.envs.h5_motion.H5MotionEnv`, in bare playback or (``controller=
"torso_compliance"``) with the paper's torso compliance, whose physics is one ``mujoco.rollout``
call per control step for all N worlds (:class:`~h5gym.sim.mujoco_vec.MujocoBatch`) and whose servo
targets, torso-offset IK, sensing, observation, reward, fall test and controller loop over the N
worlds in compiled kernels (:mod:`h5gym.envs.vector_kernels`, numba: one call each per step for all
of them). The sole sensing comes from MuJoCo's own sensors
(:func:`~h5gym.sim.mujoco_vec.add_env_sensors`).

In bare playback each sub-environment is the single environment with ``engine="mujoco",
controller=None`` and ``world_options={"cold_start_runs": True}`` (the solver's warm start cleared
at each control step, as a rollout starts): same spaces, same episodes for the same seeds and
actions (tests/test_mujoco_vec.py): the states, terminations, truncations and observations bit for
bit, ``info["cog"]`` to 1e-12 m (the kernel's forward kinematics against Pinocchio's) and the
rewards to 1e-12 (the sensed wrench summed by MuJoCo's sensors, the errors' norms). With the
torso compliance it is that environment with ``controller="torso_compliance"`` (same gains, the
motion file's by default) to rounding: the controller feeds the sensed ZMP, whose last bits
differ, back into the physics (about 1e-14 m in the positions and offsets of walks that do not
fall, the same terminations and truncations; tests/test_vector_controller.py); its COG and COG
velocity come from the compiled forward kinematics, to 1e-12 of Pinocchio's.
Autoreset is Gymnasium's next-step mode (``metadata["autoreset_mode"]``): the step after an episode
ends resets that environment and ignores its action (reward 0, not terminated, not truncated).

Supported: bare playback and the torso compliance, ``actions="torso"`` with or without
``joint_residual``, fixed and random pushes, ``mass_scale``, ``floor_friction``, the servo and
reward knobs, ``world_options``. Not supported (one clear error at construction): another balance
controller, sensor noise, model and floor errors drawn per episode (``link_mass_error``,
``floor_height_error_m``), the ``torso+feet`` and ``torso+step`` actions, rendering, robots with
numerically solved limbs or with joints other than a free-flyer root and revolute ones.

Per step, ``info`` holds per-environment arrays (each with Gymnasium's ``_key`` mask): ``time_s``,
``zmp_measured``, ``zmp_desired``, ``cog``, ``cog_desired``, ``cog_velocity_desired``,
``torso_position``, ``torso_position_desired``, ``torso_offset_m``, ``normal_force``, ``fallen``,
``ik_failed`` and the reward terms, and with the torso compliance ``cog_velocity``,
``cog_height_m``, ``k_cog``, ``compensation_m``, ``zmp_filtered``, ``zmp_command`` and
``compensation_next_m``, as the single environment's keys of those names (the patches' centres of
pressure: :meth:`MujocoBatch.cop <h5gym.sim.mujoco_vec.MujocoBatch.cop>` of
:attr:`H5MotionVectorEnv.batch`; in bare playback the measured COG velocity is not computed).
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from h5gym.controllers.torso_compliance import TorsoComplianceGains
from h5gym.dynamics.kinematics import LIMIT_TOL_RAD
from h5gym.dynamics.zmp import GRAVITY
from h5gym.envs import _UNSET
from h5gym.envs.config import EnvConfig
from h5gym.envs.h5_motion import H5MotionEnv
from h5gym.envs.perturbations import Push
from h5gym.envs.plan import IkLimb
from h5gym.envs.reward import REWARD_TERMS
from h5gym.envs.sensors import SensorNoise
from h5gym.errors import EnvConfigError, H5GymError
from h5gym.sim.engine import EngineUnavailableError, engine_available
from h5gym.sim.world import CONTACT_FORCE_THRESHOLD_N

__all__ = ["SUPPORTED", "H5MotionVectorEnv", "make_vector_env"]

#: The balance controller the vectorised environment runs (besides bare playback).
CONTROLLER = "torso_compliance"
#: What the vectorised environment plays, for its error messages.
SUPPORTED = (
    f"bare playback (controller=None) or controller={CONTROLLER!r}, with actions='torso' "
    "(joint_residual allowed) and pushes"
)
#: The reset options the vectorised environment takes (the others change the world per episode).
RESET_OPTIONS_KEPT = ("push",)


def make_vector_env(
    num_envs: int = 1,
    motion: str | Path = "walk",
    *,
    controller: Any = _UNSET,
    controller_gains: Mapping[str, float] | None = None,
    compensator: bool | None = None,
    compensator_gains: Mapping[str, float] | None = None,
    **kwargs: Any,
) -> H5MotionVectorEnv:
    """The ``vector_entry_point`` of the H5 environments: :class:`H5MotionVectorEnv`.

    Takes the single environment's keyword arguments; ``engine="mujoco"`` is required. The
    controller is None (bare playback) unless given: ``"torso_compliance"`` (or the older
    ``compensator=True``) is the one the vectorised environment runs, with ``controller_gains``
    (default: the motion file's ``controller:`` block for it).

    Raises:
        H5GymError: another controller, another engine or an unsupported option (one line,
            naming what is supported).
        EngineUnavailableError: MuJoCo is not installed (names ``make setup-mujoco``).
    """
    from h5gym.envs import controller_choice, motion_controller_gains

    controller, controller_gains = controller_choice(
        controller, controller_gains, compensator, compensator_gains, default=None
    )
    if controller not in (None, CONTROLLER):
        raise H5GymError(
            f"the vectorised MuJoCo environment supports {SUPPORTED}, not controller={controller!r}: "
            "use gymnasium.make_vec(..., vectorization_mode='sync') for the other controllers"
        )
    if controller is not None and controller_gains is None:
        controller_gains = motion_controller_gains(motion, controller)
    if kwargs.get("engine") != "mujoco":
        raise H5GymError(
            "vectorization_mode='vector_entry_point' steps MuJoCo worlds: pass engine='mujoco' "
            "(the PyBullet environments vectorise with vectorization_mode='sync' or 'async')"
        )
    if not engine_available("mujoco") or importlib.util.find_spec("numba") is None:
        raise EngineUnavailableError(
            "the vectorised MuJoCo environment needs the optional extra h5gym[mujoco] (the mujoco "
            "and numba packages): run `make setup-mujoco`"
        )
    return H5MotionVectorEnv(
        num_envs, motion, controller=controller, controller_gains=controller_gains, **kwargs
    )


class H5MotionVectorEnv(VectorEnv[np.ndarray, np.ndarray, np.ndarray]):
    """N H5 environments, their MuJoCo worlds stepped by one rollout per step.

    See the module docstring for what it supports, its ``info`` and its autoreset.

    Args:
        num_envs: number of sub-environments N (≥ 1).
        motion: built-in motion name, motion file (YAML) or trajectory file (.npz).
        controller: None (bare playback) or ``"torso_compliance"``.
        controller_gains: the torso compliance's gains
            (:class:`~h5gym.controllers.torso_compliance.TorsoComplianceGains`; default ones).
        **kwargs: fields of :class:`~h5gym.envs.config.EnvConfig` (``engine="mujoco"``).

    Raises:
        EnvConfigError: an unknown, out-of-range or unsupported keyword argument.
        H5GymError: another controller or an unknown gain.
    """

    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}  # noqa: RUF012

    def __init__(
        self,
        num_envs: int,
        motion: str | Path = "walk",
        *,
        controller: str | None = None,
        controller_gains: Mapping[str, float] | None = None,
        **kwargs: Any,
    ) -> None:
        from h5gym.envs.vector_kernels import center_of_mass, contact_sensing, observe, servo_controls
        from h5gym.sim.mujoco_vec import MujocoBatch, add_env_sensors

        if int(num_envs) < 1:
            raise EnvConfigError(f"num_envs must be at least 1, got {num_envs}", field="num_envs")
        if controller not in (None, CONTROLLER):
            raise H5GymError(f"H5MotionVectorEnv: controller={controller!r}; it runs {SUPPORTED}")
        #: The torso compliance's gains (None: bare playback).
        self.controller_gains: TorsoComplianceGains | None = None
        if controller is not None:
            try:
                self.controller_gains = TorsoComplianceGains.from_mapping(controller_gains or {})
            except H5GymError as exc:
                raise H5GymError(f"{motion}: controller.{controller}: {exc}") from None
        cfg = EnvConfig.from_kwargs(kwargs, where="H5MotionVectorEnv")
        _check_supported(cfg)
        world_options = {**(cfg.world_options or {}), "cold_start_runs": True, "spec_edit": add_env_sensors}
        #: The single environment whose pieces (plan, servo targets, IK, fall test, reward, spaces)
        #: every sub-environment shares; its world's model is the batch's.
        self.template = H5MotionEnv(motion, config=cfg.replace(world_options=world_options))
        env = self.template
        _check_limbs(env)
        self.num_envs = int(num_envs)
        self.single_observation_space = env.observation_space
        self.single_action_space = env.action_space
        self.observation_space = batch_space(env.observation_space, self.num_envs)
        self.action_space = batch_space(env.action_space, self.num_envs)
        self.render_mode = None
        env.reset(seed=0)
        world = env.world
        assert world is not None
        self._settled_key = env.episode.world_key if env.episode is not None else None
        self.batch = MujocoBatch(world, self.num_envs)  # type: ignore[arg-type]
        self._settled_state, self._settled_sensordata = self.batch.read_state(world.data)  # type: ignore[attr-defined]
        #: The state columns of the observation's first rows: joint angles, joint rates, root
        #: quaternion, root angular velocity (the single environment's order).
        q_col, v_col = self.batch.q_columns, self.batch.v_columns
        self._obs_state_columns = np.concatenate([q_col[7:], v_col[6:], q_col[3:7], v_col[3:6]])
        # The single environment's per-step tables (shared, read only).
        self._q_servo, _ = env._servo.servo_targets(world.kp.copy())
        self._v_plan = env._servo.targets.v
        self._t_phys = env._t_phys
        self._last = env._last_step
        self._sub = env.substeps
        self._ramp = np.ascontiguousarray(env._ramp[:, 0])
        self._servo_controls: Any = servo_controls  # numba dispatchers: untyped calls
        self._kp, self._kd = world.kp.copy(), world.kd.copy()
        self._plan_rows, self._row_slices = env._plan_rows, env._plan_row_slices
        self._slanted, self._support_normal = env._slanted, env._support_normal
        self._any_slanted = bool(self._slanted.any())
        self._obs_ends = env._obs_ends
        # The plan's rows interpolated at the physics steps that end control steps (the first
        # and every sub-th, the last), as the single environment interpolates them each step.
        ends = np.unique(np.minimum(np.arange(env.max_episode_steps + 1) * self._sub, self._last))
        #: Row of those tables of each physics step (-1: a step no control step ends at).
        self._control_index = np.full(len(self._t_phys), -1, dtype=np.int64)
        self._control_index[ends] = np.arange(len(ends))
        t_end = self._t_phys[ends]
        f = t_end / env.plan.traj.dt
        i = np.minimum(f.astype(np.int64), len(env.plan.t) - 2)
        frac = (f - i)[:, None]
        self._rows_at = (1.0 - frac) * self._plan_rows[i] + frac * self._plan_rows[i + 1]
        self._nearest_at = i + (frac[:, 0] > 0.5)
        #: The observation's phase (time over the motion's duration).
        self._phase_at = t_end / self._t_phys[-1]
        self._weight = env._weight
        fall, w = env._fall, env.reward_weights
        #: The fall criterion and the reward weights as the observation kernel takes them.
        self._fall_params = np.array([world.floor_height, fall.min_torso_height_m, fall.max_tilt_rad])
        self._reward_weights = np.array(
            [w.healthy_reward, w.zmp_cost_weight, w.zmp_error_cap_m, w.cog_cost_weight, w.ctrl_cost_weight]
        )
        self._observe_kernel: Any = observe
        #: The sensor columns of the contact sensing kernel (MujocoBatch.sensing's sensors).
        self._robot_columns, self._patch_columns = _sensor_columns(self.batch.model, world.contact_names)
        self._contact_sensing: Any = contact_sensing
        q_plan = np.asarray(env._planned_quaternion)
        self._planned_z = _z_axes(q_plan)
        #: The tables of the compiled whole-body COG (Pinocchio's model).
        self._cog_tables = _cog_tables(env.plan.robot.model, env.plan.robot.name)
        self._center_of_mass: Any = center_of_mass
        self._no_rows = np.empty((0, 0))  # no velocities: the COG alone
        self._residual_columns = env._residual_columns
        self._joint_start = env._joint_start
        n = self._n_joints = len(env.plan.robot.joint_names)
        #: The torso-offset IK of all moved environments at once.
        self._ik = _BatchedOffsetIK(
            env.plan.ik_limbs, np.asarray(env.plan.torso, dtype=float), env.plan.traj.dt, self._t_phys, n
        )
        self._n_actions = env._n_actions
        # Per-environment state.
        nenv = self.num_envs
        self._k = np.zeros(nenv, dtype=np.int64)
        self._correction = np.zeros((nenv, n))
        self._offset = np.zeros((nenv, 2))
        self._ik_failed = np.zeros(nenv, dtype=bool)
        self._autoreset = np.zeros(nenv, dtype=bool)
        self._push_force = np.zeros((nenv, 3))
        self._push_steps = np.zeros(nenv, dtype=np.int64)
        self._pending: list[list[Push]] = [[] for _ in range(nenv)]
        self._next_push = np.full(nenv, math.inf)
        #: The controller's torso offset applied at each environment's next step, m, (N, 2).
        self._compensation = np.zeros((nenv, 2))
        if self.controller_gains is not None:
            from h5gym.envs.vector_kernels import torso_compliance

            g = self.controller_gains
            self._gains = np.array(
                [g.k_zmp, g.k_p, g.k_d, g.zmp_filter_s, g.leak_rad_s, g.leak_damping, g.max_offset_m]
            )
            #: The torso compliance's state: p̄ (world, m), δ (m), δ̇ (m/s), p_cmd (world, m), (N, 2).
            self._zmp_filtered, self._compliance_offset = np.zeros((nenv, 2)), np.zeros((nenv, 2))
            self._compliance_rate, self._zmp_command = np.zeros((nenv, 2)), np.zeros((nenv, 2))
            self._torso_compliance: Any = torso_compliance
        self._rngs: list[np.random.Generator | None] = [None] * nenv
        self._options: dict[str, Any] = {}
        self._all = np.arange(nenv)
        self._mask = np.ones(nenv, dtype=bool)
        self._mask.flags.writeable = False
        self._warm_up()

    def _warm_up(self) -> None:
        """Compile the kernels (or load them from numba's cache) on the settled posture, so that
        no step pays for it (reset puts every world there again)."""
        self.batch.state[:] = self._settled_state
        self.batch.sensordata[:] = self._settled_sensordata
        self._ik.correction(np.zeros(1, dtype=np.int64), np.full((1, 2), 1e-3))
        controls = np.empty((1, self._sub, self._n_joints))
        zero = np.zeros((1, self._n_joints))
        self._servo_controls(
            self._q_servo, self._v_plan, np.zeros(1, dtype=np.int64), self._ramp, zero, zero,
            self._kp, self._kd, self.template.control_hz, controls,
        )  # fmt: skip
        nenv, none = self.num_envs, np.zeros(self.num_envs, dtype=bool)
        self._observe(
            self.batch.configuration(), np.zeros((nenv, self._n_actions)), np.zeros(nenv, dtype=np.int64),
            none, restart=none, update=none,
        )  # fmt: skip

    # ----------------------------------------------------------------------------------------------
    # episodes

    def reset(
        self, *, seed: int | Sequence[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start every sub-environment's motion again.

        ``seed``: an int seeds sub-environment i with ``seed + i`` (as Gymnasium's
        :class:`~gymnasium.vector.SyncVectorEnv`), a sequence gives each its own (None entries
        leave one unseeded); ``options``: ``push`` as the single environment's, the same for all
        (the others change the world or the sensors per episode, which the shared world does not),
        and Gymnasium's ``reset_mask``, a bool array (N,): only those sub-environments are reset
        (their pending autoreset cancelled; the seeds of the others are ignored), the others'
        observations are their current ones and ``info``'s masks are ``reset_mask``.

        Raises:
            EnvConfigError: another option (nothing is reset).
            H5GymError: a ``reset_mask`` of another shape or type, or with no True entry.
        """
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is not None:
            mask = np.array(mask)  # a copy: made read-only for info's masks
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_ or not mask.any():
                raise H5GymError(
                    f"reset: options['reset_mask'] must be a bool array of shape ({self.num_envs},) with a "
                    f"True entry, got {mask.dtype} of shape {mask.shape}"
                )
        other = sorted(set(options) - set(RESET_OPTIONS_KEPT))
        if other:
            raise EnvConfigError(
                f"reset options: {', '.join(other)} not supported by the vectorised MuJoCo environment "
                f"(it takes {', '.join(RESET_OPTIONS_KEPT)}: one world model for all episodes)",
                field=other[0],
            )
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, int | np.integer):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise H5GymError(f"reset: {len(seeds)} seeds for {self.num_envs} environments")
        if mask is not None and self._rngs[0] is None:
            raise H5GymError("reset: options['reset_mask'] before a first reset() of every environment")
        rows = self._all if mask is None else np.flatnonzero(mask)
        for i in rows.tolist():
            if seeds[i] is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(seeds[i])
        self._options = options
        self._reset_rows(rows)
        zero = np.zeros((self.num_envs, self._n_actions))
        now = np.minimum(self._k * self._sub, self._last)  # the reset ones at their first physics step
        reset = np.zeros(self.num_envs, dtype=bool)
        reset[rows] = True
        obs, info, _, _ = self._observe(
            self.batch.configuration(),
            zero,
            now,
            np.ones(self.num_envs, dtype=bool),
            restart=reset,
            update=reset,
        )
        if mask is not None:
            mask.flags.writeable = False
            info.update({key: mask for key in info if key.startswith("_")})
        return obs, info

    def _reset_rows(self, rows: np.ndarray) -> None:
        """Put sub-environments ``rows`` at the settled first posture with a new episode drawn."""
        env = self.template
        for i in rows.tolist():
            rng = self._rngs[i]
            assert rng is not None
            episode = env._draw(rng, self._options)
            assert episode.world_key == self._settled_key  # refused by _check_supported and reset
            self._pending[i] = list(episode.pushes)
            self._next_push[i] = self._pending[i][0].time_s if self._pending[i] else math.inf
        self.batch.state[rows] = self._settled_state
        self.batch.sensordata[rows] = self._settled_sensordata
        self._k[rows] = 0
        self._correction[rows] = 0.0
        self._offset[rows] = 0.0
        self._ik_failed[rows] = False
        self._push_steps[rows] = 0
        self._autoreset[rows] = False
        self._compensation[rows] = 0.0

    # ----------------------------------------------------------------------------------------------
    # stepping

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One control step of every sub-environment (those whose episode ended last step are reset).

        Raises:
            H5GymError: an action of the wrong shape or with NaN or infinite entries.
        """
        if self._rngs[0] is None:
            raise H5GymError("call reset() before step()")
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, self._n_actions):
            raise H5GymError(f"step: actions of shape {a.shape}, expected {(self.num_envs, self._n_actions)}")
        if not np.isfinite(a).all():
            raise H5GymError("step: the actions have non-finite entries")
        a = np.minimum(np.maximum(a, -1.0), 1.0)
        resetting = self._autoreset.copy()
        any_resetting = bool(resetting.any())
        active = self._all[~resetting] if any_resetting else self._all
        if len(active):
            self._advance(active, a[active] if any_resetting else a)
        if any_resetting:
            self._reset_rows(self._all[resetting])
            a[resetting] = 0.0
        q = self.batch.configuration()
        end = np.minimum(self._k * self._sub, self._last)  # each one's physics step
        obs, info, reward, fallen = self._observe(q, a, end, resetting, restart=resetting)
        truncated = (end >= self._last) & ~fallen & ~resetting
        terminated = fallen
        if any_resetting:
            reward[resetting] = 0.0
        self._autoreset = terminated | truncated
        return obs, reward, terminated, truncated, info

    def _advance(self, rows: np.ndarray, a: np.ndarray) -> None:
        """The physics of one control step of sub-environments ``rows`` with clipped actions ``a``."""
        env = self.template
        sub, last = self._sub, self._last
        every = len(rows) == self.num_envs
        sel: Any = slice(None) if every else rows  # all of them: views, no gathers
        offset = a[:, :2] * env.action_scale_m + self._compensation[sel]  # zeros in bare playback
        start = self._k[sel] * sub
        end = np.minimum(start + sub, last)
        correction = self._correction[sel]
        # The IK's joint-angle corrections; an end effector out of reach keeps the last ones.
        target, failed = self._ik.correction(end, offset)
        if failed.any():
            target[failed] = correction[failed]
            offset[failed] = self._offset[sel][failed]
        if env.joint_residual:
            target[:, self._residual_columns] += a[:, self._joint_start :] * env.joint_residual_rad
        if self._next_push[sel].min() < math.inf:
            self._start_pushes(rows, self._t_phys[start] + sub / env.physics_hz - 1e-12)
        if start.max() + sub <= last:  # one group, no copies of its rows
            groups: list[tuple[int, Any]] = [(sub, slice(None))]
        else:  # shorter: the last step
            steps = end - start
            groups = [(n, np.flatnonzero(steps == n)) for n in np.unique(steps).tolist()]
        for n, group in groups:
            ramp = self._ramp if n == sub else np.arange(n) / n
            controls = np.empty((len(start[group]), n, self._n_joints))
            self._servo_controls(
                self._q_servo, self._v_plan, start[group], ramp, correction[group], target[group],
                self._kp, self._kd, env.control_hz, controls,
            )  # fmt: skip
            self.batch.run(rows[group], controls, self._pushed(rows[group], n))
        if every:  # the arrays of this step are new: kept, not copied
            self._correction, self._offset, self._ik_failed = target, offset, failed
            self._k += 1
        else:
            self._correction[rows] = target
            self._offset[rows] = offset
            self._ik_failed[rows] = failed
            self._k[rows] += 1

    def _start_pushes(self, rows: np.ndarray, before_s: np.ndarray) -> None:
        """Start the pending pushes of ``rows`` due before the times ``before_s`` (s)."""
        due = rows[self._next_push[rows] < before_s]
        for i, t in zip(due.tolist(), before_s[self._next_push[rows] < before_s].tolist(), strict=True):
            pending = self._pending[i]
            while pending and pending[0].time_s < t:
                push = pending.pop(0)
                self._push_force[i] = push.force_N
                self._push_steps[i] = max(0, round(push.duration_s * self.template.physics_hz))
            self._next_push[i] = pending[0].time_s if pending else math.inf

    def _pushed(self, rows: np.ndarray, n: int) -> np.ndarray | None:
        """The push force on the root of ``rows`` at each of their next ``n`` physics steps,
        (A, n, 3), N (None: none pushed)."""
        if not self._push_steps.any():  # none pushed: no gather
            return None
        steps = self._push_steps[rows]
        if not steps.any():
            return None
        pushed = np.minimum(steps, n)
        self._push_steps[rows] = steps - pushed
        on = np.arange(n)[None, :] < pushed[:, None]
        return np.where(on[..., None], self._push_force[rows][:, None, :], 0.0)

    # ----------------------------------------------------------------------------------------------
    # sensing

    def _observe(
        self,
        q: np.ndarray,
        action: np.ndarray,
        s: np.ndarray,
        resetting: np.ndarray,
        *,
        restart: np.ndarray,
        update: np.ndarray | None = None,
    ) -> tuple[np.ndarray, dict[str, Any], np.ndarray, np.ndarray]:
        """Observations (N, n_obs) float32, info, rewards (N,) and falls (N,) of every
        sub-environment at configurations ``q`` (N, 7+n) after clipped actions (N, n_a), at
        physics steps ``s`` (N,), as :class:`H5MotionEnv <h5gym.envs.h5_motion.H5MotionEnv>`
        computes them one by one (no fall test for the ``resetting`` ones, (N,)); then the torso
        compliance's next offsets of the ``update`` ones (None: all), its episode started again
        for the ``restart`` ones ((N,) each)."""
        nenv = self.num_envs
        total_force, total_moment, zmp = np.empty((nenv, 3)), np.empty((nenv, 3)), np.empty((nenv, 3))
        force = np.empty((nenv, len(self._patch_columns)))
        self._contact_sensing(
            self.batch.sensordata, self._robot_columns, self._patch_columns, self.batch.floor_height,
            CONTACT_FORCE_THRESHOLD_N, total_force, total_moment, force, zmp,
        )  # fmt: skip
        t = self._t_phys[s]
        at = self._control_index[s]
        row, nearest = self._rows_at[at], self._nearest_at[at]
        zmp_desired, cog_desired, cog_velocity_desired, torso_desired, _, _ = (
            row[:, lo:hi] for lo, hi in self._row_slices
        )
        slanted = self._slanted[nearest] if self._any_slanted else None
        if slanted is not None and slanted.any():
            zmp[slanted] = _plane_zmp(
                total_force[slanted],
                total_moment[slanted],
                zmp_desired[slanted],
                self._support_normal[nearest[slanted]],
            )
        cog = np.empty((nenv, 3))
        if self.controller_gains is None:  # no COG velocity
            self._center_of_mass(q, self._no_rows, *self._cog_tables, cog, self._no_rows)
        else:
            cog_velocity = np.empty((nenv, 3))
            self._center_of_mass(q, self.batch.velocity(), *self._cog_tables, cog, cog_velocity)
        fallen = np.empty(nenv, dtype=bool)
        terms = np.empty((len(REWARD_TERMS), nenv))
        reward = np.empty(nenv)
        obs = np.empty((nenv, self._obs_ends[-1]), dtype=np.float32)
        self._observe_kernel(
            self.batch.state, self._obs_state_columns, q, self._planned_z[s], resetting, self._fall_params,
            zmp, zmp_desired, cog, cog_desired, force, self._weight, self._phase_at[at], action,
            self._reward_weights, fallen, terms, reward, obs,
        )  # fmt: skip
        torso = q[:, :3]
        rewards = dict(zip(REWARD_TERMS, terms, strict=True))  # alive, ZMP, COG, action
        values = {
            "time_s": t,
            "zmp_measured": zmp,
            "zmp_desired": zmp_desired,
            "cog": cog,
            "cog_desired": cog_desired,
            "cog_velocity_desired": cog_velocity_desired,
            "torso_position": torso,
            "torso_position_desired": torso_desired,
            "torso_offset_m": self._offset.copy(),
            "normal_force": force,
            "fallen": fallen,
            "ik_failed": self._ik_failed.copy(),
            **rewards,
        }
        if self.controller_gains is not None:
            values.update(self._control(values, cog_velocity, row, restart, update))
        info: dict[str, Any] = {}
        mask = self._mask
        for key, value in values.items():
            info[key] = value
            info["_" + key] = mask
        return obs, info, reward, fallen

    def _control(
        self,
        values: dict[str, Any],
        cog_velocity: np.ndarray,
        row: np.ndarray,
        restart: np.ndarray,
        update: np.ndarray | None,
    ) -> dict[str, Any]:
        """The torso compliance after a step (its ``update`` environments; ``restart``: their
        episode starts), from the step's ``values`` (``info``) and plan ``row`` s: the next
        step's compensation, and the ``info`` entries of the single environment with the
        controller."""
        k_cog, cog_height = (row[:, lo:hi] for lo, hi in self._row_slices[4:])
        kept = (self._zmp_filtered, self._compliance_offset, self._compliance_rate, self._zmp_command)
        inputs = (
            restart, values["zmp_measured"], values["zmp_desired"], values["cog"], values["cog_desired"],
            cog_velocity, values["cog_velocity_desired"], cog_height[:, 0], k_cog,
        )  # fmt: skip
        # Contiguous arrays either way (one compiled kernel): all of them, or those gathered.
        if update is None:
            state, given = kept, [np.ascontiguousarray(x) for x in inputs]
        else:
            state, given = tuple(x[update] for x in kept), [x[update] for x in inputs]
        self._torso_compliance(*given, self._gains, 1.0 / self.template.control_hz, GRAVITY, *state)
        applied = self._compensation
        if update is None:
            self._compensation = self._compliance_offset.copy()
        else:
            for x, y in zip(kept, state, strict=True):
                x[update] = y
            self._compensation = applied.copy()
            self._compensation[update] = self._compliance_offset[update]
        return {
            "cog_velocity": cog_velocity,
            "cog_height_m": cog_height[:, 0].copy(),
            "k_cog": k_cog,
            "compensation_m": applied,
            "zmp_filtered": self._zmp_filtered.copy(),
            "zmp_command": self._zmp_command.copy(),
            "compensation_next_m": self._compliance_offset.copy(),
        }

    def close_extras(self, **kwargs: Any) -> None:
        """Close the template environment."""
        self.template.close()


class _BatchedOffsetIK:
    """:meth:`TorsoOffsetIK.correction <h5gym.envs.actuation.TorsoOffsetIK.correction>` of M
    environments at once (no foot adjustments), bit for bit: the same samples around each time,
    the same weights and, per limb and sample, :func:`~h5gym.dynamics.scalar.limb_ik_sample`'s
    arithmetic, compiled (:func:`~h5gym.envs.vector_kernels.limb_ik_blend`).

    Args:
        ik_limbs: the plan's IK limbs (closed-form targets).
        torso: the planned torso positions, world, m, (T, 3).
        dt: the plan's sample period, s.
        times: the times of the environment's physics steps, s, (S,): :meth:`correction` takes
            indices into them.
        n_joints: the number of joints n.
    """

    def __init__(
        self, ik_limbs: Sequence[IkLimb], torso: np.ndarray, dt: float, times: np.ndarray, n_joints: int
    ) -> None:
        from h5gym.envs.vector_kernels import limb_ik_blend

        self._blend: Any = limb_ik_blend
        limbs = [ik.limb for ik in ik_limbs]
        self._torso = np.ascontiguousarray(torso, dtype=float)
        self._rows = np.ascontiguousarray(np.stack([np.asarray(ik.targets.sample_rows()) for ik in ik_limbs]))
        self._planned = np.ascontiguousarray(np.stack([ik.planned for ik in ik_limbs]), dtype=float)
        self._columns = np.stack([ik.columns for ik in ik_limbs]).astype(np.int64)
        self._lengths = np.array([[limb.upper_length, limb.lower_length] for limb in limbs], dtype=float)
        self._bend = np.array([float(limb.bend) for limb in limbs])
        #: Joint limits widened by LIMIT_TOL_RAD, rad, (L, 6).
        self._low = np.stack([limb.lower - LIMIT_TOL_RAD for limb in limbs])
        self._high = np.stack([limb.upper + LIMIT_TOL_RAD for limb in limbs])
        #: No foot adjustments (:func:`~h5gym.envs.vector_kernels.limb_ik_blend`'s empty rows).
        self._no_feet, self._not_adjusted = np.zeros((0, len(limbs), 6)), np.zeros(0, dtype=bool)
        #: No torso tilt (the kernel's empty rows, and tables it then does not read).
        self._no_tilt = (
            np.zeros((0, 2)),
            np.zeros(0, dtype=bool),
            np.zeros((0, 3, 3)),
            np.zeros((0, 0, 3)),
            np.zeros((0, 3)),
        )
        self._n_joints = n_joints
        # Per physics step: the samples on either side and their weights (TorsoOffsetIK._samples).
        f = times / dt
        nearest = np.minimum(np.rint(f), len(torso) - 1).astype(np.int64)  # rint: round's halves
        #: Whether each physics step's time is on the plan's grid (one sample, weight 1), (S,).
        self._on_grid = np.abs(f - nearest) <= 1e-9
        #: The first sample (the nearest on the grid) and the weights of the first and second, (S,).
        self._lo = np.where(self._on_grid, nearest, np.minimum(f.astype(np.int64), len(torso) - 2))
        self._w_lo = np.where(self._on_grid, 1.0, self._lo + 1.0 - f)
        self._w_hi = f - self._lo

    def correction(self, steps: np.ndarray, offset: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint-angle changes (M, n), rad, that move the torso by ``offset`` (M, 2) (world x, y,
        m) at the times of physics steps ``steps`` (M,), and which environments have an end
        effector out of reach at one of the times, (M,) (their rows zero)."""
        out = np.empty((len(steps), self._n_joints))
        failed = np.empty(len(steps), dtype=bool)
        self._blend(
            steps,
            offset,
            self._lo,
            self._on_grid,
            self._w_lo,
            self._w_hi,
            self._torso,
            self._rows,
            self._planned,
            self._columns,
            self._lengths,
            self._bend,
            self._low,
            self._high,
            self._no_feet,
            self._not_adjusted,
            out,
            failed,
            *self._no_tilt,
        )
        return out, failed


def _z_axes(quaternion: np.ndarray) -> np.ndarray:
    """The z axes (M, 3) of the rotations of quaternions (M, 4) (x, y, z, w), normalised here:
    :func:`h5gym.sim.playback._z_axis` elementwise (the same arithmetic, the same bits)."""
    x, y, z, w = quaternion[:, 0], quaternion[:, 1], quaternion[:, 2], quaternion[:, 3]
    s = 2.0 / (x * x + y * y + z * z + w * w)
    return np.stack([s * (x * z + w * y), s * (y * z - w * x), 1.0 - s * (x * x + y * y)], axis=-1)


def _plane_zmp(force: np.ndarray, moment: np.ndarray, point: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """:func:`h5gym.dynamics.scalar.plane_zmp_sample` for M wrenches at once ((M, 3) each; NaN rows
    where the pressing force is under ``CONTACT_FORCE_THRESHOLD_N``), the same arithmetic."""
    x, y, z = point[:, 0], point[:, 1], point[:, 2]
    n0, n1, n2 = normal[:, 0], normal[:, 1], normal[:, 2]
    f0, f1, f2 = force[:, 0], force[:, 1], force[:, 2]
    pressing = n0 * f0 + n1 * f1 + n2 * f2
    m0 = moment[:, 0] - (y * f2 - z * f1)
    m1 = moment[:, 1] - (z * f0 - x * f2)
    m2 = moment[:, 2] - (x * f1 - y * f0)
    with np.errstate(divide="ignore", invalid="ignore"):  # the rows under the threshold: NaN below
        out = np.stack(
            [
                x + (n1 * m2 - n2 * m1) / pressing,
                y + (n2 * m0 - n0 * m2) / pressing,
                z + (n0 * m1 - n1 * m0) / pressing,
            ],
            axis=-1,
        )
    out[pressing < CONTACT_FORCE_THRESHOLD_N] = np.nan
    return out


def _cog_tables(model: pin.Model, robot: str) -> tuple[np.ndarray, ...]:
    """The joint tables of :func:`~h5gym.envs.vector_kernels.center_of_mass` for Pinocchio model
    ``model`` (parent, kind, q and v indices, placement rotation and translation, axis, mass,
    lever).

    Raises:
        H5GymError: a joint other than a free flyer (the root) or a revolute one.
    """
    from h5gym.envs.vector_kernels import ALIGNED, FREE_FLYER, REVOLUTE

    unit = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}
    n = model.njoints
    kind, axis = np.zeros(n, dtype=np.int64), np.zeros((n, 3))
    for j in range(1, n):
        name = model.joints[j].shortname()
        if name == "JointModelFreeFlyer" and j == 1:
            kind[j] = FREE_FLYER
        elif name in unit and np.array_equal(model.jointPlacements[j].rotation, np.eye(3)):
            kind[j] = ALIGNED
            axis[j] = [unit[name], (unit[name] + 1) % 3, (unit[name] + 2) % 3]  # a, u, v
        elif name in unit or name == "JointModelRevoluteUnaligned":
            kind[j] = REVOLUTE
            axis[j] = np.eye(3)[unit[name]] if name in unit else model.joints[j].extract().axis
        else:
            raise H5GymError(
                f"H5MotionVectorEnv: robot {robot!r} has joint {model.names[j]!r} of kind {name}; the "
                "vectorised environment takes a free-flyer root and revolute joints"
            )
    return (
        np.array(model.parents, dtype=np.int64),
        kind,
        np.array([model.joints[j].idx_q for j in range(n)], dtype=np.int64),
        np.array([model.joints[j].idx_v for j in range(n)], dtype=np.int64),
        np.array([p.rotation for p in model.jointPlacements]),
        np.array([p.translation for p in model.jointPlacements]),
        axis,
        np.array([inertia.mass for inertia in model.inertias]),
        np.array([inertia.lever for inertia in model.inertias]),
    )


def _sensor_columns(model: Any, contact_names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """The sensor data columns :func:`~h5gym.envs.vector_kernels.contact_sensing` reads from a
    MuJoCo model with :func:`~h5gym.sim.mujoco_vec.add_env_sensors`' sensors: the robot's net
    contact sensor (found, force, torque, centroid: 10) and per patch its net force, torque,
    centroid, frame origin and normal (k, 15)."""
    from h5gym.sim.mujoco_vec import ROBOT_CONTACTS

    def columns(name: str) -> np.ndarray:
        sensor = model.sensor(name)
        return np.arange(int(sensor.adr[0]), int(sensor.adr[0] + sensor.dim[0]))

    patches = [
        np.concatenate([columns(f"{n}_contacts"), columns(f"{n}_origin"), columns(f"{n}_normal")])
        for n in contact_names
    ]
    return columns(ROBOT_CONTACTS), np.array(patches, dtype=np.int64).reshape(len(patches), 15)


def _check_supported(cfg: EnvConfig) -> None:
    """Raise EnvConfigError for a configuration the vectorised environment does not play."""
    refused = {
        "engine": cfg.engine != "mujoco",
        "sensor_noise": any(v > 0 for v in SensorNoise.parse(cfg.sensor_noise).as_dict().values()),
        "link_mass_error": cfg.link_mass_error > 0,
        "floor_height_error_m": cfg.floor_height_error_m > 0,
        "actions": cfg.actions != "torso",
        "render_mode": cfg.render_mode is not None,
    }
    for field, bad in refused.items():
        if bad:
            raise EnvConfigError(
                f"H5MotionVectorEnv: {field}={getattr(cfg, field)!r} is not supported (it plays {SUPPORTED}, "
                "engine='mujoco', no sensor noise, per-episode model or floor errors, or rendering)",
                field=field,
            )


def _check_limbs(env: H5MotionEnv) -> None:
    """Raise H5GymError for a robot whose contact limbs are solved numerically (no batched IK)."""
    from h5gym.dynamics.kinematics import LimbTargets

    numeric = [ik.limb.name for ik in env.plan.ik_limbs if type(ik.targets) is not LimbTargets]
    if numeric:
        env.close()
        raise H5GymError(
            f"H5MotionVectorEnv: robot {env.plan.robot.name!r} solves limbs {', '.join(numeric)} "
            "numerically; the vectorised environment needs closed-form limbs"
        )
