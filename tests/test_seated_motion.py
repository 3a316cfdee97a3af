"""The built-in stand-up from sitting (``motions/stand_up_seated.yaml``: plugin ``stand_up_seated``,
robot ``h5_seated``, H5 with a seat patch under each thigh): its four phases and the planes of their
desired ZMP (paper section 3.4), a statically stable seated start, C2 paths, the equilibration, the
seated start settling in PyBullet, the motion played from seated to standing with its measured
plane ZMP against the played motion's multibody ZMP (Newton-Euler) and against the plan's (the
servo's tracking error), and bad input.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from h5gym_plugins.stand_up_seated import SEAT_RELEASE_M
from test_builtin_motions import MOTIONS_DIR, Built, built_motion, is_c2, max_jerk, paths

from h5gym.dynamics.feedforward import link_fade
from h5gym.dynamics.support import contact_corners, equilibrium_check, zmp_margin_on_floor
from h5gym.dynamics.wbt import WholeBodyTrajectory
from h5gym.dynamics.zmp import (
    GRAVITY,
    CentroidalTrajectory,
    centroidal_of_states,
    centroidal_trajectory,
    cog_positions,
    plane_zmp,
    zmp_difference_terms,
)
from h5gym.equilibrium.generator import equilibrate
from h5gym.motion.authoring import contact_plane

UP = np.array([0.0, 0.0, 1.0])
SEATED = MOTIONS_DIR / "stand_up_seated.yaml"
SOLES = ("l_sole", "r_sole")
PALMS = ("l_palm", "r_palm")
SEAT = ("l_thigh", "r_thigh")


def seated_motion() -> Built:
    """The seated stand-up built, at Δt/2 too, and equilibrated (once per session)."""
    return built_motion("stand_up_seated")


def _times(wbt: WholeBodyTrajectory) -> dict[str, float]:
    p = seated_motion().loaded.params
    lean_end = p.settle_time + p.lean_time  # type: ignore[attr-defined]
    return {
        "lean_end": lean_end,
        "seat_off": float(wbt.meta["seat_off_s"]),
        "push_end": float(wbt.meta["seat_off_s"]) + p.push_time,  # type: ignore[attr-defined]
        "lift": float(wbt.meta["lift_off_s"]),
    }


def _corners(wbt: WholeBodyTrajectory, q: np.ndarray) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Contact names, world corners (T, k, 4, 3) from the configurations, activity (T, k)."""
    names = list(wbt.contacts)
    corners = contact_corners(wbt.robot, q, names)
    return (
        names,
        np.stack([corners[n] for n in names], axis=1),
        np.stack([wbt.contacts[n] for n in names], axis=1),
    )


def test_the_four_phases_and_the_planes_of_their_zmp() -> None:
    """Seated (seat patches and soles) → hands placed (and all three) → hands and feet → feet; the
    desired ZMP on the plane of seat patches and soles while seated, on the plane of palms and soles
    once the seat has let go, on the floor after the hands lift; the COG over it at every sample,
    at least 1 cm inside the hull of the loaded patches."""
    s = seated_motion()
    wbt, q, t = s.wbt, s.q, s.wbt.t
    times = _times(wbt)
    starts = wbt.meta["phase_times_s"]
    assert [starts[k] for k in ("shift", "lift-off", "turn", "rise")] == pytest.approx(
        [times[k] for k in ("lean_end", "seat_off", "push_end", "lift")]
    )
    for name in SOLES:
        assert wbt.contacts[name].all()
    for name in SEAT:
        np.testing.assert_array_equal(wbt.contacts[name], t <= times["seat_off"])
    for name in PALMS:
        np.testing.assert_array_equal(wbt.contacts[name], (t >= times["lean_end"]) & (t <= times["lift"]))
    poses = {n: (p[0], r[0]) for n, p, r in zip(*_frames(wbt, q), strict=True)}
    seat_plane = contact_plane(wbt.robot, {n: poses[n] for n in (*SEAT, *SOLES)})
    k = int(np.searchsorted(t, times["seat_off"]))
    hands = {n: (p[k], r[k]) for n, p, r in zip(*_frames(wbt, q), strict=True)}
    hands_plane = contact_plane(wbt.robot, {n: hands[n] for n in (*PALMS, *SOLES)})
    assert 40.0 < np.degrees(np.arccos(seat_plane[1][2])) < 80.0  # slanted: seat top above the floor
    for mask, (origin, normal) in (
        (t < times["lean_end"], seat_plane),
        ((t >= times["seat_off"]) & (t <= times["push_end"]), hands_plane),
        (t >= times["lift"], (np.zeros(3), UP)),
    ):
        np.testing.assert_allclose(wbt.support_normal[mask], np.tile(normal, (mask.sum(), 1)), atol=1e-9)
        np.testing.assert_allclose((wbt.zmp_ref[mask] - origin) @ normal, 0.0, atol=1e-9)
    np.testing.assert_allclose(s.cog[:, :2], wbt.zmp_ref[:, :2], atol=1e-6)
    _, corners, active = _corners(wbt, q)
    assert zmp_margin_on_floor(s.cog, corners, active).min() > 0.01


def _frames(wbt: WholeBodyTrajectory, q: np.ndarray) -> tuple[list[str], np.ndarray, np.ndarray]:
    from h5gym.dynamics.kinematics import frame_poses

    names = list(wbt.contacts)
    pos, rot = frame_poses(wbt.robot, q, [wbt.robot.contacts[n].frame for n in names])
    return names, np.moveaxis(pos, 1, 0), np.moveaxis(rot, 1, 0)


def test_the_seat_holds_the_thighs_until_it_lets_go() -> None:
    """The seat patches lie level on the seat top with their front ends on its front edge and do not
    move until the weight shift; over the shift the hips rise by SEAT_RELEASE_M, the patches by at
    most that, while the feed-forward's share of the seat fades out over its last part (and the
    palms' fades in from their touching); after the seat lets go the patches stay above it."""
    s = seated_motion()
    wbt = s.wbt
    t = wbt.t
    times = _times(wbt)
    seat_top = s.loaded.params.seat_height  # type: ignore[attr-defined]
    names, pos, rot = _frames(wbt, s.q)
    faded = tuple(wbt.meta["fade_contacts"])
    assert set(faded) == set(PALMS)
    fade = link_fade(wbt.robot, names, np.stack([wbt.contacts[n] for n in names], axis=1), wbt.dt, faded)
    _, corners, _ = _corners(wbt, s.q)
    shift = (t > times["lean_end"]) & (t <= times["seat_off"])
    for k, name in enumerate(names):
        if name in PALMS:  # from 0 at touching, whole before the seat starts to give up its share
            on = np.flatnonzero(wbt.contacts[name])
            assert fade[on[0], k] == 0.0 and np.all(fade[on[0] : on[0] + 10, k] < 1.0)
            assert np.all(np.diff(fade[on[0] : on[0] + 70, k]) >= 0.0) and fade[on[0] + 70, k] == 1.0
        if name not in SEAT:
            continue
        still = wbt.contacts[name] & (t <= times["lean_end"])
        assert np.ptp(pos[k][still], axis=0).max() < 1e-9 and np.ptp(rot[k][still], axis=0).max() < 1e-9
        np.testing.assert_allclose(corners[still, k, :, 2], seat_top, atol=1e-9)
        assert corners[0, k, :, 0].max() == pytest.approx(0.0, abs=1e-9)  # front end on the edge
        rise = corners[shift, k, :, 2] - seat_top
        assert np.all(np.diff(rise, axis=0) >= -1e-12) and rise.max() <= SEAT_RELEASE_M + 1e-9
        assert rise[-1].min() > 0.5 * SEAT_RELEASE_M  # the thigh tilts a little as the knee unfolds
        fading = wbt.contacts[name] & (fade[:, k] < 1.0)
        assert fading.sum() > 10 and np.all(shift[fading])
        assert np.all(corners[~wbt.contacts[name], k, :, 2] > seat_top)


def test_paths_are_c2_and_the_equilibration_reaches_1_mm() -> None:
    s = seated_motion()
    dt = s.wbt.dt
    coarse, fine = paths(s.wbt), paths(s.fine)
    for key in coarse:
        assert is_c2(coarse[key], fine[key], dt), (
            key,
            max_jerk(coarse[key], dt),
            max_jerk(fine[key], 0.5 * dt),
        )
    assert s.result.stop_reason == "tolerance", s.result.error_history_mm
    assert s.result.final_error_mm <= 1.0 < s.result.error_history_mm[0]


def test_the_seated_start_is_statically_stable() -> None:
    """At rest in the first posture the COG's vertical meets the slanted plane of seat patches and
    soles more than 3 cm inside their polygon, and that plane carries it; the feet alone cannot."""
    s = seated_motion()
    robot = s.wbt.robot
    force = robot.mass * GRAVITY * UP
    corners = contact_corners(robot, s.q[0], [*SOLES, *SEAT])
    result = equilibrium_check(force, np.cross(s.cog[0], force), corners)
    assert result.equilibrated and result.margin > 0.03, result.margin
    assert result.plane is not None and set(result.plane.contacts) == {*SOLES, *SEAT}
    feet = equilibrium_check(force, np.cross(s.cog[0], force), {n: corners[n] for n in SOLES})
    assert not feet.equilibrated and feet.margin < -0.03, feet.margin


@pytest.fixture(scope="module")
def played() -> dict[str, np.ndarray]:
    """The seated stand-up played once at zero action in PyBullet (no compensation, seed 0), one
    control step per physics step (``control_hz`` = ``physics_hz`` = 1 kHz: the servo targets and
    the physics of the 200 Hz env, every physics step's measurement seen). Per step k: time t_k
    (s); the measured ZMP on the desired plane, the floor ZMP and the desired ZMP, the plane's point
    p0 (world, m, (T, 3)); the plane's normal n (the plan's sample nearest t_k, as the env takes
    it); the patches' normal forces (N, (T, k)) and centres of
    pressure (world, m, (T, k, 3)); the torso's position and its plan (m); the
    simulator's q_k and v_k, and q, v before the first step; the plan's configurations."""
    env = gym.make("H5StandUpSeated-v0", compensator=False, control_hz=1000.0)
    plan = env.unwrapped.plan  # type: ignore[attr-defined]
    env.reset(seed=0)
    world = env.unwrapped.world  # type: ignore[attr-defined]
    q0, v0 = world.state()
    keys = {
        "t": "time_s",
        "measured": "zmp_measured",
        "floor": "zmp_floor",
        "point": "zmp_desired",
        "force": "normal_force",
        "cop": "contact_cop",
        "torso": "torso_position",
        "plan": "torso_position_desired",
    }
    rows: dict[str, list[np.ndarray]] = {k: [] for k in (*keys, "q", "v")}
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    while True:
        _, _, terminated, truncated, info = env.step(zero)
        for key, name in keys.items():
            rows[key].append(np.array(info[name], dtype=float))
        q, v = world.state()
        rows["q"].append(q)
        rows["v"].append(v)
        if terminated or truncated:
            break
    names = env.unwrapped.contact_names  # type: ignore[attr-defined]
    env.close()
    out = {key: np.array(value) for key, value in rows.items()}
    nearest = np.minimum(np.round(out["t"] / plan.traj.dt).astype(int), len(plan.t) - 1)
    out.update(
        q0=q0,
        v0=v0,
        normal=plan.traj.support_normal[nearest],
        plan_q=np.concatenate([plan.traj.q[:, :7], plan.joints], axis=1),
        plan_t=plan.t,
        fell=np.asarray(terminated),
        names=np.asarray(names),
    )
    return out


def _phases(t: np.ndarray) -> dict[str, np.ndarray]:
    """Masks of the control steps at times ``t`` (s) in each phase (the trajectory's meta
    ``phase_times_s``): seated at rest (after the first 50 ms, while the contacts load), lean,
    weight shift, lift-off, turn, rise, standing at rest."""
    starts = {"seated": 0.05, **seated_motion().wbt.meta["phase_times_s"]}
    edges = [*starts.values(), np.inf]
    return {n: (t > a) & (t <= b) for n, a, b in zip(starts, edges[:-1], edges[1:], strict=True)}


def _newton_euler(run: dict[str, np.ndarray]) -> CentroidalTrajectory:
    """The played motion's COG and momentum rates, physics step by physics step: the simulator's
    states by :func:`centroidal_of_states` (PyBullet steps by semi-implicit Euler: the rates are the
    steps' contact forces, those the env measures)."""
    q = np.vstack([run["q0"][None], run["q"]])
    v = np.vstack([run["v0"][None], run["v"]])
    return centroidal_of_states(seated_motion().wbt.robot, q, v, float(run["t"][1] - run["t"][0]))


def _plan_at(run: dict[str, np.ndarray]) -> CentroidalTrajectory:
    """The plan's COG, COG acceleration and angular momentum rate (the generator's differences on
    its grid) interpolated to the played steps' times."""
    plan = centroidal_trajectory(seated_motion().wbt.robot, run["plan_q"], seated_motion().wbt.dt)

    def at(x: np.ndarray) -> np.ndarray:
        return np.column_stack([np.interp(run["t"], run["plan_t"], x[:, j]) for j in range(3)])

    cog, acc, spin = at(plan.cog), at(plan.cog_acc), at(plan.angular_momentum_rate)
    return CentroidalTrajectory(plan.mass, cog, acc, np.zeros_like(spin), spin)


@pytest.mark.slow
def test_the_measured_plane_zmp_is_the_multibody_zmp_of_the_played_motion(
    played: dict[str, np.ndarray],
) -> None:
    """Newton-Euler on the played motion: the total contact wrench is the momentum's rate less
    gravity, so the env's ``zmp_measured`` (the plane ZMP of the forces on every loaded patch) is
    the multibody ZMP p0 + n × M_p0 / (n · f) (the core's :func:`plane_zmp`, same plane) of the
    simulator's own motion, step by step, from seated to standing: within 0.5 mm at every physics
    step (measured at most 0.3 mm: the one-step difference of the momentum evaluates the momentum
    matrix at the step's ends, not along it).

    The bound is far below what a wrong measurement gives: on the slanted planes the floor ZMP (the
    measurement on the wrong plane) lies a median of 0.25 m away (horizontally only about a
    millimetre: at rest every plane through the soles' line has its ZMP on the vertical through the
    COG), the ZMP with its moment's sign flipped (about p0, the desired ZMP, near the ZMP itself)
    beyond 0.5 mm at most steps and by centimetres at the worst, and the ZMP without the seat's
    forces (seated) or the palms' (lift-off) beyond it at every step, by centimetres in the median.
    """
    run = played
    cen = _newton_euler(run)
    force, point, normal = cen.force, run["point"], run["normal"]
    moment = cen.moment(point)
    ne = plane_zmp(force, moment, point, normal)
    error = np.linalg.norm(run["measured"] - ne, axis=1)
    assert error.max() < 5e-4, (error.max(), run["t"][np.argmax(error)])
    slanted = (normal[:, 2] < 1.0 - 1e-12) & (run["t"] > 0.05)
    floor = np.linalg.norm(run["floor"][slanted] - ne[slanted], axis=1)
    flipped = plane_zmp(force, -moment, point, normal)
    flip = np.linalg.norm(flipped[slanted, :2] - ne[slanted, :2], axis=1)
    assert np.median(floor) > 0.1, np.median(floor)
    assert np.mean(flip > 5e-4) > 0.5 and flip.max() > 0.01, (np.median(flip), flip.max())
    names = list(run["names"])
    for group, phase in ((SEAT, "seated"), (PALMS, "lift-off")):
        # the wrench without the group's normal forces (vertical: the patches lie level) at their CoP
        k, m = [names.index(n) for n in group], _phases(run["t"])[phase]
        lost = run["force"][m][:, k, None] * UP
        less = plane_zmp(
            force[m] - lost.sum(axis=1),
            moment[m] - np.cross(run["cop"][m][:, k] - point[m, None], lost).sum(axis=1),
            point[m],
            normal[m],
        )
        omitted = np.linalg.norm(less - ne[m], axis=1)
        print(phase, np.median(omitted), omitted.min(), np.mean(omitted > 5e-4))
    print(
        "flip",
        np.median(flip),
        flip.max(),
        np.mean(flip > 5e-4),
        "floor",
        np.median(floor),
        "err",
        error.max(),
    )


@pytest.mark.slow
def test_the_played_zmp_departs_from_the_plans_by_the_servos_tracking_error(
    played: dict[str, np.ndarray],
) -> None:
    """The measured ZMP p against the plan's multibody ZMP p̄ on the same plane (p0, n) is the
    servo's tracking error seen through the ZMP: |p - p̄| is bounded by
    :func:`zmp_difference_terms` of the played motion (Newton-Euler, the test above) against the
    plan (the generator's differences, interpolated to each physics step), the terms of the COG's
    tracking error δc, of its acceleration error δc̈ and of the angular momentum rate's error,
    [|f| |δc| + (|c̄ - p0| + |p - p0|) m |δc̈| + |δ(dL/dt)|] / (n · f̄). The test checks that bound at
    every physics step (with the 0.5 mm of the measurement against Newton-Euler) and what the servo
    holds: the COG within 5 mm of the plan throughout, and at rest (seated before the lean,
    standing at the end) the ZMP within 3 mm RMS.

    Why the ZMP moves by centimetres where the COG moves by a millimetre: on planes 59-66° from the
    floor n · f̄ is about half the weight and the COG lies 0.2-0.4 m from p0, so every 0.1 m/s² of
    COG acceleration error moves the plane ZMP by 4-8 mm. The servo's joint errors are hundredths
    of a degree, but the rigid contacts change their load within a few physics steps (a palm
    touching, a thigh letting go, load passing between the thighs' line contacts): accelerations of
    tenths of m/s² from displacements of micrometres. docs/motions.md gives the terms per phase.
    """
    run = played
    point, normal, t = run["point"], run["normal"], run["t"]
    cen = _newton_euler(run)
    ne = plane_zmp(cen.force, cen.moment(point), point, normal)
    plan = _plan_at(run)
    planned = plane_zmp(plan.force, plan.moment(point), point, normal)
    bound = zmp_difference_terms(cen, plan, ne, point, normal).sum(axis=1)

    def norm(x: np.ndarray) -> np.ndarray:
        return np.linalg.norm(x, axis=1)

    error = norm(run["measured"] - planned)
    assert np.all(error <= bound + 5e-4), np.max(error - bound)
    assert norm(cen.cog - plan.cog).max() < 0.005
    phases = _phases(t)
    for phase in ("seated", "standing"):
        horizontal = norm(run["measured"][phases[phase], :2] - planned[phases[phase], :2])
        assert np.sqrt(np.mean(horizontal**2)) < 0.003, phase


def test_the_zmp_difference_terms_bound_the_zmp_difference() -> None:
    """On random motions and planes the three terms bound the distance between the two ZMPs, and
    closely (the bound is the triangle inequality on an exact expression): a term left out or a
    factor wrong breaks one of the two."""
    rng = np.random.default_rng(0)
    n = 2000

    def motion(cog: np.ndarray) -> CentroidalTrajectory:
        return CentroidalTrajectory(
            30.0, cog, rng.normal(0.0, 2.0, (n, 3)), np.zeros((n, 3)), rng.normal(0.0, 5.0, (n, 3))
        )

    reference = motion(rng.normal(0.0, 0.3, (n, 3)) + 0.5 * UP)
    actual = motion(reference.cog + rng.normal(0.0, 0.01, (n, 3)))
    tilt = rng.uniform(0.0, 1.2, n)
    normal = np.column_stack([np.sin(tilt), np.zeros(n), np.cos(tilt)])
    point = rng.normal(0.0, 0.1, (n, 3))
    zmp = plane_zmp(actual.force, actual.moment(point), point, normal)
    ref_zmp = plane_zmp(reference.force, reference.moment(point), point, normal)
    terms = zmp_difference_terms(actual, reference, zmp, point, normal)
    ratio = np.linalg.norm(zmp - ref_zmp, axis=1) / terms.sum(axis=1)
    assert ratio.max() <= 1.0 + 1e-9 and np.median(ratio) > 0.2, (ratio.max(), np.median(ratio))
    for k in range(3):  # each term is needed
        assert np.any(np.linalg.norm(zmp - ref_zmp, axis=1) > np.delete(terms, k, axis=1).sum(axis=1))


@pytest.mark.slow
def test_plays_from_seated_to_standing_measuring_the_zmp_on_its_planes(played: dict[str, np.ndarray]) -> None:
    """Zero action, no compensation, PyBullet: from seated to standing without a fall, the seat
    letting go (the thighs carry nothing 0.3 s after the seat lets go), standing at the end within
    5 mm of the plan.
    """
    run = played
    assert not run["fell"]
    names = list(run["names"])
    after = run["t"] > _times(seated_motion().wbt)["seat_off"] + 0.3
    assert np.all(run["force"][np.ix_(after, [names.index(n) for n in SEAT])] < 1.0)
    assert np.linalg.norm(run["torso"][-1] - run["plan"][-1]) < 0.005


@pytest.mark.parametrize(
    ("params", "robot", "needle"),
    [
        (
            "{seat_height: 0.18}",
            "h5_seated",
            "params.seat_height: the legs cannot sit on a seat 0.180 m high",
        ),
        (
            "{seat_height: 0.40}",
            "h5_seated",
            "params.seat_height: the legs cannot sit on a seat 0.400 m high",
        ),
        (
            "{seat_contacts: [l_thig]}",
            "h5_seated",
            "params.seat_contacts: robot 'h5_seated' has no contact 'l_thig'",
        ),
        ("{}", "h5", "robot: robot 'h5' has no contact on a link to sit on"),
        ("{lean_pitch: 0.0, palm_forward: 0.13}", "h5_seated", "params.lean_pitch: leaning by 0.00 rad"),
    ],
    ids=["seat_too_low", "seat_too_high", "unknown_seat_contact", "robot_without_seat", "cog_behind_palms"],
)
def test_bad_seated_motion_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], params: str, robot: str, needle: str
) -> None:
    """``h5gym validate`` on a seated motion the robot cannot sit or stand up in: exit 2, one line
    on stderr naming the file and the field, nothing on stdout."""
    from h5gym.cli import main

    path = tmp_path / "seated.yaml"
    path.write_text(f"plugin: stand_up_seated\nrobot: {robot}\nparams: {params}\n")
    assert main(["validate", str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and str(path) in err and needle in err, err


def test_h5_seated_is_what_the_builder_writes() -> None:
    """``h5_seated.yaml`` is ``h5.yaml`` plus the two thigh patches, as the builder writes it."""
    import yaml

    from h5gym.robots import BUILTIN
    from h5gym.robots.builder import HumanoidParams, build_robot_file, seated_robot_file

    params = HumanoidParams.model_validate(
        yaml.safe_load((BUILTIN["h5"].parent / "h5_params.yaml").read_text())
    )
    seated = yaml.safe_load(BUILTIN["h5_seated"].read_text())
    assert seated == seated_robot_file(params, "h5.urdf")
    plain = build_robot_file(params, "h5.urdf")
    assert {k: v for k, v in seated.items() if k not in ("name", "contacts")} == {
        k: v for k, v in plain.items() if k not in ("name", "contacts")
    }
    assert set(seated["contacts"]) - set(plain["contacts"]) == set(SEAT)


def test_another_robot_sits_with_a_robot_file_contact_and_the_parameters() -> None:
    """The second humanoid (other proportions and names; its seat patches from the builder, nothing
    else of the plugin changed): seated, stands up within its joint limits, statically stable, and
    the equilibration reaches its tolerance."""
    import sys

    sys.path.insert(0, str(Path(__file__).parent))
    from conftest import second_humanoid_params

    from h5gym.dynamics.robot import build_robot
    from h5gym.motion.registry import get_plugin
    from h5gym.robots.builder import build_urdf, seated_robot_file

    params = second_humanoid_params()
    robot = build_robot(build_urdf(params), seated_robot_file(params, "second.urdf"))
    plugin = get_plugin("stand_up_seated")()
    motion = plugin.Params(seat_height=0.28, push_pitch=0.5, lift_margin=0.08)
    wbt = plugin.build(motion, robot, plugin.default_scene(motion), 0.005)
    q = wbt.configurations()
    for limb in robot.limbs.values():
        assert np.all(q[:, limb.q_index] >= limb.lower - 1e-9) and np.all(
            q[:, limb.q_index] <= limb.upper + 1e-9
        )
    _, corners, active = _corners(wbt, q)
    assert zmp_margin_on_floor(cog_positions(robot, q), corners, active).min() > 0.01
    seat = [k for k, n in enumerate(wbt.contacts) if n in robot.link_contacts]
    np.testing.assert_allclose(corners[0, seat, :, 2], motion.seat_height, atol=1e-9)
    assert equilibrate(wbt, progress=False).stop_reason == "tolerance"
