"""Pictures of motions and their equilibration (matplotlib, files only: the Agg backend).

- :func:`plot_zmp_torso`: desired, input and output ZMP and torso, x and y, against time (the
  paper's figs. 3/4, 8/9, 12);
- :func:`plot_convergence`: mean ZMP error E against iteration (fig. 13);
- :func:`plot_footprints`: top view of the soles and palms in contact, the desired and output ZMP
  and the COG (the ZMP path over the support polygons);
- :func:`plot_key_postures`: stick figures of key postures, side view, over the ZMP path.

World frame, m, s.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Polygon

from h5gym.dynamics.kinematics import frame_poses
from h5gym.dynamics.wbt import WholeBodyTrajectory


def plot_zmp_torso(
    t: np.ndarray,
    zmp_ref: np.ndarray,
    series: Mapping[str, tuple[np.ndarray, np.ndarray]],
    path: str | Path,
    title: str = "",
) -> Path:
    """ZMP and torso against time, one panel per horizontal axis.

    Args:
        t: time, s, (T,).
        zmp_ref: desired ZMP, m, (T, 3).
        series: label -> (ZMP (T, 3), torso position (T, 3)), e.g. ``{"input": ..., "output": ...}``.
        path: PNG file to write.
        title: figure title.
    """
    fig, axes = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    styles = ["--", "-", ":", "-."]
    for axis, ax in enumerate(axes):
        ax.plot(t, zmp_ref[:, axis], color="k", lw=1.2, label="desired ZMP")
        for k, (label, (zmp, torso)) in enumerate(series.items()):
            style = styles[k % len(styles)]
            ax.plot(t, zmp[:, axis], style, color="tab:red", lw=1.0, alpha=0.8, label=f"{label} ZMP")
            ax.plot(t, torso[:, axis], style, color="tab:blue", lw=1.2, label=f"{label} torso")
        ax.set_ylabel(f"{'xy'[axis]} (m)")
        ax.grid(alpha=0.3)
    axes[0].legend(ncol=3, fontsize=8, loc="upper left")
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title(title or "ZMP and torso: front (x) and side (y)")
    return save_figure(fig, path)


def plot_convergence(
    histories: Mapping[str, Sequence[float]],
    path: str | Path,
    tolerances_mm: Sequence[float] = (5.0, 1.0),
    title: str = "",
) -> Path:
    """Mean ZMP error E (mm, log scale) against iteration, one curve per label (e.g. per gain K)."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for label, hist in histories.items():
        ax.semilogy(np.arange(len(hist)), hist, "o-", ms=3, label=label)
    for tol in tolerances_mm:
        ax.axhline(tol, color="gray", ls=":", lw=1)
        ax.text(0, tol * 1.08, f"{tol:g} mm", color="gray", fontsize=8)
    ax.set_xlabel("iteration j")
    ax.set_ylabel("mean ZMP error E_j (mm)")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    ax.set_title(title or "Convergence of the equilibration")
    return save_figure(fig, path)


def plot_footprints(
    wbt: WholeBodyTrajectory,
    q: np.ndarray,
    zmp: np.ndarray | None,
    path: str | Path,
    cog: np.ndarray | None = None,
    title: str = "",
) -> Path:
    """Top view: contact patches where they support the body, desired/output ZMP and COG paths."""
    fig, ax = plt.subplots(figsize=(9, 5))
    names = [n for n in wbt.contacts if wbt.contacts[n].any()]
    pos, rot = frame_poses(wbt.robot, q, names)
    for k, name in enumerate(names):
        on = wbt.contacts[name]
        # one patch per contact interval, drawn at the interval's middle sample
        edges = np.flatnonzero(np.diff(np.r_[0, on.astype(int), 0]))
        for start, stop in zip(edges[::2], edges[1::2], strict=True):
            i = (start + stop - 1) // 2
            corners = wbt.robot.contacts[name].corners(pos[i, k], rot[i, k])
            ax.add_patch(
                Polygon(
                    corners[:, :2], closed=True, fill=True, alpha=0.15, ec="tab:green", fc="tab:green", lw=1.0
                )
            )
    ax.plot(wbt.zmp_ref[:, 0], wbt.zmp_ref[:, 1], "k-", lw=1.2, label="desired ZMP")
    if zmp is not None:
        ax.plot(zmp[:, 0], zmp[:, 1], "-", color="tab:red", lw=0.9, label="multibody ZMP")
    if cog is not None:
        ax.plot(cog[:, 0], cog[:, 1], "-", color="tab:blue", lw=0.9, label="COG")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    ax.set_title(title or f"{wbt.name}: support polygons and ZMP (top view)")
    return save_figure(fig, path)


def plot_key_postures(
    wbt: WholeBodyTrajectory,
    q: np.ndarray,
    zmp: np.ndarray,
    path: str | Path,
    count: int = 7,
    title: str = "",
) -> Path:
    """Side view (x-z) of ``count`` postures evenly spaced in time, with desired and multibody ZMP."""
    import pinocchio as pin

    model = wbt.robot.model
    data = model.createData()
    fig, ax = plt.subplots(figsize=(10, 4.5))
    idx = np.linspace(0, len(q) - 1, count).round().astype(int)
    colors = plt.cm.viridis(np.linspace(0.0, 0.9, count))
    for i, color in zip(idx, colors, strict=True):
        pin.framesForwardKinematics(model, data, q[i])
        joints = np.array([data.oMi[j].translation for j in range(model.njoints)])
        for j in range(2, model.njoints):
            parent = model.parents[j]
            ax.plot(*joints[[parent, j]][:, [0, 2]].T, "-", color=color, lw=1.5)
        for contact in wbt.robot.contacts.values():
            placement = data.oMf[model.getFrameId(contact.frame)]
            ax.plot(*placement.translation[[0, 2]], "s", color=color, ms=3)
    for k, (i, color) in enumerate(zip(idx, colors, strict=True)):
        ax.annotate(
            f"{wbt.t[i]:.1f} s",
            (q[i, 0], -0.06 - 0.05 * (k % 2)),
            color=color,
            fontsize=8,
            ha="center",
            annotation_clip=False,
        )
    ax.plot(wbt.zmp_ref[:, 0], wbt.zmp_ref[:, 2], "k-", lw=1.2, label="desired ZMP")
    ax.plot(zmp[:, 0], zmp[:, 2], "-", color="tab:red", lw=0.8, label="multibody ZMP")
    ax.set_aspect("equal")
    ax.set_ylim(-0.15, None)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title(title or f"{wbt.name}: key postures (side view)")
    return save_figure(fig, path)


def save_figure(fig: plt.Figure, path: str | Path) -> Path:
    """Write ``fig`` to ``path`` (parent folders made, tight layout, 110 dpi), close it, return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
