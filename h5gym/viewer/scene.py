"""What the viewer draws, computed from a trajectory file alone (numpy and the core, no viser).

:func:`viewer_scene` turns a :class:`~h5gym.trajfile.TrajectoryFile` into a :class:`ViewerScene`:
per sample the root pose and joint angles, the desired and multibody ZMP and the support polygon
(the convex hull of the patches in contact), and once the contact patches of the whole motion
(footprints). :func:`coloured_urdf` gives the URDF with the video's colours (:mod:`h5gym.palette`)
as URDF materials. World frame, z up, m, s.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from h5gym.dynamics.kinematics import frame_poses
from h5gym.dynamics.scalar import convex_hull
from h5gym.palette import part_rgb
from h5gym.trajfile import TrajectoryFile


@dataclass(frozen=True)
class ViewerScene:
    """A trajectory, ready to be drawn.

    Attributes:
        t: time, s, (T,).
        root_position: root link position, world, m, (T, 3).
        root_wxyz: root link orientation, unit quaternion (w, x, y, z), (T, 4).
        joints: joint angles by joint name, rad, each (T,).
        zmp_desired: desired ZMP, m, (T, 3).
        zmp: multibody ZMP, m, (T, 3).
        support: per sample, the support polygon's corners (K, 3) counter-clockwise (K = 0 when
            nothing is in contact), on the ZMP's height.
        footprints: the patch of every contact interval (4, 3) corners, with its limb.
        urdf: the robot's URDF with the viewer's colours.
        name: the motion's name.
    """

    t: np.ndarray
    root_position: np.ndarray
    root_wxyz: np.ndarray
    joints: Mapping[str, np.ndarray]
    zmp_desired: np.ndarray
    zmp: np.ndarray
    support: tuple[np.ndarray, ...]
    footprints: tuple[tuple[np.ndarray, str], ...]
    urdf: str
    name: str

    def index_at(self, time_s: float) -> int:
        """The sample nearest ``time_s``, clipped to the motion."""
        return int(np.clip(np.rint((time_s - self.t[0]) / (self.t[1] - self.t[0])), 0, len(self.t) - 1))


def viewer_scene(traj: TrajectoryFile) -> ViewerScene:
    """The scene of ``traj``: the robot is rebuilt from the file, the patches placed by its forward
    kinematics at each sample."""
    robot = traj.robot()
    names = [n for n in traj.contact_names if n in robot.contacts]
    columns = [traj.contact_names.index(n) for n in names]
    pos, rot = frame_poses(robot, traj.q, [robot.contacts[n].frame for n in names])
    corners = np.array(
        [
            [robot.contacts[n].corners(pos[i, k], rot[i, k]) for k, n in enumerate(names)]
            for i in range(len(traj.t))
        ]
    )  # (T, k, 4, 3)
    support = []
    for i in range(len(traj.t)):
        on = traj.contacts[i, columns]
        points = corners[i, on].reshape(-1, 3)
        hull = convex_hull(points.tolist()) if len(points) else []
        z = float(traj.zmp_ref[i, 2])
        support.append(np.array([[x, y, z] for x, y in hull]).reshape(-1, 3))
    footprints = []
    for k, name in enumerate(names):
        on = traj.contacts[:, columns[k]].astype(int)
        edges = np.flatnonzero(np.diff(np.r_[0, on, 0]))
        for start, stop in zip(edges[::2], edges[1::2], strict=True):
            footprints.append((corners[(start + stop - 1) // 2, k], robot.contacts[name].limb))
    x, y, z, w = traj.q[:, 3:7].T
    return ViewerScene(
        t=np.asarray(traj.t, dtype=float),
        root_position=np.asarray(traj.q[:, :3], dtype=float),
        root_wxyz=np.stack([w, x, y, z], axis=1),
        joints={name: traj.q[:, 7 + j] for j, name in enumerate(traj.joint_names)},
        zmp_desired=np.asarray(traj.zmp_ref, dtype=float),
        zmp=np.asarray(traj.zmp, dtype=float),
        support=tuple(support),
        footprints=tuple(footprints),
        urdf=coloured_urdf(traj.robot_urdf, {robot.contacts[n].frame: robot.contacts[n].limb for n in names}),
        name=str(traj.meta.get("motion", "")),
    )


def coloured_urdf(urdf: str, limb_of_frame: Mapping[str, str]) -> str:
    """``urdf`` with a material on every visual: the body colour, and the sole and hand colours on
    the link that carries each contact frame's visuals (the frame's link, or the first ancestor up
    its fixed joints that has visuals).

    Args:
        urdf: URDF text.
        limb_of_frame: contact frame (URDF link) name -> limb (``left_leg``...).
    """
    root = ET.fromstring(urdf)
    links = {str(link.get("name")): link for link in root.iter("link")}
    fixed_parent = {  # child link -> parent link, for the fixed joints
        str(j.find("child").get("link")): str(j.find("parent").get("link"))  # type: ignore[union-attr]
        for j in root.iter("joint")
        if j.get("type") == "fixed"
    }
    limb_of_link: dict[str, str] = {}
    for frame, limb in limb_of_frame.items():
        link = frame
        while links[link].find("visual") is None and link in fixed_parent:
            link = fixed_parent[link]
        limb_of_link[link] = limb
    for name, element in links.items():
        r, g, b = part_rgb(limb_of_link.get(name))
        for visual in element.iter("visual"):
            for old in visual.findall("material"):
                visual.remove(old)
            material = ET.SubElement(visual, "material", name=f"h5gym_{name}")
            ET.SubElement(material, "color", rgba=f"{r / 255:.3f} {g / 255:.3f} {b / 255:.3f} 1")
    return ET.tostring(root, encoding="unicode")
