"""The stand-up with arms' ZMP on its planes against time, as the environment measures it.

Plays ``H5StandUpArms-v0`` at zero action (no compensation, seed 0) in PyBullet and draws, against
time, the desired ZMP, the plan's multibody ZMP on the desired plane, the measured ZMP on that
plane (``info["zmp_measured"]``) and the floor ZMP (``info["zmp_floor"]``): x and z, world frame, m,
with the samples on the slanted plane of soles and palms shaded. Prints the RMS and largest
horizontal distances to the plan's multibody ZMP there, and writes them as JSON.

    python scripts/stand_up_zmp.py [--out docs/img] [--json out/stand_up_zmp_planes.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np

import h5gym  # noqa: F401  (registers the environments)
from h5gym.dynamics.zmp import multibody_zmp
from h5gym.plots import plt, save_figure


def play() -> dict[str, np.ndarray]:
    """Per control step: time (s), measured, floor and desired ZMP, and the plan's multibody ZMP on
    the desired plane at the nearest sample (world, m, (T, 3)); whether that plane is slanted."""
    env = gym.make("H5StandUpArms-v0", compensator=False)
    plan = env.unwrapped.plan  # type: ignore[attr-defined]
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    rows: dict[str, list[np.ndarray]] = {"t": [], "measured": [], "floor": [], "desired": []}
    while True:
        _, _, terminated, truncated, info = env.step(zero)
        for key, name in (("measured", "zmp_measured"), ("floor", "zmp_floor"), ("desired", "zmp_desired")):
            rows[key].append(np.asarray(info[name], dtype=float))
        rows["t"].append(np.asarray(info["time_s"]))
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
    return out


def figure(run: dict[str, np.ndarray], path: Path) -> Path:
    """x and z of the four ZMPs against time, the slanted-plane samples shaded."""
    fig, axes = plt.subplots(2, 1, figsize=(8.0, 5.5), sharex=True)
    t = run["t"]
    styles = {
        "desired": ("desired (plan's zmp_ref)", "k", "-"),
        "multibody": ("plan's multibody ZMP", "tab:blue", "--"),
        "measured": ("measured on the desired plane (zmp_measured)", "tab:red", "-"),
        "floor": ("floor ZMP (zmp_floor)", "tab:gray", ":"),
    }
    for ax, axis, label in zip(axes, (0, 2), ("x, m", "z, m"), strict=True):
        ax.fill_between(
            t, 0, 1, where=run["slanted"], color="tab:green", alpha=0.12, transform=ax.get_xaxis_transform()
        )
        for key, (name, colour, style) in styles.items():
            ax.plot(t, run[key][:, axis], style, color=colour, lw=1.2, label=name)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="lower right")
    axes[0].set_title(
        "stand_up_arms, zero action: ZMP on its planes (shaded: slanted plane of soles and palms)"
    )
    axes[1].set_xlabel("time, s")
    return save_figure(fig, path)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=Path("docs/img"), help="folder of the figure")
    p.add_argument("--json", type=Path, default=Path("out/stand_up_zmp_planes.json"), help="the table")
    args = p.parse_args()
    run = play()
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
    print(figure(run, args.out / "stand_up_arms_zmp_planes.png"))
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(table, indent=2) + "\n")


if __name__ == "__main__":
    main()
