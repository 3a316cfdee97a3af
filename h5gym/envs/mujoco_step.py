"""The single MuJoCo environment's control step, compiled: two numba calls per step, no Python loops.

:class:`~h5gym.envs.h5_motion.H5MotionEnv` with ``engine="mujoco"`` steps through
:class:`CompiledStep` where it can. Its kernels are in :mod:`h5gym.envs.vector_kernels` (one file
with the IK and servo kernels they call, for numba's cache). The first,
:func:`~h5gym.envs.vector_kernels.control_step`, checks and clips the action, solves the legs'
torso-offset IK, computes the servo's control term of the step's physics steps and calls
MuJoCo's ``mj_step`` on them from compiled code (the C function by its address; the push and
the solver's cold start as :meth:`MujocoWorld.run <h5gym.sim.mujoco_world.MujocoWorld.run>`
applies them). The second, :func:`~h5gym.envs.vector_kernels.observe_step`, reads the state,
senses the contacts from MuJoCo's contact list, computes the whole-body COG and its velocity
(:func:`~h5gym.envs.vector_kernels.center_of_mass`, the vectorised environment's forward
kinematics), interpolates the plan, tests for a fall and writes the observation, the reward and
``info``'s arrays into two new arrays. What stays in Python per step: Gymnasium's wrappers, the
push schedule and ``info``, a dict of views of one array.

Bare playback is the Python path's to the bit but for the COG: the kernels repeat its
floating-point operations in its order (numba applies no fused multiply-adds or reassociation);
their hypot (:func:`~h5gym.envs.vector_kernels._hypot`) is CPython 3.11's ``math.hypot`` algorithm
and the action's sum of squares 3.11's ``sum`` (plain additions; 3.12 changed both: the tests would
tell); the support margin is :func:`~h5gym.dynamics.scalar.floor_margin`'s monotone chain and edge
distances. The COG is not Pinocchio's ``centerOfMass`` order of operations: ``cog``,
``cog_velocity``, ``reward_cog`` and the reward differ from the Python path's in their last bits,
and with a controller, which feeds the COG back, whole episodes agree to rounding
(``tests/test_mujoco_step.py`` states the tolerances).
A controller's torso offset, foot adjustments and torso tilt (the DCM stabilizer's hip strategy,
about the torso origin or the hips) are solved in the kernel (the tilt's rows to rounding). The
environment takes its Python path, with the same state, for a step with an unknown tilt pivot
(which it names) or with sensor noise; throughout for the ``torso+feet`` and ``torso+step`` actions, a
robot with numerically solved limbs, with joints other than a free-flyer root and revolute ones,
or with contact patches placed on a link
(:attr:`MujocoWorld._patch_placement`), a pyramidal friction cone, and without numba or a MuJoCo
library found next to the ``mujoco`` package.

Conventions (docs/method.md, "Conventions"): world frame z up, x forward, y left; SI units.
"""

from __future__ import annotations

import ctypes
import glob
import os
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from h5gym.dynamics.zmp import GRAVITY
from h5gym.envs.vector_kernels import (
    B_COG,
    B_COG_DESIRED,
    B_COG_VELOCITY,
    B_COG_VELOCITY_DESIRED,
    B_COMPENSATION,
    B_COMPENSATION_NEXT,
    B_K_COG,
    B_NEXT_OFFSET,
    B_OFFSET,
    B_PATCHES,
    B_TILT,
    B_TORSO,
    B_TORSO_DESIRED,
    B_ZMP,
    B_ZMP_COMMAND,
    B_ZMP_DESIRED,
    B_ZMP_FILTERED,
    B_ZMP_FLOOR,
    H_SLICES,
    L_ACTIVE,
    L_FILTERED,
    L_OFFSET,
    L_RATE,
    N_FLOAT_TABLES,
    N_INT_TABLES,
    N_LAW,
    NON_FINITE,
    P_CONTROL_HZ,
    P_DT,
    P_FLOOR,
    P_HEALTHY,
    P_MAX_TILT,
    P_MIN_HEIGHT,
    P_PLAN_DT,
    P_RESIDUAL_RAD,
    P_SCALE,
    P_THRESHOLD,
    P_W_COG,
    P_W_CTRL,
    P_W_ZMP,
    P_WEIGHT,
    P_ZMP_CAP,
    W_OFFSET,
    W_TILT,
    control_step,
    observe_step,
)
from h5gym.errors import H5GymError
from h5gym.sim.world import CONTACT_FORCE_THRESHOLD_N

if TYPE_CHECKING:
    from h5gym.controllers.torso_compliance import TorsoComplianceController
    from h5gym.envs.commands import FootAdjustment
    from h5gym.envs.h5_motion import H5MotionEnv
    from h5gym.sim.mujoco_world import MujocoWorld

__all__ = ["CompiledStep", "compiled_step_for"]

# --------------------------------------------------------------------------------------------------
# the driver


def _pack(floats: list[Any], ints: list[Any]) -> tuple[np.ndarray, np.ndarray]:
    """The float tables flattened end to end into one float64 array, and one int64 array that
    opens with their offsets (N_FLOAT_TABLES + 1), then its own tables' (N_INT_TABLES + 1, into
    itself), then those tables (:func:`~h5gym.envs.vector_kernels._floats`,
    :func:`~h5gym.envs.vector_kernels._ints`: the T_* and I_* tables, in their order)."""
    assert len(floats) == N_FLOAT_TABLES and len(ints) == N_INT_TABLES  # the kernels' layout
    flat = [np.ascontiguousarray(a, dtype=np.float64).reshape(-1) for a in floats]
    whole = [np.ascontiguousarray(a, dtype=np.int64).reshape(-1) for a in ints]
    float_ends = np.cumsum([0] + [len(a) for a in flat])
    start = len(floats) + 1 + len(ints) + 1
    int_ends = start + np.cumsum([0] + [len(a) for a in whole])
    packed = np.concatenate([float_ends, int_ends, *whole]).astype(np.int64)
    return np.ascontiguousarray(np.concatenate(flat)), np.ascontiguousarray(packed)


def mj_step_address() -> int | None:
    """The address of MuJoCo's C ``mj_step`` in the library the ``mujoco`` package loads, or None
    where that library is not found next to it."""
    import mujoco

    folder = os.path.dirname(mujoco.__file__)
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        for path in sorted(glob.glob(os.path.join(folder, pattern))):
            try:
                return ctypes.cast(ctypes.CDLL(path).mj_step, ctypes.c_void_p).value
            except (OSError, AttributeError):
                continue
    return None


def compiled_step_for(env: H5MotionEnv, world: MujocoWorld) -> CompiledStep | None:
    """The compiled step of ``env`` on ``world``, or None where the environment's configuration or
    robot needs the Python path throughout (see the module docstring)."""
    from h5gym.dynamics.kinematics import LimbTargets
    from h5gym.envs.vector import _cog_tables

    if env.actions != "torso":
        return None
    if any(p is not None for p in world._patch_placement) or not world._elliptic:
        return None
    if any(type(ik.targets) is not LimbTargets for ik in env.plan.ik_limbs):
        return None
    try:
        cog_tables = _cog_tables(env._model, env.plan.robot.name)
    except H5GymError:  # a joint the compiled COG does not take
        return None
    address = mj_step_address()
    if address is None:
        return None
    return CompiledStep(env, world, address, cog_tables)


class CompiledStep:
    """The kernels' tables for one environment and world, and the step that calls them.

    Args:
        env: the environment (its plan, servo targets, IK, fall test and reward weights).
        world: its MuJoCo world (the model and data the kernels step and read).
        address: the address of MuJoCo's ``mj_step`` (:func:`mj_step_address`).
        cog_tables: the tables of the compiled whole-body COG of the environment's Pinocchio model
            (:func:`h5gym.envs.vector._cog_tables`).
    """

    def __init__(
        self, env: H5MotionEnv, world: MujocoWorld, address: int, cog_tables: tuple[np.ndarray, ...]
    ) -> None:
        from h5gym.envs.vector import _BatchedOffsetIK

        plan = env.plan
        self.env, self.world = env, world
        n, k = env._n_joints, len(env.contact_names)
        ik = _BatchedOffsetIK(
            plan.ik_limbs, np.asarray(plan.torso, dtype=float), plan.traj.dt, env._t_phys, n
        )
        m, d = world.model, world.data
        fall, weights = env._fall, env.reward_weights
        params = np.zeros(15)
        params[[P_SCALE, P_RESIDUAL_RAD, P_CONTROL_HZ, P_DT, P_FLOOR, P_MIN_HEIGHT, P_MAX_TILT, P_WEIGHT]] = [
            env.action_scale_m, env.joint_residual_rad, env.control_hz, world.dt, world.floor_height,
            fall.min_torso_height_m, fall.max_tilt_rad, env._weight,
        ]  # fmt: skip
        params[[P_PLAN_DT, P_HEALTHY, P_W_ZMP, P_ZMP_CAP, P_W_CTRL, P_THRESHOLD, P_W_COG]] = [
            env._plan_dt, weights.healthy_reward, weights.zmp_cost_weight, weights.zmp_error_cap_m,
            weights.ctrl_cost_weight, CONTACT_FORCE_THRESHOLD_N, weights.cog_cost_weight,
        ]  # fmt: skip
        parent, kind, q_index, v_index, *cog_floats = cog_tables
        slices = [x for pair in env._plan_row_slices for x in pair]
        header = np.zeros(H_SLICES + len(slices), dtype=np.int64)
        #: MuJoCo's buffers the kernels read and write at their addresses (allocated with the
        #: data, they stay put; held here while the kernels use them).
        self._buffers = (d.qpos, d.qvel, d.xpos, d.xmat, d.ctrl, d.qacc_warmstart, d.xfrc_applied)
        assert all(b.flags.c_contiguous and b.dtype == np.float64 for b in self._buffers)
        header[:H_SLICES] = [
            len(env._t_phys), n, env._n_samples, len(plan.ik_limbs), k, env.substeps, env._last_step,
            env._n_actions, env._joint_start, env._plan_rows.shape[1], 7 + n, 6 + n, address, m._address,
            d._address, int(world._cold_start_runs), *(b.ctypes.data for b in self._buffers[:6]),
            d.xfrc_applied[world._root].ctypes.data, m.nq, m.nv, m.nbody, m.nu,
        ]  # fmt: skip
        header[H_SLICES:] = slices
        residual = env._residual_columns if env.joint_residual else np.zeros(0, dtype=np.int64)
        self.tables, self.ints = _pack(
            [
                env._q_servo, env._servo.targets.v, env._ramp[:, 0], world.kp, world.kd, ik._w_lo, ik._w_hi,
                ik._torso, ik._rows, ik._planned, ik._lengths, ik._bend, ik._low, ik._high, env._t_phys,
                env._plan_rows, np.asarray(env._planned_quaternion), plan.contact_position,
                plan.contact_rotation, env.contact_size_m, env._support_normal, params, *cog_floats,
                env._ik._torso_rot, np.stack(env._ik._roots), np.asarray(env._ik.hips_m),
            ],
            [
                header, ik._lo, ik._on_grid, ik._columns, residual, world._robot_geom_list,
                world._patch_of_geom_list, world._contact_bodies, world._q_index, world._v_index,
                env._slanted, parent, kind, q_index, v_index,
            ],
        )  # fmt: skip
        n_a = env._n_actions
        #: Offset, tilt and compensation applied, the clipped action, the joint correction, then
        #: q, v, the root's rotation rows and linear velocity (world) after a step, then the torso
        #: compliance's block (the L_* layout of :func:`~h5gym.envs.vector_kernels.observe_step`).
        self.work = np.zeros(6 + n_a + n + (7 + n) + (6 + n) + 9 + 3 + N_LAW)
        self.correction = self.work[6 + n_a : 6 + n_a + n]
        self.offset, self.tilt = self.work[W_OFFSET : W_OFFSET + 2], self.work[W_TILT : W_TILT + 2]
        state = 6 + n_a + n
        self.q, self.v = self.work[state : state + 7 + n], self.work[state + 7 + n : state + 13 + 2 * n]
        rotation = state + 13 + 2 * n
        #: The root's rotation (rows) and MuJoCo's linear velocity of the root (world frame).
        self.rotation = self.work[rotation : rotation + 9].reshape(3, 3)
        self.v_world = self.work[rotation + 9 : rotation + 12]
        #: The torso compliance's law in the kernel (:meth:`take_law`): its block of ``work``, the
        #: controller's name while it runs, and whether the last step ran it.
        self.law = self.work[rotation + 12 : rotation + 12 + N_LAW]
        self.law_name: str | None = None
        self.law_ran = False
        self.n_obs = env._obs_ends[-1]
        self.n_info = B_PATCHES + 16 * k
        self.shape = (n_a,)
        b = B_PATCHES
        #: ``info``'s entries in the kernel's array: its vectors' slices, and the patches' (k, 3),
        #: (k, 3) and (k, 3, 3) arrays' slices and shapes.
        self._views = (
            *(slice(i, i + 3) for i in (B_ZMP, B_ZMP_FLOOR, B_ZMP_DESIRED, B_COG, B_COG_VELOCITY)),
            *(slice(i, i + 3) for i in (B_COG_DESIRED, B_COG_VELOCITY_DESIRED)),
            slice(B_K_COG, B_K_COG + 2),
            *(slice(i, i + 3) for i in (B_TORSO, B_TORSO_DESIRED)),
            *(slice(i, i + 2) for i in (B_OFFSET, B_TILT, B_COMPENSATION)),
            slice(b, b + k),
        )
        self._law_views = tuple(
            slice(i, i + 2) for i in (B_ZMP_FILTERED, B_ZMP_COMMAND, B_COMPENSATION_NEXT, B_NEXT_OFFSET)
        )
        self._shaped = (
            (slice(b + k, b + 4 * k), (k, 3)),
            (slice(b + 4 * k, b + 7 * k), (k, 3)),
            (slice(b + 7 * k, b + 16 * k), (k, 3, 3)),
        )
        # What info reads at every step.
        self._t_list, self._slanted_list = env._t_list, env._slanted_list
        self._active = plan.contact_active
        #: No foot adjustments; the row of each IK limb (by name) in the IK kernel's foot rows.
        self._no_feet = np.zeros((len(plan.ik_limbs), 6))
        self._ik_limb_row = {ik.limb.name: i for i, ik in enumerate(plan.ik_limbs)}
        self._warm_up()

    def _warm_up(self) -> None:
        """Compile the kernels (or load them from numba's cache) for the argument types a step
        passes, without stepping: a NaN action (returned at once) of either float type, the
        contact list's arrays of one row or none (contiguous) and of several (strided)."""
        for dtype in (np.float32, np.float64):
            nan = np.full(self.shape, np.nan, dtype=dtype)
            zero = np.zeros(2)
            work = self.work.copy()
            control_step(
                self.tables, self.ints, work, nan, zero, zero, False, self._no_feet, False, 0, zero, 0, 0.0
            )
        strided = (
            np.zeros((2, 4), dtype=np.int32)[:, :2],
            np.zeros((2, 10))[:, :9],
            np.zeros((2, 4))[:, :3],
            np.zeros(4, dtype=np.int32)[::2],
        )
        none = (
            np.zeros((0, 2), dtype=np.int32),
            np.zeros((0, 9)),
            np.zeros((0, 3)),
            np.zeros(0, dtype=np.int32),
        )
        for contacts in (strided, none):
            observe_step(
                self.tables, self.ints, self.work.copy(), *contacts, np.zeros(0), 0, False,
                np.empty(self.n_obs, dtype=np.float32), np.empty(self.n_info),
            )  # fmt: skip

    def take_law(self, controller: TorsoComplianceController) -> None:
        """Run ``controller``'s law in the kernel from now on, from its state (after its ``reset``
        or a ``command``): each compiled step then computes the next torso offset
        (:func:`~h5gym.envs.vector_kernels.torso_compliance`, the same floats as the controller's
        ``command`` on the same ``info``), sets the environment's ``compensation_m`` to it and adds
        the controller's ``info`` entries and ``controller``; the controller's tracker is not
        updated until :meth:`drop_law`."""
        g, tracker = controller.params, controller.tracker
        self.law[:] = (
            1.0, g.k_zmp, g.k_p, g.k_d, g.zmp_filter_s, g.leak_rad_s, g.leak_damping, g.max_offset_m,
            tracker.dt, GRAVITY, *tracker.zmp, *tracker.offset, *tracker.rate,
        )  # fmt: skip
        self.law_name = controller.name

    def drop_law(self, controller: TorsoComplianceController) -> None:
        """Stop running the law in the kernel; its state (p̄, δ, δ̇) goes back to ``controller``'s
        tracker, for its ``command`` to go on from."""
        law, tracker = self.law, controller.tracker
        tracker.zmp = law[L_FILTERED : L_FILTERED + 2].tolist()
        tracker.offset = law[L_OFFSET : L_OFFSET + 2].tolist()
        tracker.rate = law[L_RATE : L_RATE + 2].tolist()
        law[L_ACTIVE] = 0.0
        self.law_name = None

    def _feet(self, adjustment: Mapping[str, FootAdjustment]) -> np.ndarray:
        """A controller's foot adjustments (by contact name) as the IK kernel's rows: per IK limb
        x, y, height (m), pitch, roll (rad) and 1.0 where adjusted, (L, 6) (the last of a limb's
        contacts wins, as in the Python path's mapping by limb)."""
        feet = np.zeros_like(self._no_feet)
        limb_of, row_of = self.env._limb_of_contact, self._ik_limb_row
        for contact, adj in adjustment.items():
            row = row_of.get(limb_of[contact])
            if row is not None:
                feet[row] = (adj.x_m, adj.y_m, adj.height_m, adj.pitch_rad, adj.roll_rad, 1.0)
        return feet

    def sync(self) -> None:
        """Take the environment's joint correction, offset and tilt (the Python path's step or a
        reset made new ones), and let the environment hold this step's arrays."""
        env = self.env
        self.correction[:] = env._correction
        self.offset[:] = env._offset
        self.tilt[:] = env._tilt
        env._correction, env._offset, env._tilt = self.correction, self.offset, self.tilt

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]] | None:
        """One control step; None where this step needs the Python path (nothing done then).

        Raises:
            H5GymError: an action with NaN or infinite entries.
        """
        env, world = self.env, self.world
        if (
            env._correction is not self.correction
            or env._offset is not self.offset
            or env._tilt is not self.tilt
        ):
            self.sync()
        a = action
        if (
            type(a) is not np.ndarray
            or a.shape != self.shape
            or (a.dtype is not _F64 and a.dtype is not _F32)
        ):
            a = np.asarray(action, dtype=np.float64).reshape(self.shape)
        k, sub = env._k, env.substeps
        pending = env._pending
        if pending:
            t_start = self._t_list[k * sub]
            while pending and pending[0].time_s < t_start + sub / env.physics_hz - 1e-12:
                push = pending.pop(0)
                world.apply_push(push.force_N, push.duration_s)
        pivot = env.torso_tilt_pivot
        if pivot != "torso" and pivot != "hips":
            return None  # the Python path names the bad pivot
        adjustment = env.foot_adjustment
        feet = self._feet(adjustment) if adjustment else self._no_feet
        status, failed, steps, pushed, time_s = control_step(
            self.tables, self.ints, self.work, a, _pair(env.compensation_m), _pair(env.torso_tilt_rad),
            pivot == "hips", feet, bool(adjustment), k, world._push_force, world._push_steps, world.time_s,
        )  # fmt: skip
        if status == NON_FINITE:
            values = np.asarray(a, dtype=np.float64).tolist()
            raise H5GymError(f"step: the action has non-finite entries: {values}")
        world.time_s = time_s
        world._push_steps -= pushed
        world.mj_steps += steps
        env._ik_failed = failed
        env._k = k = k + 1
        last = env._last_step
        end = k * sub if k * sub < last else last
        data = world.data
        contact = data.contact
        obs = np.empty(self.n_obs, dtype=np.float32)
        info_array = np.empty(self.n_info)
        out = observe_step(
            self.tables, self.ints, self.work, contact.geom, contact.frame, contact.pos, contact.efc_address,
            data.efc_force, end, True, obs, info_array,
        )  # fmt: skip
        info = self.info(info_array, end, out)
        if self.law_name is not None:
            filtered, command, offset, applied = self._law_views
            info["zmp_filtered"] = info_array[filtered]
            info["zmp_command"] = info_array[command]
            info["compensation_next_m"] = info_array[offset]
            info["controller"] = self.law_name
            env.compensation_m = info_array[applied]
            self.law_ran = True
        if env.render_mode == "rgb_array_list" and k % env._frame_every == 0:
            env._frames.append(env._frame())
        fallen = out[0]
        return obs, out[6], fallen, end >= last and not fallen, info

    def info(self, b: np.ndarray, s: int, out: tuple[Any, ...]) -> dict[str, Any]:
        """``info`` of a step at physics step ``s`` (as :meth:`H5MotionEnv._observe
        <h5gym.envs.h5_motion.H5MotionEnv._observe>`'s): views of the kernel's array ``b`` and its
        returned values ``out`` (:func:`~h5gym.envs.vector_kernels.observe_step`'s)."""
        fallen, margin, alive, reward_zmp, reward_cog, reward_action, _, cog_height, nearest = out
        zmp, floor, zmp_d, cog, cog_v, cog_d, cog_v_d, k_cog, torso, torso_d, offset, tilt, comp, force = (
            self._views
        )
        cop, position, rotation = self._shaped
        zmp_measured = b[zmp]
        return {
            "time_s": self._t_list[s],
            "zmp_measured": zmp_measured,
            "zmp_floor": b[floor] if self._slanted_list[nearest] else zmp_measured,
            "zmp_desired": b[zmp_d],
            "cog": b[cog],
            "cog_velocity": b[cog_v],
            "cog_desired": b[cog_d],
            "cog_velocity_desired": b[cog_v_d],
            "cog_height_m": cog_height,
            "k_cog": b[k_cog],
            "zmp_margin_m": margin,
            "torso_position": b[torso],
            "torso_position_desired": b[torso_d],
            "torso_offset_m": b[offset],
            "torso_tilt_rad": b[tilt],
            "compensation_m": b[comp],
            "normal_force": b[force],
            "contact_cop": b[cop[0]].reshape(cop[1]),
            "contact_active_desired": self._active[nearest].copy(),
            "contact_position_desired": b[position[0]].reshape(position[1]),
            "contact_rotation_desired": b[rotation[0]].reshape(rotation[1]),
            "fallen": fallen,
            "ik_failed": self.env._ik_failed,
            "reward_alive": alive,
            "reward_zmp": reward_zmp,
            "reward_cog": reward_cog,
            "reward_action": reward_action,
        }


_F64, _F32 = np.dtype(np.float64), np.dtype(np.float32)


def _pair(value: Any) -> np.ndarray:
    """``value`` as a float64 array (2,) (itself when it is one)."""
    if type(value) is np.ndarray and value.shape == (2,) and value.dtype is _F64:
        return value
    return np.asarray(value, dtype=np.float64).reshape(2)
