"""The online controller's contact schedule from the soles' measured forces (``contact_timing``):
the rule on synthetic forces, what the base controller receives, and a pushed walk."""

from __future__ import annotations

import math
from collections.abc import MutableMapping
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from h5gym.controllers import OnlineReequilibration
from h5gym.controllers.base import Command
from h5gym.controllers.online import ContactTiming, OnlineGains
from h5gym.envs import make_env
from h5gym.envs.plan import load_plan
from h5gym.eval.setups import SETUP_KWARGS
from h5gym.motion import Foothold

DT = 0.005  # control period, s
LEFT, RIGHT = 0, 1
#: Two steps: the right sole swings 1.0-1.8 s forward by 0.15 m, 4 cm high; then the left 2.0-2.8 s.
STEPS = (
    Foothold("right_leg", 1.0, 1.8, (0.15, -0.09)),
    Foothold("left_leg", 2.0, 2.8, (0.3, 0.09)),
)


def _clock(t: float) -> np.ndarray:
    """The timed schedule of STEPS (left, right loaded)."""
    return np.array([not 2.0 < t < 2.8, not 1.0 < t < 1.8])


def _sole_at(k: int, t: float) -> np.ndarray:
    """The soles' planned positions of STEPS (x forward, z up, m)."""
    step = STEPS[0] if k == RIGHT else STEPS[1]
    start = 0.0 if k == RIGHT else 0.15
    tau = min(max((t - step.lift_s) / (step.land_s - step.lift_s), 0.0), 1.0)
    y = -0.09 if k == RIGHT else 0.09
    return np.array([start + 0.15 * tau, y, 0.04 * math.sin(math.pi * tau)])


def _play(forces: dict[float, tuple[float, float]], until_s: float, depth: float = 0.05) -> list[tuple]:
    """ContactTiming on STEPS from 0.9 s to ``until_s`` (s), the soles' forces (N, left and right)
    set at the given times and held, the measured DCM ``depth`` (m) inside the right sole; per
    control step (time, schedule, offsets, events)."""
    timing = ContactTiming(OnlineGains(contact_timing=1.0), {"left_leg": LEFT, "right_leg": RIGHT})
    timing.reset(len(STEPS))
    out = []
    force = np.array([320.0, 0.0])
    for n in range(round(0.9 / DT), round(until_s / DT) + 1):
        t = n * DT
        for at, value in forces.items():
            if abs(at - t) < 1e-9:
                force = np.array(value)
        active, offsets, events = timing.update(
            t, force, STEPS, _clock(t), _sole_at, lambda k: depth if k == RIGHT else 0.05
        )
        out.append((t, active, offsets, events))
    return out


def _at(rows: list[tuple], t: float) -> tuple:
    return next(r for r in rows if abs(r[0] - t) < 1e-9)


def test_an_early_touchdown_loads_the_sole_at_the_measured_time() -> None:
    rows = _play({1.55: (300.0, 60.0)}, 1.8)
    assert not _at(rows, 1.545)[1][RIGHT]
    touch = [r for r in rows if r[3].get("touchdown_s") is not None]
    assert [r[0] for r in touch] == [pytest.approx(1.55)]
    assert touch[0][3]["late_s"] == pytest.approx(-0.25)
    for t, active, _, _ in rows:
        if 1.55 - 1e-9 <= t < 1.8:
            assert active[RIGHT] and not _clock(t)[RIGHT]  # loaded on the measure, not the clock
    # The loaded sole stays where it touched down: the rest of the planned swing does not move it.
    t, _, offsets, _ = _at(rows, 1.7)
    assert np.allclose(_sole_at(RIGHT, t) + offsets[RIGHT], _sole_at(RIGHT, 1.55))


def test_a_force_in_the_first_half_of_the_swing_is_not_a_touchdown() -> None:
    rows = _play({1.2: (300.0, 60.0)}, 1.399)
    assert not any(r[1][RIGHT] for r in rows if 1.0 < r[0] < 1.4)
    assert _at(_play({1.2: (300.0, 60.0)}, 1.4), 1.4)[3]["touchdown_s"] == pytest.approx(1.4)


def test_a_late_touchdown_keeps_the_sole_unloaded_and_lowers_it() -> None:
    g = OnlineGains()
    rows = _play({1.95: (300.0, 60.0)}, 1.95)
    for t, active, offsets, _ in rows:
        if 1.8 <= t < 1.8 + g.late_margin_s - 1e-9:
            assert active[RIGHT]  # the clock's touchdown, within the margin
        elif 1.8 + g.late_margin_s + 1e-9 < t < 1.95 - 1e-9:
            assert _clock(t)[RIGHT] and not active[RIGHT]
            lowered = -min(g.lower_rate_m_s * (t - 1.8 - g.late_margin_s), g.max_lower_m)
            assert offsets[RIGHT][2] == pytest.approx(lowered)
    t, active, offsets, events = rows[-1]
    assert active[RIGHT] and events["late_s"] == pytest.approx(0.15)
    assert offsets[RIGHT][2] == pytest.approx(-g.lower_rate_m_s * 0.05)  # it stays where it landed


def test_a_lift_off_waits_for_the_other_sole_to_carry_the_share() -> None:
    """The left sole lifts at 2.0 s on the clock; the right (landed at 1.8 s) carries 60 %, then
    90 % at 2.1 s: the left stays loaded and held on the floor until 2.1 s."""
    forces = {1.8: (250.0, 70.0), 1.85: (128.0, 192.0), 2.1: (32.0, 288.0)}
    rows = _play(forces, 2.3)
    for t, active, offsets, _ in rows:
        if 2.0 < t < 2.1 - 1e-9:
            assert active[LEFT] and not _clock(t)[LEFT]
            assert np.allclose(_sole_at(LEFT, t) + offsets[LEFT], _sole_at(LEFT, 2.0))
    t, active, offsets, events = _at(rows, 2.1)
    assert not active[LEFT] and events["held_s"] == pytest.approx(0.1)
    # Let go, the sole follows the planned swing again by the touchdown, never under the floor.
    assert all(_sole_at(LEFT, r[0])[2] + r[2].get(LEFT, np.zeros(3))[2] >= -1e-12 for r in rows)
    # The share reached but the DCM outside the right sole: still held, until max_hold_s.
    held = _play(forces, 2.5, depth=-0.01)
    release = [r[0] for r in held if "held_s" in r[3]]
    assert release == [pytest.approx(2.0 + OnlineGains().max_hold_s, abs=DT + 1e-9)]


class _Recorder:
    """A base controller that records the info it gets."""

    name = "recorder"

    def __init__(self) -> None:
        self.infos: list[MutableMapping[str, Any]] = []

    def gains(self) -> dict[str, float]:
        return {}

    def reset(self, info: MutableMapping[str, Any], control_dt_s: float) -> Command:
        return self.command(info)

    def command(self, info: MutableMapping[str, Any]) -> Command:
        self.infos.append(info)
        return Command(np.zeros(2))


def _base_schedule(right_force: dict[float, float], start_s: float, until_s: float) -> tuple:
    """The online controller (contact timing on) on synthetic info of the walk from ``start_s`` to
    ``until_s`` (s): the plan's COG state, its clock schedule, the left sole carrying the weight and
    the right the given forces (N, from the given times on). The schedule the base got and the
    clock's, (time, right sole loaded) per control step, and the controller's commands."""
    plan = load_plan("walk")
    env = make_env("walk", controller=None)
    _, info0 = env.reset(seed=0)
    env.close()
    names = list(info0["contact_names"])
    left, right = names.index("l_sole"), names.index("r_sole")
    controller = OnlineReequilibration(contact_timing=1.0)
    controller.bind(plan)
    recorder = _Recorder()
    controller.base = recorder  # type: ignore[assignment]
    got, clock, commands = [], [], []
    force_r = 0.0
    for n in range(round(start_s / DT), round(until_s / DT) + 1):
        t = n * DT
        force_r = next((f for at, f in sorted(right_force.items(), reverse=True) if t >= at - 1e-9), 0.0)
        i = round(t / plan.traj.dt)
        force = np.zeros(len(names))
        force[left], force[right] = 320.0 - force_r, force_r
        info = {
            **info0,
            "time_s": t,
            "cog": plan.cog[i].copy(),
            "cog_velocity": plan.cog_velocity[i].copy(),
            "cog_desired": plan.cog[i].copy(),
            "cog_velocity_desired": plan.cog_velocity[i].copy(),
            "zmp_desired": plan.traj.zmp_ref[i].copy(),
            "normal_force": force,
            "contact_active_desired": plan.contact_active[i].copy(),
            "contact_position_desired": plan.contact_position[i].copy(),
            "contact_rotation_desired": plan.contact_rotation[i].copy(),
        }
        commands.append(controller.reset(info, DT) if n == round(start_s / DT) else controller.command(info))
        got.append((t, bool(recorder.infos[-1]["contact_active_desired"][right])))
        clock.append((t, bool(plan.contact_active[i, right])))
    return got, clock, commands


def test_the_base_gets_the_measured_touchdown_not_the_clocks() -> None:
    """The walk's right sole swings 4.2-5.0 s. It carries 60 N from 4.75 s (early): the base
    controller's schedule loads it from then; from 5.25 s (late): the base's schedule unloads it
    from 5.1 s (the margin) to 5.25 s, and the right sole is lowered meanwhile."""
    got, clock, _ = _base_schedule({4.75: 60.0}, 4.1, 5.0)
    for (t, loaded), (_, timed) in zip(got, clock, strict=True):
        if 4.3 < t < 5.0:
            assert not timed
            assert loaded == (t >= 4.75 - 1e-9), t
    got, clock, commands = _base_schedule({5.25: 60.0}, 4.1, 5.3)
    for (t, loaded), (_, timed), command in zip(got, clock, commands, strict=True):
        if 5.0 < t < 5.3 and abs(t - 5.1) > 1e-6:  # not on the margin's end itself (rounding)
            assert timed
            late = 5.1 < t < 5.25 - 1e-9
            assert loaded == (not late), t
            if late:
                assert command.feet["r_sole"].height_m < 0.0


@pytest.mark.slow
def test_a_pushed_walk_s_base_schedule_is_the_measured_touchdowns() -> None:
    """Physics: the walk pushed by 16 N·s (``--max-push``'s seed 1: 4.69 s, −18°, in the right
    sole's swing) with ``online_contact``'s gains over the DCM base without its hip strategy. Every
    touchdown the controller reports is a sole that carries more than ``touchdown_force_N`` in
    PyBullet's sensing at that step, loaded in the base's schedule, its lateness measured from the
    clock's touchdown of that sole (where the plan's schedule loads it); the push makes a sole land
    well before the clock, and the base then has it loaded while the clock has it swinging.

    (Which of ``online_step`` and ``online_contact`` survives this push is a marginal outcome: on
    an Intel Xeon the clock's schedule fell and the measured one walked on, on an AMD EPYC both
    walk on at 16 N·s and both fall at 17, the two CPUs' BLAS rounding the same sums otherwise.)
    """
    gains = SETUP_KWARGS["online_contact"]["controller_gains"]
    controller = OnlineReequilibration(base_gains={"hip_gain": 0.0}, **gains)
    threshold = controller.params.touchdown_force_N
    env = gym.make(
        "H5Motion-v0", motion="walk", controller=controller, push_impulse_Ns=16.0, push_direction="any"
    )
    _, info = env.reset(seed=1)
    soles = [k for k, name in enumerate(info["contact_names"]) if "sole" in name]
    clock_touchdowns: dict[int, list[float]] = {k: [] for k in soles}
    was = np.asarray(info["contact_active_desired"], dtype=bool)
    last, events = float(info["touchdown_measured_s"]), []
    done = False
    while not done:
        _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        done = terminated or truncated
        t, clock = float(info["time_s"]), np.asarray(info["contact_active_desired"], dtype=bool)
        for k in soles:
            if clock[k] and not was[k]:
                clock_touchdowns[k].append(t)
        was = clock
        if info["touchdown_measured_s"] != last:
            last = float(info["touchdown_measured_s"])
            assert last == pytest.approx(t, abs=1e-9)
            events.append(
                (
                    t,
                    float(info["touchdown_late_s"]),
                    info["normal_force"].copy(),
                    info["contact_active_base"].copy(),
                    clock,
                )
            )
    env.close()
    assert len(events) >= 4
    for t, late, force, base, _ in events:
        scheduled = t - late
        landed = [k for k in soles if force[k] > threshold and base[k]]
        assert any(any(abs(c - scheduled) < 0.5 * DT for c in clock_touchdowns[k]) for k in landed), (
            t,
            late,
            clock_touchdowns,
        )
    early = [(t, late, base, clock) for t, late, _, base, clock in events if late <= -0.05]
    assert early, [(t, late) for t, late, *_ in events]
    for t, _, base, clock in early:
        assert any(base[k] and not clock[k] for k in soles), t
