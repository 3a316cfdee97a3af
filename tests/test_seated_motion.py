"""The built-in stand-up from sitting (``motions/stand_up_seated.yaml``: plugin ``stand_up_seated``,
robot ``h5_seated``, H5 with a seat patch under each thigh): its four phases and the planes of their
desired ZMP (paper section 3.4), a statically stable seated start, C2 paths, the equilibration, the
seated start settling in PyBullet, the motion played from seated to standing, and bad input.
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
from h5gym.dynamics.zmp import GRAVITY, cog_positions, multibody_zmp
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
    move while they carry their whole share; while the share fades out (the feed-forward's ramp)
    the hips rise by at most SEAT_RELEASE_M; after the seat lets go the patches stay above it."""
    s = seated_motion()
    wbt = s.wbt
    seat_top = s.loaded.params.seat_height  # type: ignore[attr-defined]
    names, pos, rot = _frames(wbt, s.q)
    fade = link_fade(wbt.robot, names, np.stack([wbt.contacts[n] for n in names], axis=1), wbt.dt)
    _, corners, _ = _corners(wbt, s.q)
    for k, name in enumerate(names):
        if name not in SEAT:
            continue
        whole = wbt.contacts[name] & (fade[:, k] == 1.0)
        assert np.ptp(pos[k][whole], axis=0).max() < 1e-9 and np.ptp(rot[k][whole], axis=0).max() < 1e-9
        np.testing.assert_allclose(corners[whole, k, :, 2], seat_top, atol=1e-9)
        assert corners[0, k, :, 0].max() == pytest.approx(0.0, abs=1e-9)  # front end on the edge
        fading = wbt.contacts[name] & ~whole
        assert fading.sum() > 10 and np.all(corners[fading, k, :, 2] - seat_top <= SEAT_RELEASE_M + 1e-9)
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


def _played() -> dict[str, np.ndarray]:
    """The seated stand-up played at zero action in PyBullet (no compensation, seed 0): per control
    step the time, the measured ZMP on the desired plane, the floor ZMP, the patches' normal forces,
    the torso's position and its plan; the plan's multibody ZMP on the desired plane at that time."""
    env = gym.make("H5StandUpSeated-v0", compensator=False)
    plan = env.unwrapped.plan  # type: ignore[attr-defined]
    env.reset(seed=0)
    rows: dict[str, list[np.ndarray]] = {k: [] for k in ("t", "measured", "floor", "force", "torso", "plan")}
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    while True:
        _, _, terminated, truncated, info = env.step(zero)
        for key, name in (
            ("t", "time_s"),
            ("measured", "zmp_measured"),
            ("floor", "zmp_floor"),
            ("force", "normal_force"),
            ("torso", "torso_position"),
            ("plan", "torso_position_desired"),
        ):
            rows[key].append(np.array(info[name], dtype=float))
        if terminated or truncated:
            break
    names = env.unwrapped.contact_names  # type: ignore[attr-defined]
    env.close()
    out = {key: np.array(value) for key, value in rows.items()}
    q = np.concatenate([plan.traj.q[:, :7], plan.joints], axis=1)
    reference, _ = multibody_zmp(plan.robot, q, plan.traj.dt, plan.traj.zmp_ref, plan.traj.support_normal)
    i = np.minimum(np.round(out["t"] / plan.traj.dt).astype(int), len(plan.t) - 1)
    out["multibody"], out["normal"] = reference[i], plan.traj.support_normal[i]
    out["fell"] = np.asarray(terminated)
    out["names"] = np.asarray(names)
    return out


def test_the_seated_start_settles_on_the_seat() -> None:
    """The first posture has the seat patches on the seat top and the soles on the floor (zero
    distance: nothing is dropped); after the environment's settling (0.5 s held by the servos) in
    PyBullet the body has moved less than a millimetre and the seat and the feet share the weight."""
    from h5gym.envs import make_env

    s = seated_motion()
    env = make_env("stand_up_seated", controller=None)
    env.reset(seed=0)
    world = env.unwrapped.world  # type: ignore[attr-defined]
    q, _ = world.state()
    plan_q = env.unwrapped.plan.traj.q[0]  # type: ignore[attr-defined]
    names = list(env.unwrapped.contact_names)  # type: ignore[attr-defined]
    force = dict(zip(names, world.sensing().normal_force, strict=True))
    env.close()
    corners = contact_corners(s.wbt.robot, plan_q, [*SEAT, *SOLES])
    for name in SEAT:
        np.testing.assert_allclose(corners[name][:, 2], s.loaded.params.seat_height, atol=1e-9)  # type: ignore[attr-defined]
    for name in SOLES:
        np.testing.assert_allclose(corners[name][:, 2], 0.0, atol=1e-9)
    assert np.linalg.norm(q[:3] - plan_q[:3]) < 1e-3
    weight = s.wbt.robot.mass * GRAVITY
    assert all(force[n] > 0.2 * weight for n in SEAT) and all(force[n] > 0.1 * weight for n in SOLES), force
    assert sum(force.values()) == pytest.approx(weight, rel=0.02)
    assert all(force[n] < 1.0 for n in PALMS)


@pytest.mark.slow
def test_plays_from_seated_to_standing_measuring_the_zmp_on_its_planes() -> None:
    """Zero action, no compensation, PyBullet: from seated to standing without a fall, the seat
    letting go (the thighs carry nothing 0.3 s after the seat lets go), standing at the end within
    5 mm of the plan; the ZMP measured on the desired plane (``zmp_measured``, from every loaded
    patch) against the plan's multibody ZMP on that plane, horizontally.

    Bounds. At rest (seated, before the lean; standing at the end) the servo holds the planned COG to
    a millimetre and the ZMP error is that of the COG: 3 mm RMS (measured 0.9 and 1.6 mm). While the
    load moves between the seat, the hands and the feet, the over-constrained body (three rigid
    contacts held by stiff joint servos) passes the load in steps of one or two control steps that
    the plan's smooth split has not, and the slanted planes (52-70° from the floor) amplify them
    (their ZMP moves by M / (n·f), n·f ≈ 0.3-0.5 f_z): 15 mm RMS and 10 mm median on the slanted
    planes over the whole motion (measured 10.8 and 2.7 mm; at worst 87 mm for one control step).
    """
    run = _played()
    assert not run["fell"]
    names = list(run["names"])
    t = run["t"]
    wbt = seated_motion().wbt
    times = _times(wbt)
    after = t > times["seat_off"] + 0.3
    assert np.all(run["force"][np.ix_(after, [names.index(n) for n in SEAT])] < 1.0)
    assert np.linalg.norm(run["torso"][-1] - run["plan"][-1]) < 0.005
    error = np.linalg.norm(run["measured"][:, :2] - run["multibody"][:, :2], axis=1)
    slanted = (run["normal"][:, 2] < 1.0 - 1e-12) & (t > 0.05)
    rest = ((t > 0.05) & (t < seated_motion().loaded.params.settle_time)) | (t > t[-1] - 1.0)  # type: ignore[attr-defined]
    rms = {k: float(np.sqrt(np.mean(error[m] ** 2))) for k, m in (("rest", rest), ("slanted", slanted))}
    assert rms["rest"] < 0.003 and rms["slanted"] < 0.015, rms
    assert float(np.median(error[slanted])) < 0.010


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
