"""Pictures of motions and their equilibration (matplotlib, files only: the Agg backend).

- :func:`plot_zmp_torso`: desired, input and output ZMP and torso, x and y, against time (the
  paper's figs. 3/4, 8/9, 12); the panels are scaled to the curves that stay near the support
  region, a curve that leaves it (the input's ZMP) is clipped and drawn whole in a strip below;
- :func:`plot_convergence`: mean ZMP error E against iteration (fig. 13);
- :func:`plot_footprints`: top view of the soles and palms in contact, each labelled with its side
  and its time of contact, the desired and output ZMP and the COG;
- :func:`plot_key_postures`: key postures as stick figures, side and front views, one panel each,
  with the desired (and multibody) ZMP on the floor.

Colours of the soles and hands are the video's (:mod:`h5gym.palette`). World frame, m, s.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Polygon

from h5gym.dynamics.kinematics import frame_poses
from h5gym.dynamics.wbt import WholeBodyTrajectory
from h5gym.palette import BODY_RGB, HAND_RGB, part_rgb, unit_rgb

#: Margin around the readable curves of :func:`plot_zmp_torso`, m.
ZMP_PANEL_MARGIN_M = 0.05


def side_label(limb: str) -> str:
    """Short label of a contact's limb: ``left sole``, ``right hand``..."""
    side = "left" if limb.startswith("left") else "right" if limb.startswith("right") else ""
    part = "sole" if limb.endswith("leg") else "hand" if limb.endswith("arm") else limb
    return f"{side} {part}".strip()


def readable_limits(
    zmp_ref: np.ndarray,
    series: Mapping[str, tuple[np.ndarray | None, np.ndarray]],
    clipped: Sequence[str],
    axis: int,
) -> tuple[float, float]:
    """The range of a panel of :func:`plot_zmp_torso` on ``axis`` (0: x, 1: y), m: the desired ZMP,
    every torso and the ZMP of the series not in ``clipped``, plus :data:`ZMP_PANEL_MARGIN_M`."""
    readable = [zmp_ref[:, axis]]
    for label, (zmp, torso) in series.items():
        readable.append(torso[:, axis])
        if zmp is not None and label not in clipped:
            readable.append(zmp[:, axis])
    values = np.concatenate(readable)
    return float(np.nanmin(values)) - ZMP_PANEL_MARGIN_M, float(np.nanmax(values)) + ZMP_PANEL_MARGIN_M


def plot_zmp_torso(
    t: np.ndarray,
    zmp_ref: np.ndarray,
    series: Mapping[str, tuple[np.ndarray | None, np.ndarray]],
    path: str | Path,
    title: str = "",
    clipped: Sequence[str] = ("input",),
) -> Path:
    """ZMP and torso against time, one panel per horizontal axis, and a strip of the clipped curves.

    The x and y panels are scaled to the desired ZMP and to every series' torso and to the ZMP of
    the series not in ``clipped``, plus :data:`ZMP_PANEL_MARGIN_M`; the ZMP of the ``clipped``
    series (the input's, which swings metres away from the soles) is cut at the panel's edge and
    drawn whole, x and y, in the strip below, so the desired and output curves stay readable.

    Args:
        t: time, s, (T,).
        zmp_ref: desired ZMP, m, (T, 3).
        series: label -> (ZMP (T, 3) or None, torso position (T, 3)), e.g. ``{"input": ...,
            "output": ...}``.
        path: PNG file to write.
        title: figure title.
        clipped: labels of the series whose ZMP may leave the panels.
    """
    wide = [label for label, (zmp, _) in series.items() if label in clipped and zmp is not None]
    fig, axes = plt.subplots(
        3 if wide else 2,
        1,
        figsize=(10, 8 if wide else 6.5),
        sharex=True,
        gridspec_kw={"height_ratios": [3, 3, 1.6] if wide else [3, 3]},
    )
    styles = ["--", "-", ":", "-."]
    for axis, ax in enumerate(axes[:2]):
        ax.plot(t, zmp_ref[:, axis], color="k", lw=1.4, label="desired ZMP")
        for k, (label, (zmp, torso)) in enumerate(series.items()):
            style = styles[k % len(styles)]
            ax.plot(t, torso[:, axis], style, color="tab:blue", lw=1.2, label=f"{label} torso")
            if zmp is not None:
                alpha = 0.45 if label in wide else 0.9
                ax.plot(t, zmp[:, axis], style, color="tab:red", lw=1.0, alpha=alpha, label=f"{label} ZMP")
        ax.set_ylim(*readable_limits(zmp_ref, series, wide, axis))
        ax.set_ylabel(f"{'xy'[axis]} (m)")
        ax.grid(alpha=0.3)
    axes[0].legend(ncol=3, fontsize=8, loc="upper left")
    if wide:
        strip = axes[2]
        for label in wide:
            zmp = series[label][0]
            assert zmp is not None
            strip.plot(t, zmp[:, 0], color="tab:red", lw=0.8, label=f"{label} ZMP x")
            strip.plot(t, zmp[:, 1], color="tab:purple", lw=0.8, label=f"{label} ZMP y")
            reach = np.nanmax(np.abs(zmp[:, :2]))
            strip.set_title(f"{label} ZMP, whole range (clipped above): up to {reach:.2f} m", fontsize=9)
        strip.plot(t, zmp_ref[:, 0], color="k", lw=0.8)
        strip.plot(t, zmp_ref[:, 1], color="k", lw=0.8)
        strip.set_ylabel("m")
        strip.grid(alpha=0.3)
        strip.legend(ncol=2, fontsize=7, loc="upper left")
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title(title or "ZMP and torso: front (x) and side (y)", fontsize=10)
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
    ax.set_title(title or "Convergence of the equilibration", fontsize=10)
    return save_figure(fig, path)


def contact_intervals(on: np.ndarray) -> list[tuple[int, int]]:
    """The runs of True in ``on`` (T,) as (first, last + 1) sample indices."""
    edges = np.flatnonzero(np.diff(np.r_[0, np.asarray(on, dtype=int), 0]))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


@dataclass(frozen=True)
class Footprint:
    """A contact patch over one contact interval, as :func:`plot_footprints` draws it.

    Attributes:
        corners: the patch's corners at the interval's middle sample, world, m, (4, 3).
        limb: the contact's limb (``left_leg``...).
        start_s: time of the touchdown (the interval's first sample), s.
        stop_s: time of the last sample in contact, s; None if in contact to the end.
        label: ``L 2.0–3.2 s`` (``R`` right, ``LH``/``RH`` hands, a link's patch by its name; ``end``
            for the motion's end).
    """

    corners: np.ndarray
    limb: str
    start_s: float
    stop_s: float | None
    label: str


def footprints(wbt: WholeBodyTrajectory, q: np.ndarray) -> list[Footprint]:
    """The footprint of every contact interval of ``wbt`` with configurations ``q`` (T, nq)."""
    names = [n for n in wbt.contacts if wbt.contacts[n].any()]
    pos, rot = frame_poses(wbt.robot, q, [wbt.robot.contacts[n].frame for n in names])
    result = []
    for k, name in enumerate(names):
        contact = wbt.robot.contacts[name]
        side = side_label(contact.limb)
        short = side[0].upper() + ("H" if side.endswith("hand") else "") if contact.on_limb else name
        for start, stop in contact_intervals(wbt.contacts[name]):
            i = (start + stop - 1) // 2
            stop_s = None if stop >= len(wbt.t) else float(wbt.t[stop - 1])
            until = "end" if stop_s is None else f"{stop_s:.1f}"
            result.append(
                Footprint(
                    corners=contact.corners(pos[i, k], rot[i, k]),
                    limb=contact.limb,
                    start_s=float(wbt.t[start]),
                    stop_s=stop_s,
                    label=f"{short} {wbt.t[start]:.1f}–{until} s",
                )
            )
    return result


def _on_left(fp: Footprint) -> bool:
    """Whether a footprint is labelled on the left: a left limb's, or a link's patch left of y = 0."""
    return fp.limb.startswith("left") if fp.limb else bool(fp.corners[:, 1].mean() > 0.0)


def plot_footprints(
    wbt: WholeBodyTrajectory,
    q: np.ndarray,
    zmp: np.ndarray | None,
    path: str | Path,
    cog: np.ndarray | None = None,
    title: str = "",
) -> Path:
    """Top view: each contact patch where it supports the body (:func:`footprints`), coloured by
    side and labelled with its side and contact times; desired/output ZMP and COG paths."""
    fig, ax = plt.subplots(figsize=(10, 5.5))
    prints = footprints(wbt, q)
    seen: set[str] = set()
    for fp in prints:
        colour = unit_rgb(part_rgb(fp.limb))
        name = side_label(fp.limb) if fp.limb else "patch on a link (seat)"
        ax.add_patch(
            Polygon(
                fp.corners[:, :2],
                closed=True,
                alpha=0.3,
                ec=colour,
                fc=colour,
                lw=1.2,
                label=None if name in seen else name,
            )
        )
        seen.add(name)
    # Labels beyond the outer edge of each side's patches (left: above, right: below), in two
    # staggered rows, joined to their patch by a thin line: patches of one side overlap on short steps.
    row_m = 0.03
    low, high = np.inf, -np.inf
    for side in (1.0, -1.0):
        own = sorted(
            (fp for fp in prints if _on_left(fp) == (side > 0)),
            key=lambda fp: fp.corners[:, 0].mean(),
        )
        for n, fp in enumerate(own):
            centre = fp.corners[:, :2].mean(axis=0)
            edge = fp.corners[:, 1].max() if side > 0 else fp.corners[:, 1].min()
            at = (centre[0], edge + side * (0.015 + row_m * (0.5 + n % 2)))
            low, high = min(low, at[1]), max(high, at[1])
            ax.annotate(
                fp.label,
                tuple(centre),
                xytext=at,
                ha="center",
                va="center",
                fontsize=7,
                color="0.15",
                arrowprops={"arrowstyle": "-", "color": "0.6", "lw": 0.6},
            )
    ax.plot(wbt.zmp_ref[:, 0], wbt.zmp_ref[:, 1], "k-", lw=1.4, label="desired ZMP")
    if zmp is not None:
        ax.plot(zmp[:, 0], zmp[:, 1], "-", color="tab:red", lw=0.9, label="multibody ZMP")
    if cog is not None:
        ax.plot(cog[:, 0], cog[:, 1], "-", color="tab:blue", lw=0.9, label="COG")
    ax.set_aspect("equal")
    ax.autoscale_view()
    if prints:  # room for the labels
        ax.set_ylim(min(ax.dataLim.y0, low) - row_m, max(ax.dataLim.y1, high) + row_m)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(title or f"{wbt.name}: support polygons and ZMP (top view)", fontsize=10)
    return save_figure(fig, path)


def key_posture_indices(wbt: WholeBodyTrajectory, count: int) -> np.ndarray:
    """``count`` sample indices evenly spaced in time, first and last included."""
    return np.linspace(0, len(wbt.t) - 1, count).round().astype(int)


def plot_key_postures(
    wbt: WholeBodyTrajectory,
    q: np.ndarray,
    zmp: np.ndarray | None,
    path: str | Path,
    count: int = 6,
    title: str = "",
) -> Path:
    """``count`` postures evenly spaced in time, one column each: side view (x-z) above, front view
    (y-z) below, the desired ZMP (black ×) and, when given, the multibody ZMP (red dot) on the
    floor, each column titled with its time. Legs are coloured by side as the soles in the video."""
    import pinocchio as pin

    model = wbt.robot.model
    data = model.createData()
    limb_of_joint = {model.getJointId(j): limb.name for limb in wbt.robot.limbs.values() for j in limb.joints}
    idx = key_posture_indices(wbt, count)
    fig, axes = plt.subplots(2, count, figsize=(2.0 * count + 1.0, 6.2), sharey=True, squeeze=False)
    reach = 0.45  # half width of each panel around the torso, m
    for column, i in enumerate(idx):
        pin.framesForwardKinematics(model, data, q[i])
        joints = np.array([data.oMi[j].translation for j in range(model.njoints)])
        for row, (h, name) in enumerate(((0, "x"), (1, "y"))):
            ax = axes[row, column]
            for j in range(2, model.njoints):
                limb = limb_of_joint.get(j)
                colour = unit_rgb(part_rgb(limb) if limb and limb.endswith("leg") else BODY_RGB)
                ax.plot(*joints[[model.parents[j], j]][:, [h, 2]].T, "-", color=colour, lw=2.0)
            for contact in wbt.robot.contacts.values():
                placement = data.oMf[model.getFrameId(contact.frame)]
                half = 0.5 * contact.size[h]
                axis = placement.rotation[:, h]
                ends = placement.translation[None] + np.outer([-half, half], axis)
                rgb = part_rgb(contact.limb) if contact.limb.endswith("leg") else HAND_RGB
                ax.plot(ends[:, h], ends[:, 2], "-", color=unit_rgb(rgb), lw=4.0, solid_capstyle="butt")
            ax.plot(wbt.zmp_ref[i, h], wbt.zmp_ref[i, 2], "x", color="k", ms=9, mew=2)
            if zmp is not None:
                ax.plot(zmp[i, h], zmp[i, 2], "o", color="tab:red", ms=5)
            ax.axhline(0.0, color="0.6", lw=0.8)
            centre = q[i, h]
            ax.set_xlim(centre - reach, centre + reach)
            ax.set_aspect("equal")
            ax.grid(alpha=0.3)
            ax.set_xlabel(f"{name} (m)", fontsize=8)
            ax.tick_params(labelsize=7)
            if row == 0:
                ax.set_title(f"t = {wbt.t[i]:.2f} s", fontsize=9)
        axes[0, 0].set_ylabel("side view: z (m)", fontsize=8)
        axes[1, 0].set_ylabel("front view: z (m)", fontsize=8)
    handles = [
        plt.Line2D([], [], color="k", marker="x", ls="", mew=2, label="desired ZMP"),
        plt.Line2D([], [], color=unit_rgb(part_rgb("left_leg")), lw=3, label="left leg"),
        plt.Line2D([], [], color=unit_rgb(part_rgb("right_leg")), lw=3, label="right leg"),
    ]
    if zmp is not None:
        handles.insert(1, plt.Line2D([], [], color="tab:red", marker="o", ls="", label="multibody ZMP"))
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8)
    fig.suptitle(title or f"{wbt.name}: key postures", fontsize=10)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return save_figure(fig, path, layout=False)


def save_figure(fig: plt.Figure, path: str | Path, layout: bool = True) -> Path:
    """Write ``fig`` to the PNG file ``path`` (parent folders made, tight layout unless ``layout``
    is False, 110 dpi; atomically: a temporary file renamed), close it, return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if layout:
        fig.tight_layout()
    fd, tmp = tempfile.mkstemp(suffix=".png", prefix=".h5gym-", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fig.savefig(fh, dpi=110, bbox_inches="tight", format="png")
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    finally:
        plt.close(fig)
    return path
