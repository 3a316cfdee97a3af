"""The single MuJoCo environment's compiled step plays the Python path's episodes.

:mod:`h5gym.envs.mujoco_step` replaces the Python of :meth:`H5MotionEnv.step
<h5gym.envs.h5_motion.H5MotionEnv.step>` by two compiled kernels where it can. The reference is the
same environment with ``use_compiled_step = False``: the same seeds and actions must give the same
observations, rewards, terminations, truncations and every ``info`` entry, with the same types,
through pushes, falls, truncations and resets. In bare playback every output is the Python path's to
the bit but the whole-body COG's (the compiled forward kinematics, not Pinocchio's: ``cog``,
``cog_velocity``, ``reward_cog`` and the reward within :data:`COG_TOL`); with a controller, which
feeds the COG back, whole episodes agree to rounding (:func:`_close`). The pieces written again in
the kernels (CPython's ``math.hypot``, the support margin's hull) are checked against the originals
on random inputs.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from h5gym.errors import H5GymError
from h5gym.sim import engine_available

if not engine_available("mujoco"):
    pytest.skip("the mujoco extra is not installed (make setup-mujoco)", allow_module_level=True)
pytest.importorskip("numba", reason="the mujoco extra is not installed (make setup-mujoco)")

from h5gym.dynamics.scalar import floor_margin
from h5gym.envs.vector_kernels import _floor_margin, _hypot


def test_hypot_is_cpythons() -> None:
    """The kernels' hypot gives math.hypot's bits, on ordinary, tiny, huge and special values."""
    rng = np.random.default_rng(0)
    values = np.concatenate(
        [
            rng.normal(size=20000) * 10.0 ** rng.uniform(-12, 12, 20000),
            [0.0, -0.0, 5e-324, 1e-310, -2.5e-308, 1e308, -1.7e308, math.inf, -math.inf, math.nan],
        ]
    ).tolist()
    pairs = [
        *zip(values, rng.permutation(values).tolist(), strict=True),
        (3.0, 4.0),
        (math.inf, math.nan),
        (math.nan, -math.inf),
        (0.0, 0.0),
    ]
    for a, b in pairs:
        expected = math.hypot(a, b)
        got = _hypot(a, b)
        assert got == expected or (math.isnan(got) and math.isnan(expected)), (a, b, got, expected)
    # A plain sqrt(a² + b²) misses it on these draws: the test can tell the algorithms apart.
    assert any(math.sqrt(a * a + b * b) != math.hypot(a, b) for a, b in pairs[:20000])


def test_floor_margin_is_the_python_one() -> None:
    """The kernels' support margin is floor_margin's value bit for bit: inside and outside a hull of
    two rotated soles, on a single sole, on duplicated, collinear, one or two corners."""
    rng = np.random.default_rng(1)
    cases = []
    for _ in range(3000):
        count = int(rng.integers(1, 9))
        corners = rng.normal(scale=0.1, size=(count, 3))
        kind = rng.integers(4)
        if kind == 1:  # collinear
            corners[:, 1] = 2.0 * corners[:, 0] + 0.01
        elif kind == 2:  # duplicates
            corners = np.concatenate([corners, corners[: count // 2 + 1]])
        elif kind == 3:  # two rectangular soles, as the sensing gives them
            corners = []
            for centre in rng.normal(scale=0.1, size=(int(rng.integers(1, 3)), 2)):
                c, s = math.cos(rng.uniform(-0.5, 0.5)), math.sin(rng.uniform(-0.5, 0.5))
                for cx, cy in ((0.07, 0.04), (-0.07, 0.04), (-0.07, -0.04), (0.07, -0.04)):
                    corners.append((centre[0] + c * cx - s * cy, centre[1] + s * cx + c * cy, 0.0))
            corners = np.array(corners)
        zmp = rng.normal(scale=0.1, size=2)
        cases.append((zmp, corners))
    inside = 0
    for zmp, corners in cases:
        expected = floor_margin(zmp, [tuple(c) for c in corners.tolist()])
        got = _floor_margin(
            float(zmp[0]), float(zmp[1]), np.ascontiguousarray(corners[:, :2]), len(corners), 1e-9
        )
        assert got == expected, (zmp, corners, got, expected)
        inside += expected > 0
    assert 100 < inside < len(cases) - 100  # both sides of the hull are exercised


#: The compiled COG's and its velocity's largest difference from Pinocchio's allowed in bare
#: playback, m and m/s (and the reward's COG term's, per its weight): the test's episodes measure
#: 6e-16 m and 1e-16 m/s.
COG_TOL = 1e-12
#: The entries that carry the compiled COG in bare playback.
COG_KEYS = ("cog", "cog_velocity", "reward_cog")
#: With a controller, the largest relative and absolute differences of any float allowed (float64;
#: float32: two units in the last place): rounding, grown through the feedback over an episode.
RTOL, ATOL, RTOL_32 = 1e-7, 1e-8, 2.4e-7


def _close(a: Any, b: Any, where: str) -> None:
    """a and b the same to rounding (:data:`RTOL`, :data:`ATOL`), with the same type (and shape and
    dtype for arrays); booleans, ints and NaN positions the same."""
    assert type(a) is type(b), (where, type(a), type(b))
    if isinstance(a, np.ndarray):
        assert a.shape == b.shape and a.dtype == b.dtype, (where, a.shape, b.shape, a.dtype, b.dtype)
        if a.dtype.kind != "f":
            assert np.array_equal(a, b), (where, a, b)
            return
        rtol = RTOL_32 if a.dtype == np.float32 else RTOL
        assert np.allclose(a, b, rtol=rtol, atol=ATOL, equal_nan=True), (where, a, b, np.abs(a - b).max())
    elif isinstance(a, float):
        both_nan = math.isnan(a) and math.isnan(b)
        assert both_nan or math.isclose(a, b, rel_tol=RTOL, abs_tol=ATOL), (where, a, b)
    else:
        assert a == b, (where, a, b)


def _same(a: Any, b: Any, where: str) -> None:
    """a and b equal to the bit, with the same type (and shape and dtype for arrays)."""
    assert type(a) is type(b), (where, type(a), type(b))
    if isinstance(a, np.ndarray):
        assert a.shape == b.shape and a.dtype == b.dtype, (where, a.shape, b.shape, a.dtype, b.dtype)
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), (where, a, b)
        assert a.view(np.uint8).tobytes() == b.view(np.uint8).tobytes(), (where, a, b)  # signs of zeros
    elif isinstance(a, float):
        assert a == b or (math.isnan(a) and math.isnan(b)), (where, a, b)
        assert math.copysign(1.0, a) == math.copysign(1.0, b), (where, a, b)
    else:
        assert a == b, (where, a, b)


def _same_episodes(
    env_id: str, episodes: list[tuple[int, int]], actions: str, **kwargs: Any
) -> tuple[list[str], dict[str, int]]:
    """Run the compiled and the Python path side by side over ``episodes`` ((seed, steps) each,
    a reset before each) with zero, held random or per-step random ``actions``; assert every
    output equal: to the bit but the COG's entries (within :data:`COG_TOL`) in bare playback, to
    rounding (:func:`_close`) with a controller. Returns how each episode ended and how many of
    the compiled environment's steps took each path."""
    bare = kwargs.get("controller") is None
    compiled = gym.make(env_id, engine="mujoco", **kwargs)
    python = gym.make(env_id, engine="mujoco", **kwargs)
    python.unwrapped.use_compiled_step = False  # type: ignore[attr-defined]
    rng = np.random.default_rng(7)
    ends = []
    paths = {"compiled": 0, "python": 0}

    def counted(step: Any) -> Any:
        def counting(action: Any) -> Any:
            out = step(action)
            paths["compiled" if out is not None else "python"] += 1
            return out

        return counting

    try:
        for seed, steps in episodes:
            out_c, out_p = compiled.reset(seed=seed), python.reset(seed=seed)
            _same(out_c[0], out_p[0], "reset obs")
            kernel = compiled.unwrapped._compiled  # type: ignore[attr-defined]
            assert kernel is not None
            if "step" not in vars(kernel):
                kernel.step = counted(kernel.step)
            held = rng.uniform(-1.2, 1.2, compiled.action_space.shape).astype(np.float32)
            end = "running"
            for t in range(steps):
                if actions == "random":
                    action = rng.uniform(-1.2, 1.2, compiled.action_space.shape)  # float64, clipped
                else:
                    action = held if actions == "held" else np.zeros(compiled.action_space.shape, np.float32)
                step_c, step_p = compiled.step(action), python.step(action)
                info_c, info_p = step_c[4], step_p[4]
                assert list(info_c) == list(info_p)
                where = f"seed {seed} step {t}"
                (_same if bare else _close)(step_c[0], step_p[0], f"{where}: obs")
                _same(step_c[2], step_p[2], f"{where}: terminated")
                _same(step_c[3], step_p[3], f"{where}: truncated")
                if bare:
                    assert type(step_c[1]) is type(step_p[1]) is float
                    assert abs(step_c[1] - step_p[1]) <= COG_TOL, (where, step_c[1], step_p[1])
                    for key in COG_KEYS:
                        x, y = info_c[key], info_p[key]
                        assert type(x) is type(y) and np.shape(x) == np.shape(y), (where, key)
                        assert np.abs(np.subtract(x, y)).max() <= COG_TOL, (where, key, x, y)
                else:
                    _close(step_c[1], step_p[1], f"{where}: reward")
                for key in info_c:
                    if not (bare and key in COG_KEYS):
                        (_same if bare else _close)(info_c[key], info_p[key], f"{where}: info[{key!r}]")
                if step_c[2] or step_c[3]:
                    end = "fell" if step_c[2] else "truncated"
                    break
            ends.append(end)
    finally:
        compiled.close()
        python.close()
    return ends, paths


def test_walk_episodes_are_the_python_paths(short_walk: Path) -> None:
    """Bare playback of the short walk: random pushes strong enough to topple it, zero, held and
    per-step random actions (the IK's offsets, clipped), resets in mid-episode and after a fall."""
    ends, paths = _same_episodes(
        "H5Motion-v0",
        [(0, 700), (1, 120), (2, 700), (3, 700)],
        "random",
        motion=str(short_walk),
        controller=None,
        push_impulse_Ns=25.0,
    )
    assert "fell" in ends and "running" in ends
    assert paths["python"] == 0 and paths["compiled"] > 0
    ends, _ = _same_episodes("H5Motion-v0", [(4, 700)], "zero", motion=str(short_walk), controller=None)
    assert ends == ["truncated"]


def test_controlled_episodes_are_the_python_paths(short_walk: Path) -> None:
    """With the torso compliance (its offset through the compiled IK), pushed, with the joint
    residual's actions; with the DCM stabilizer, whose foot adjustments and hip strategy's torso
    tilt go through the compiled IK (no step takes the Python path)."""
    ends, paths = _same_episodes(
        "H5Motion-v0",
        [(0, 700), (5, 700)],
        "held",
        motion=str(short_walk),
        controller="torso_compliance",
        joint_residual=True,
        push_impulse_Ns=22.0,
    )
    assert "fell" in ends
    assert paths["python"] == 0
    _, paths = _same_episodes(
        "H5Motion-v0", [(1, 400)], "zero", motion=str(short_walk), controller="dcm", push_impulse_Ns=10.0
    )
    assert paths["python"] == 0 and paths["compiled"] > 0, paths


@pytest.mark.slow
def test_slanted_zmp_episodes_are_the_python_paths() -> None:
    """The stand-up with arms: the measured ZMP on the slanted support plane, ``zmp_floor`` apart."""
    _same_episodes("H5StandUpArms-v0", [(0, 500)], "zero", controller=None)


def test_compiled_step_is_taken_and_refuses_bad_actions(short_walk: Path) -> None:
    """The compiled path steps the world without ``MujocoWorld.run`` (the Python path's), and a
    non-finite action fails in one line, as on the Python path, with nothing stepped."""
    env = gym.make("H5Motion-v0", motion=str(short_walk), engine="mujoco", controller=None)
    try:
        env.reset(seed=0)
        world = env.unwrapped.world  # type: ignore[attr-defined]

        def refused(*args: Any) -> None:
            raise AssertionError("the Python path's world.run was called")

        world.run = refused
        steps = world.mj_steps
        env.step(np.zeros(env.action_space.shape, np.float32))
        assert world.mj_steps == steps + env.unwrapped.substeps  # type: ignore[attr-defined]
        with pytest.raises(H5GymError, match=r"step: the action has non-finite entries: \[nan, 0.0\]"):
            env.step(np.array([np.nan, 0.0]))
        assert world.mj_steps == steps + env.unwrapped.substeps  # type: ignore[attr-defined]
        env.unwrapped.use_compiled_step = False  # type: ignore[attr-defined]
        with pytest.raises(AssertionError, match="Python path"):
            env.step(np.zeros(env.action_space.shape, np.float32))
    finally:
        env.close()


def test_torso_compliance_law_in_the_kernel_is_the_controllers(short_walk: Path) -> None:
    """The plain torso compliance runs in the compiled step (ControlledEnv hands its state over at
    each reset): step by step the same floats as the controller's own ``command`` on the same
    compiled environment (a subclass keeps the law in Python), to the bit, through pushes, a fall
    and resets with non-default gains; when the Python path takes over in mid-episode the state
    goes back to the controller and the episodes stay the same."""
    from h5gym.controllers import TorsoComplianceController
    from h5gym.wrappers import ControlledEnv

    class PythonLaw(TorsoComplianceController):
        """The same controller, which ControlledEnv does not hand to the kernel."""

    gains = {"k_zmp": 0.9, "k_p": 1.1, "k_d": 0.02, "leak_rad_s": 3.0, "max_offset_m": 0.01}
    envs = [
        ControlledEnv(
            gym.make(
                "H5Motion-v0", motion=str(short_walk), engine="mujoco", controller=None, push_impulse_Ns=24.0
            ),
            law(**gains),
        )
        for law in (TorsoComplianceController, PythonLaw)
    ]
    kernel, python = (env.unwrapped for env in envs)
    rng = np.random.default_rng(3)
    ends, bounded = [], False
    try:
        for seed, switch in ((0, None), (1, 150), (2, None)):
            for env in envs:
                env.reset(seed=seed)
            end = "running"
            for t in range(700):
                if t == switch:  # both to the Python path: the kernel's law goes back to the controller
                    kernel.use_compiled_step = python.use_compiled_step = False  # type: ignore[attr-defined]
                action = rng.uniform(-0.3, 0.3, envs[0].action_space.shape)
                out_k, out_p = envs[0].step(action), envs[1].step(action)
                ran = kernel._compiled.law_ran  # type: ignore[attr-defined]
                assert ran == (switch is None or t < switch), (seed, t)
                for name, a, b in zip(
                    ("obs", "reward", "terminated", "truncated"), out_k, out_p, strict=False
                ):
                    _same(a, b, f"seed {seed} step {t}: {name}")
                assert list(out_k[4]) == list(out_p[4])
                for key in out_k[4]:
                    _same(out_k[4][key], out_p[4][key], f"seed {seed} step {t}: info[{key!r}]")
                _same(kernel.compensation_m, python.compensation_m, "compensation_m")  # type: ignore[attr-defined]
                bounded |= bool(np.abs(out_k[4]["compensation_next_m"]).max() >= gains["max_offset_m"])
                if out_k[2] or out_k[3]:
                    end = "fell" if out_k[2] else "truncated"
                    break
            ends.append((end, t))
            kernel.use_compiled_step = python.use_compiled_step = True  # type: ignore[attr-defined]
    finally:
        for env in envs:
            env.close()
    assert any(end == "fell" for end, _ in ends) and bounded, ends
    assert ends[1][1] > 150, ends  # the Python path took over before the episode ended


def test_tilted_ik_kernel_is_torso_offset_ik(short_walk: Path) -> None:
    """The IK kernel with a torso tilt (about the torso origin or the hips' midpoint), an offset and
    foot adjustments gives TorsoOffsetIK.correction's joint changes within 1e-12 rad at random
    physics steps (on and off the plan's grid), and fails where it raises; the tilt and the pivot
    both change the result by far more than that."""
    from h5gym.envs.commands import FootAdjustment
    from h5gym.envs.vector import _BatchedOffsetIK
    from h5gym.envs.vector_kernels import limb_ik_blend
    from h5gym.errors import InfeasibleMotionError

    env = gym.make("H5Motion-v0", motion=str(short_walk), engine="mujoco", controller=None)
    try:
        env.reset(seed=0)
        base: Any = env.unwrapped
        plan, ik = base.plan, base._ik
        n = len(plan.robot.joint_names)
        batch = _BatchedOffsetIK(
            plan.ik_limbs, np.asarray(plan.torso, dtype=float), plan.traj.dt, base._t_phys, n
        )
        tables = (ik._torso_rot, np.stack(ik._roots), np.asarray(ik.hips_m))
        names = ik.limb_names
        rng = np.random.default_rng(11)
        worst, failures, moved_by_tilt, moved_by_pivot = 0.0, 0, math.inf, math.inf

        def kernel(s: int, offset: np.ndarray, tilt: np.ndarray, hips: bool, feet: np.ndarray) -> np.ndarray:
            out, failed = np.empty((1, n)), np.empty(1, dtype=bool)
            b = batch
            limb_ik_blend(
                np.array([s]), offset[None], b._lo, b._on_grid, b._w_lo, b._w_hi, b._torso, b._rows,
                b._planned, b._columns, b._lengths, b._bend, b._low, b._high, feet[None],
                np.array([feet[:, 5].any()]), out, failed, tilt[None], np.array([hips]), *tables,
            )  # fmt: skip
            return out[0] if not failed[0] else np.full(n, np.nan)

        for _ in range(300):
            s = int(rng.integers(len(base._t_phys)))
            offset = rng.uniform(-0.03, 0.03, 2)
            tilt = rng.uniform(-0.25, 0.25, 2)
            pivot = "hips" if rng.random() < 0.5 else "torso"
            feet = np.zeros((len(names), 6))
            adjustment = {}
            if rng.random() < 0.3:
                limb = int(rng.integers(len(names)))
                feet[limb] = (*rng.uniform(-0.01, 0.01, 3), *rng.uniform(-0.05, 0.05, 2), 1.0)
                x, y, height, pitch, roll = feet[limb, :5].tolist()
                adjustment[names[limb]] = FootAdjustment(
                    height_m=height, pitch_rad=pitch, roll_rad=roll, x_m=x, y_m=y
                )
            got = kernel(s, offset, tilt, pivot == "hips", feet)
            try:
                expected = ik.correction(
                    base._t_list[s], offset, adjustment, torso_tilt_rad=tilt, tilt_pivot=pivot
                )
            except InfeasibleMotionError:
                assert np.isnan(got).all(), s
                failures += 1
                continue
            worst = max(worst, float(np.abs(got - expected).max()))
            untilted = kernel(s, offset, np.zeros(2), False, feet)
            other = kernel(s, offset, tilt, pivot != "hips", feet)
            moved_by_tilt = min(moved_by_tilt, float(np.abs(got - untilted).max()))
            moved_by_pivot = min(moved_by_pivot, float(np.abs(got - other).max()))
    finally:
        env.close()
    assert worst <= 1e-12, worst
    assert moved_by_tilt > 1e-6 and moved_by_pivot > 1e-9, (moved_by_tilt, moved_by_pivot)
    assert failures < 150, failures
