"""A stand-up's ZMP on its planes against time, as the environment measures it, and what separates
it from the plan's.

Plays a stand-up's environment (default ``H5StandUpSeated-v0``, from sitting; ``H5StandUpArms-v0``
starts with the pelvis off the seat) at zero action (no compensation, seed 0) in PyBullet (or
``--engine mujoco``) and draws,
against time, the desired ZMP, the plan's multibody ZMP on the desired plane, the measured ZMP on
that plane (``info["zmp_measured"]``) and the floor ZMP (``info["zmp_floor"]``): x and z, world
frame, m, with the samples on slanted planes (seat patches and soles, palms and soles) shaded, and
the normal forces on the patches.

It prints, per phase (the trajectory's meta ``phase_times_s``, where it has one) and over the
slanted-plane samples, the horizontal distance of the measured ZMP to the plan's multibody ZMP
(RMS, median, largest and when), and splits it (docs/motions.md, "Standing up from sitting"):

- ``meas-NE``: the measured ZMP against the multibody ZMP of the played motion itself, from the
  simulator's states (:func:`~h5gym.dynamics.zmp.centroidal_of_states`, the momentum's rate over
  each control step), largest distance. With ``--control-hz`` equal to the physics rate (1000) this
  is Newton-Euler, zero to rounding; at the env's 200 Hz it is what one physics step's forces (the
  measurement) differ from the control step's mean;
- ``NE-plan``: the played motion's multibody ZMP against the plan's (RMS): the servo's tracking
  error, and the RMS of its three bounding terms (:func:`~h5gym.dynamics.zmp.zmp_difference_terms`:
  COG error, COG acceleration error, angular momentum rate error);
- the largest COG tracking error and the RMS joint tracking error.

It writes the table as JSON.

    python scripts/stand_up_zmp.py [--env H5StandUpSeated-v0] [--control-hz 1000] [--engine mujoco]
        [--out docs/img] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import h5gym  # noqa: F401  (registers the environments)
from h5gym.dynamics.zmp import (
    CentroidalTrajectory,
    centroidal_of_states,
    centroidal_trajectory,
    plane_zmp,
    zmp_difference_terms,
)
from h5gym.envs import BUILTIN_ENVS
from h5gym.plots import plt, save_figure


def play(env_id: str, control_hz: float | None, engine: str = "pybullet") -> dict[str, np.ndarray]:
    """Per control step of ``env_id`` (at ``control_hz``, None: the env's; in ``engine``): time (s); measured,
    floor and desired ZMP (world, m, (T, 3)); the desired plane's normal (the plan's nearest
    sample); the plan's multibody ZMP on that plane and the played motion's (from the simulator's
    states) with the terms bounding their distance (m, (T, 3)); the COG and joint tracking errors
    (m, rad); whether the plane is slanted; the patches' normal forces (N, (T, k)) and names; the
    phases' start times (s)."""
    rate: dict[str, Any] = {} if control_hz is None else {"control_hz": control_hz}
    env = gym.make(env_id, compensator=False, engine=engine, **rate)
    plan = env.unwrapped.plan  # type: ignore[attr-defined]
    env.reset(seed=0)
    world = env.unwrapped.world  # type: ignore[attr-defined]
    q0, v0 = world.state()
    zero = np.zeros_like(env.action_space.sample())
    names = {
        "measured": "zmp_measured",
        "floor": "zmp_floor",
        "desired": "zmp_desired",
        "force": "normal_force",
    }
    rows: dict[str, list[np.ndarray]] = {key: [] for key in ("t", "q", "v", *names)}
    while True:
        _, _, terminated, truncated, info = env.step(zero)
        for key, name in names.items():
            rows[key].append(np.asarray(info[name], dtype=float))
        rows["t"].append(np.asarray(info["time_s"]))
        q, v = world.state()
        rows["q"].append(q)
        rows["v"].append(v)
        if terminated or truncated:
            break
    env.close()
    out = {key: np.array(value) for key, value in rows.items()}
    t, point = out["t"], out["desired"]
    normal = plan.traj.support_normal[np.minimum(np.round(t / plan.traj.dt).astype(int), len(plan.t) - 1)]
    played = centroidal_of_states(
        plan.robot, np.vstack([q0[None], out["q"]]), np.vstack([v0[None], out["v"]]), float(t[1] - t[0])
    )
    q_plan = np.concatenate([plan.traj.q[:, :7], plan.joints], axis=1)
    reference = centroidal_trajectory(plan.robot, q_plan, plan.traj.dt)

    def at(x: np.ndarray) -> np.ndarray:
        return np.column_stack([np.interp(t, plan.t, x[:, j]) for j in range(x.shape[1])])

    spin = at(reference.angular_momentum_rate)
    planned = CentroidalTrajectory(reference.mass, at(reference.cog), at(reference.cog_acc), spin, spin)
    out["multibody"] = plane_zmp(planned.force, planned.moment(point), point, normal)
    out["played"] = plane_zmp(played.force, played.moment(point), point, normal)
    out["terms"] = zmp_difference_terms(played, planned, out["played"], point, normal)
    out["cog_error"] = np.linalg.norm(played.cog - planned.cog, axis=1)
    out["joint_error"] = out["q"][:, 7:] - at(q_plan[:, 7:])
    out["slanted"] = normal[:, 2] < 1.0 - 1e-12
    out["fell"] = np.asarray(terminated)
    out["names"] = np.asarray(env.unwrapped.contact_names)  # type: ignore[attr-defined]
    out["name"] = np.asarray(BUILTIN_ENVS.get(env_id, env_id))
    out["phases"] = np.asarray(list(plan.traj.meta.get("phase_times_s", {}).items()), dtype=object)
    return out


def table(run: dict[str, np.ndarray]) -> dict[str, dict[str, float]]:
    """Per phase and over the slanted-plane samples (after the first 50 ms, while the contacts
    load): the distances and errors of the module's docstring, mm and degrees."""
    t = run["t"]
    starts = [("seated", 0.05), *((str(n), float(s)) for n, s in run["phases"])]
    masks = {
        n: (t > a) & (t <= b) for (n, a), (_, b) in zip(starts, [*starts[1:], ("", np.inf)], strict=True)
    }
    masks = {n: m for n, m in masks.items() if m.any()} if len(starts) > 1 else {}
    masks["slanted"] = run["slanted"] & (t > 0.05)

    def horizontal(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> np.ndarray:
        return 1e3 * np.linalg.norm(a[mask, :2] - b[mask, :2], axis=1)

    out = {}
    for name, mask in masks.items():
        d = horizontal(run["measured"], run["multibody"], mask)
        rms = np.sqrt(np.mean(run["terms"][mask] ** 2, axis=0)) * 1e3
        out[name] = {
            "steps": int(mask.sum()),
            "rms_mm": float(np.sqrt(np.mean(d**2))),
            "median_mm": float(np.median(d)),
            "max_mm": float(d.max()),
            "max_at_s": float(t[mask][np.argmax(d)]),
            "floor_rms_mm": float(np.sqrt(np.mean(horizontal(run["floor"], run["multibody"], mask) ** 2))),
            "meas_ne_max_mm": float(
                1e3 * np.linalg.norm(run["measured"][mask] - run["played"][mask], axis=1).max()
            ),
            "ne_plan_rms_mm": float(np.sqrt(np.mean(horizontal(run["played"], run["multibody"], mask) ** 2))),
            "term_cog_rms_mm": float(rms[0]),
            "term_acc_rms_mm": float(rms[1]),
            "term_spin_rms_mm": float(rms[2]),
            "cog_error_max_mm": float(1e3 * run["cog_error"][mask].max()),
            "joint_error_rms_deg": float(np.degrees(np.sqrt(np.mean(run["joint_error"][mask] ** 2)))),
        }
    return out


def figure(run: dict[str, np.ndarray], path: Path) -> Path:
    """x and z of the four ZMPs against time, the slanted-plane samples shaded; the patches' loads."""
    fig, axes = plt.subplots(3, 1, figsize=(8.0, 7.5), sharex=True)
    t = run["t"]
    styles = {
        "desired": ("desired (plan's zmp_ref)", "k", "-"),
        "multibody": ("plan's multibody ZMP", "tab:blue", "--"),
        "measured": ("measured on the desired plane (zmp_measured)", "tab:red", "-"),
        "floor": ("floor ZMP (zmp_floor)", "tab:gray", ":"),
    }
    for ax, axis, label in zip(axes[:2], (0, 2), ("x, m", "z, m"), strict=True):
        for key, (name, colour, style) in styles.items():
            ax.plot(t, run[key][:, axis], style, color=colour, lw=1.2, label=name)
        ax.set_ylabel(label)
    loads: dict[str, np.ndarray] = {}
    for k, name in enumerate(run["names"]):
        group = str(name).split("_", 1)[-1]  # sole, palm, thigh...
        loads[group] = loads.get(group, 0.0) + run["force"][:, k]
    for group, force in loads.items():
        if force.max() > 1.0:
            axes[2].plot(t, force, lw=1.2, label=f"{group}s")
    axes[2].set_ylabel("normal force, N")
    for ax in axes:
        ax.fill_between(
            t, 0, 1, where=run["slanted"], color="tab:green", alpha=0.12, transform=ax.get_xaxis_transform()
        )
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="lower right")
    axes[2].legend(fontsize=8, loc="upper right")
    axes[0].set_title(f"{run['name']}, zero action: ZMP on its planes (shaded: on a slanted plane)")
    axes[2].set_xlabel("time, s")
    return save_figure(fig, path)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env", default="H5StandUpSeated-v0", help="the environment (default H5StandUpSeated-v0)")
    p.add_argument(
        "--control-hz", type=float, help="control rate, Hz (default the env's; 1000: every physics step)"
    )
    p.add_argument("--engine", default="pybullet", help="physics engine (pybullet, default; mujoco)")
    p.add_argument("--out", type=Path, default=Path("docs/img"), help="folder of the figure")
    p.add_argument("--json", type=Path, help="the table (default out/<motion>_zmp_planes.json)")
    args = p.parse_args()
    run = play(args.env, args.control_hz, args.engine)
    name = str(run["name"])
    rows = table(run)
    print(f"fell: {bool(run['fell'])}; horizontal distances to the plan's multibody ZMP (desired plane), mm")
    columns = (
        ("steps", "steps", "d"),
        ("rms_mm", "RMS", ".1f"),
        ("median_mm", "median", ".1f"),
        ("max_mm", "max", ".1f"),
        ("max_at_s", "at s", ".3f"),
        ("floor_rms_mm", "floor RMS", ".1f"),
        ("meas_ne_max_mm", "meas-NE max", ".2f"),
        ("ne_plan_rms_mm", "NE-plan RMS", ".1f"),
        ("term_cog_rms_mm", "dc term", ".1f"),
        ("term_acc_rms_mm", "dc'' term", ".1f"),
        ("term_spin_rms_mm", "dL' term", ".1f"),
        ("cog_error_max_mm", "dc max", ".2f"),
        ("joint_error_rms_deg", "joint deg", ".3f"),
    )
    print(f"{'phase':10s} " + " ".join(f"{label:>11s}" for _, label, _ in columns))
    for phase, row in rows.items():
        print(f"{phase:10s} " + " ".join(f"{row[key]:>11{fmt}}" for key, _, fmt in columns))
    args.out.mkdir(parents=True, exist_ok=True)
    print(figure(run, args.out / f"{name}_zmp_planes.png"))
    path = args.json or Path("out") / f"{name}_zmp_planes.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
