"""A stand-up's ZMP on its planes against time, as the environment measures it.

Plays a stand-up's environment (default ``H5StandUpSeated-v0``, from sitting; ``H5StandUpArms-v0``
starts with the pelvis off the seat) at zero action (no compensation, seed 0) in PyBullet and draws,
against time, the desired ZMP, the plan's multibody ZMP on the desired plane, the measured ZMP on
that plane (``info["zmp_measured"]``) and the floor ZMP (``info["zmp_floor"]``): x and z, world
frame, m, with the samples on slanted planes (seat patches and soles, palms and soles) shaded, and
the normal forces on the patches. Prints the RMS and largest horizontal distances to the plan's
multibody ZMP there, and writes them as JSON.

    python scripts/stand_up_zmp.py [--env H5StandUpSeated-v0] [--out docs/img] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np

import h5gym  # noqa: F401  (registers the environments)
from h5gym.dynamics.zmp import multibody_zmp
from h5gym.envs import BUILTIN_ENVS
from h5gym.plots import plt, save_figure


def play(env_id: str) -> dict[str, np.ndarray]:
    """Per control step of ``env_id``: time (s), measured, floor and desired ZMP, and the plan's
    multibody ZMP on the desired plane at the nearest sample (world, m, (T, 3)); whether that plane
    is slanted; the patches' normal forces (N, (T, k)) and names."""
    env = gym.make(env_id, compensator=False)
    plan = env.unwrapped.plan  # type: ignore[attr-defined]
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    rows: dict[str, list[np.ndarray]] = {"t": [], "measured": [], "floor": [], "desired": [], "force": []}
    while True:
        _, _, terminated, truncated, info = env.step(zero)
        for key, name in (("measured", "zmp_measured"), ("floor", "zmp_floor"), ("desired", "zmp_desired")):
            rows[key].append(np.asarray(info[name], dtype=float))
        rows["t"].append(np.asarray(info["time_s"]))
        rows["force"].append(np.asarray(info["normal_force"], dtype=float))
        if terminated or truncated:
            break
    env.close()
    out = {key: np.array(value) for key, value in rows.items()}
    q = np.concatenate([plan.traj.q[:, :7], plan.joints], axis=1)
    reference, _ = multibody_zmp(plan.robot, q, plan.traj.dt, plan.traj.zmp_ref, plan.traj.support_normal)
    i = np.minimum(np.round(out["t"] / plan.traj.dt).astype(int), len(plan.t) - 1)
    out["multibody"] = reference[i]
    out["slanted"] = plan.traj.support_normal[i, 2] < 1.0 - 1e-12
    out["fell"] = np.asarray(terminated)
    out["names"] = np.asarray(env.unwrapped.contact_names)  # type: ignore[attr-defined]
    out["name"] = np.asarray(BUILTIN_ENVS.get(env_id, env_id))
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
    loads = {}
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
    p.add_argument("--out", type=Path, default=Path("docs/img"), help="folder of the figure")
    p.add_argument("--json", type=Path, help="the table (default out/<motion>_zmp_planes.json)")
    args = p.parse_args()
    run = play(args.env)
    name = str(run["name"])
    s = run["slanted"].copy()
    s[:5] = False  # the contacts are still being loaded
    table = {}
    for key in ("measured", "floor"):
        d = np.linalg.norm(run[key][s, :2] - run["multibody"][s, :2], axis=1)
        table[key] = {"rms_mm": 1e3 * float(np.sqrt(np.mean(d**2))), "max_mm": 1e3 * float(d.max())}
    print(f"fell: {bool(run['fell'])}; {int(s.sum())} control steps on the slanted plane")
    print(f"{'ZMP':10s} {'RMS mm':>8s} {'max mm':>8s}   (horizontal distance to the plan's multibody ZMP)")
    for key, row in table.items():
        print(f"{key:10s} {row['rms_mm']:8.1f} {row['max_mm']:8.1f}")
    args.out.mkdir(parents=True, exist_ok=True)
    print(figure(run, args.out / f"{name}_zmp_planes.png"))
    path = args.json or Path("out") / f"{name}_zmp_planes.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(table, indent=2) + "\n")


if __name__ == "__main__":
    main()
