"""The enhanced ZMP constraint of section 3.4: support polygons, candidate planes, equilibrium.

A posture is *equilibrated* when, for at least one plane spanned by a subset of the supporting
contacts, the plane ZMP ``p = p0 + (n × M_p0) / (n · f)`` of the gravito-inertial wrench lies inside
the convex hull of that subset's contact points on the plane, with ``n · f > 0`` (the contacts push).
For two feet on the floor the plane is the floor and the hull of both soles is the paper's
"virtual sole".

Contacts are rectangular patches (:class:`~h5gym.dynamics.robot.Contact`), each given here by its
four world corners. The planes a subset of contacts spans (:func:`candidate_planes`):

* **Coplanar subset** — the best-fit plane (SVD) through all the subset's corners, when every corner
  lies within ``tol_m`` of it: the floor under two feet, a slope, the seat under two palms. The
  support polygon is the hull of the corners themselves.
* **Non-coplanar subset** (soles on the floor and palms on a seat, feet on two stair steps) — a sole
  and a palm are not coplanar as patches, so the slanted plane is defined by the patch *centres*
  (the contact frame origins): with three or more non-collinear centres the best-fit plane through
  them (exact for three); with two centres (or collinear ones) the plane through their line that is
  closest to horizontal. Each patch contributes its four corners projected on that plane *along the
  line of action of the contact force*: along the gravito-inertial force f in
  :func:`equilibrium_check`, along gravity for the static polygon stored in :class:`SupportPlane`.
  Sliding a force along its line of action does not change its moment, so a ZMP inside that
  projected hull is carried by forces ``λ_k f`` (λ_k ≥ 0) at the real corners, which balance the
  wrench up to the couple ``(n · M_p) n`` about the plane normal. This keeps the test sufficient
  for equilibrium; it is not necessary (friction at contacts of different heights can do more).

Planes whose normal is horizontal (``n_z ≤ 1e-6``) are skipped: they cannot carry the weight.
Normals are oriented against gravity (``n_z > 0``). The couple about the normal and friction are not
checked, as in the paper.

Frames and units: world frame, z up, gravity (0, 0, -9.81) m/s²; m, N, N·m. 2-D polygon coordinates
are in the plane basis (u, v) of :class:`SupportPolygon`; for the floor u = x, v = y.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from h5gym.dynamics.kinematics import frame_poses
from h5gym.dynamics.robot import Robot
from h5gym.dynamics.zmp import plane_zmp

#: Default distance below which corners count as lying on a plane, m.
COPLANAR_TOL_M = 1e-3
#: Smallest normal z component of a candidate plane (planes closer to vertical are skipped).
MIN_NORMAL_Z = 1e-6
_UP = np.array([0.0, 0.0, 1.0])
_DEGENERATE_M = 1e-9
#: Value of a trajectory's meta ``zmp_plane`` asking that its ZMP be measured on the desired ZMP's
#: plane (``support_normal`` through ``zmp_ref``) where that plane is slanted, not on the floor: the
#: enhanced ZMP of the contact forces (the environments' ``zmp_measured``).
ZMP_ON_SUPPORT_PLANE = "support"


@dataclass(frozen=True)
class SupportPolygon:
    """A convex support polygon on a plane, in the plane basis and in the world.

    Attributes:
        origin: point p0 of the plane, world, m, (3,).
        normal: unit normal n of the plane, world, (3,).
        basis: rows u, v: orthonormal in-plane axes with u × v = n, world, (2, 3).
        vertices_2d: hull vertices in counter-clockwise order, plane coordinates about ``origin``, m,
            (K, 2). K = 1 (a point) or 2 (a segment) for degenerate point sets.
        vertices: the same vertices in the world, on the plane, m, (K, 3).
        edge_normals: outward unit normals of the edges ``vertices_2d[k] -> vertices_2d[k+1]``,
            plane coordinates, (K, 2); empty (0, 2) when K < 3.
        edge_offsets: ``edge_normals[k] · vertices_2d[k]``, m, (K,); a point x is inside when
            ``edge_normals @ x <= edge_offsets``.
    """

    origin: np.ndarray
    normal: np.ndarray
    basis: np.ndarray
    vertices_2d: np.ndarray
    vertices: np.ndarray
    edge_normals: np.ndarray
    edge_offsets: np.ndarray

    def to_plane(self, points: np.ndarray) -> np.ndarray:
        """Plane coordinates (..., 2), m, of world points (..., 3) projected along the normal."""
        return np.asarray(points - self.origin) @ self.basis.T

    @property
    def area(self) -> float:
        """Area of the polygon, m²."""
        if len(self.vertices_2d) < 3:
            return 0.0
        x, y = self.vertices_2d.T
        return float(0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


@dataclass(frozen=True)
class SupportPlane:
    """A plane spanned by a subset of the supporting contacts.

    Attributes:
        contacts: names of the contacts in the subset.
        origin: point p0 of the plane (centroid of the points that define it), world, m, (3,).
        normal: unit normal n, oriented against gravity (n_z > 0), world, (3,).
        corners: the subset's patch corners, world, unprojected, m, (4 k, 3).
        coplanar: every corner lies within the tolerance of the plane.
    """

    contacts: tuple[str, ...]
    origin: np.ndarray
    normal: np.ndarray
    corners: np.ndarray
    coplanar: bool

    @cached_property
    def polygon(self) -> SupportPolygon:
        """Support polygon of the corners projected on the plane along gravity (the static one).

        For a coplanar subset: the hull of the corners themselves.
        """
        return support_polygon(self.corners, self.origin, self.normal, None if self.coplanar else _UP)

    def polygon_along(self, direction: np.ndarray) -> SupportPolygon:
        """Support polygon of the corners projected on the plane along ``direction`` (3,).

        For a coplanar subset this is :attr:`polygon` (projection is immaterial).
        """
        if self.coplanar:
            return self.polygon
        return support_polygon(self.corners, self.origin, self.normal, direction)


@dataclass(frozen=True)
class EquilibriumResult:
    """Outcome of :func:`equilibrium_check`.

    Attributes:
        equilibrated: the plane ZMP is inside the support polygon on at least one candidate plane.
        plane: the candidate plane with the largest margin (None if no plane has n · f > 0).
        zmp: plane ZMP on ``plane``, world, m, (3,) (None with ``plane``).
        margin: signed distance of ``zmp`` inside the polygon of ``plane``, m (positive inside;
            -inf when no plane has n · f > 0).
        planes: every candidate plane examined.
        margins: margin on each of ``planes``, m (-inf where n · f ≤ 0).
    """

    equilibrated: bool
    plane: SupportPlane | None
    zmp: np.ndarray | None
    margin: float
    planes: tuple[SupportPlane, ...]
    margins: tuple[float, ...]


def contact_corners(
    robot: Robot,
    q_or_poses: np.ndarray | Mapping[str, tuple[np.ndarray, np.ndarray]],
    contacts: Iterable[str] | Mapping[str, bool],
) -> dict[str, np.ndarray]:
    """World corners of the active contact patches.

    Args:
        robot: the robot.
        q_or_poses: generalized positions (nq,) or (T, nq), or the contact frame poses by name
            (position (..., 3), m; rotation (..., 3, 3)), world frame.
        contacts: names of the active contacts, or a mapping name -> active flag.

    Returns:
        Corners by contact name, world, m: (4, 3) for one posture, (T, 4, 3) for T postures or
        (..., 4, 3) for poses of shape (..., 3).
    """
    if isinstance(contacts, Mapping):
        names = [name for name, active in contacts.items() if active]
    else:
        names = list(contacts)
    if isinstance(q_or_poses, Mapping):
        poses = {name: (np.asarray(q_or_poses[name][0]), np.asarray(q_or_poses[name][1])) for name in names}
    else:
        q = np.asarray(q_or_poses, dtype=float)
        pos, rot = frame_poses(robot, np.atleast_2d(q), [robot.contacts[n].frame for n in names])
        if q.ndim == 1:
            pos, rot = pos[0], rot[0]
        poses = {name: (pos[..., k, :], rot[..., k, :, :]) for k, name in enumerate(names)}
    return {name: robot.contacts[name].corners(*poses[name]) for name in names}


def _plane_basis(normal: np.ndarray) -> np.ndarray:
    """Rows u, v of an in-plane basis with u × v = n; u is world x projected on the plane if possible."""
    ref = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = ref - (ref @ normal) * normal
    u /= np.linalg.norm(u)
    return np.stack([u, np.cross(normal, u)])


def support_polygon(
    points: np.ndarray, point: np.ndarray, normal: np.ndarray, direction: np.ndarray | None = None
) -> SupportPolygon:
    """Convex hull of ``points`` projected on the plane through ``point`` with normal ``normal``.

    Args:
        points: contact points, world, m, (N, 3).
        point: a point p0 of the plane, world, m, (3,).
        normal: normal n of the plane (normalised here), world, (3,).
        direction: projection direction, world, (3,); None projects along the normal. Must not be
            parallel to the plane.

    Returns:
        The polygon; collinear or coincident points give a segment (K = 2) or a point (K = 1).
    """
    p0 = np.asarray(point, dtype=float)
    n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    d = n if direction is None else np.asarray(direction, dtype=float)
    dn = float(d @ n)
    if abs(dn) < 1e-12 * np.linalg.norm(d):
        raise ValueError("projection direction is parallel to the plane")
    projected = pts - np.outer((pts - p0) @ n / dn, d)
    basis = _plane_basis(n)
    xy = (projected - p0) @ basis.T
    verts = _hull_2d(xy)
    edge_normals = np.zeros((0, 2))
    edge_offsets = np.zeros(0)
    if len(verts) >= 3:
        edges = np.roll(verts, -1, axis=0) - verts
        edge_normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
        edge_normals /= np.linalg.norm(edge_normals, axis=1, keepdims=True)
        edge_offsets = np.einsum("ki,ki->k", edge_normals, verts)
    return SupportPolygon(
        origin=p0,
        normal=n,
        basis=basis,
        vertices_2d=verts,
        vertices=p0 + verts @ basis,
        edge_normals=edge_normals,
        edge_offsets=edge_offsets,
    )


def _hull_2d(xy: np.ndarray) -> np.ndarray:
    """Counter-clockwise hull vertices (K, 2) of 2-D points; a segment or point when degenerate."""
    centre = xy.mean(axis=0)
    _, s, vt = np.linalg.svd(xy - centre, full_matrices=False)
    if len(xy) >= 3 and s[-1] > _DEGENERATE_M:
        try:
            return xy[ConvexHull(xy).vertices]
        except QhullError:
            pass
    if s[0] <= _DEGENERATE_M:
        return centre[None, :]
    along = (xy - centre) @ vt[0]
    return xy[[int(np.argmin(along)), int(np.argmax(along))]]


def _segment_distance(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances (..., K) from points x (..., 2) to segments a[k] -> b[k] (..., K, 2)."""
    ab = b - a
    ax = x[..., None, :] - a
    den = np.einsum("...ki,...ki->...k", ab, ab)
    s = np.clip(np.einsum("...ki,...ki->...k", ax, ab) / np.where(den > 0.0, den, 1.0), 0.0, 1.0)
    return np.linalg.norm(ax - s[..., None] * ab, axis=-1)


def polygon_margin(polygon: SupportPolygon, p: np.ndarray) -> np.ndarray:
    """Signed distance of points inside ``polygon``, m: positive inside, negative outside.

    Inside, the distance to the nearest edge; outside, minus the distance to the polygon. Points
    are projected on the polygon's plane along its normal first.

    Args:
        polygon: the support polygon.
        p: points, world, m, (3,) or (N, 3).

    Returns:
        Margin, m: a 0-d array for one point, (N,) for N points.
    """
    x = polygon.to_plane(np.asarray(p, dtype=float))
    v = polygon.vertices_2d
    outside = -_segment_distance(x, v, np.roll(v, -1, axis=0)).min(axis=-1)
    if len(v) < 3:
        return outside
    inside = (polygon.edge_offsets - x @ polygon.edge_normals.T).min(axis=-1)
    return np.where(inside >= 0.0, inside, outside)


def _fit_plane(points: np.ndarray, span_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Plane (centroid, unit normal with n_z ≥ 0) through points (N, 3).

    The best-fit (SVD) plane when the points spread more than ``span_m`` in two directions; for
    collinear points the plane through their line closest to horizontal; for one point, horizontal.
    """
    origin = points.mean(axis=0)
    _, s, vt = np.linalg.svd(points - origin)
    if len(points) >= 3 and s[1] > span_m:
        n = vt[-1]
    elif s[0] > span_m:
        n = _UP - (_UP @ vt[0]) * vt[0]
    else:
        n = _UP
    n = n / np.linalg.norm(n)
    return origin, (n if n[2] >= 0.0 else -n)


def candidate_planes(
    corners_by_contact: Mapping[str, np.ndarray], tol_m: float = COPLANAR_TOL_M
) -> list[SupportPlane]:
    """Every plane spanned by a non-empty subset of the contacts (see the module docstring).

    Args:
        corners_by_contact: world corners (4, 3), m, of each supporting contact patch (at most a
            handful: the subsets are enumerated, 2^k - 1 of them).
        tol_m: distance within which corners count as lying on a common plane, m.

    Returns:
        The planes, subsets in order of size then of the mapping's order; planes whose normal is
        horizontal are left out.
    """
    names = list(corners_by_contact)
    corners = {n: np.asarray(corners_by_contact[n], dtype=float).reshape(-1, 3) for n in names}
    planes = []
    for size in range(1, len(names) + 1):
        for subset in itertools.combinations(names, size):
            pts = np.concatenate([corners[n] for n in subset])
            origin, normal = _fit_plane(pts, _DEGENERATE_M)
            coplanar = bool(np.abs((pts - origin) @ normal).max() <= tol_m)
            if not coplanar:
                centres = np.stack([corners[n].mean(axis=0) for n in subset])
                origin, normal = _fit_plane(centres, tol_m)
            if normal[2] <= MIN_NORMAL_Z:
                continue
            planes.append(SupportPlane(subset, origin, normal, pts, coplanar))
    return planes


def equilibrium_check(
    force: np.ndarray,
    moment_about_origin: np.ndarray,
    corners_by_contact: Mapping[str, np.ndarray],
    tol_m: float = COPLANAR_TOL_M,
    min_margin_m: float = 0.0,
) -> EquilibriumResult:
    """Whether a gravito-inertial wrench is equilibrated by the contacts (paper, section 3.4).

    Args:
        force: total contact force the motion needs, f = m (c̈ - g), world, N, (3,).
        moment_about_origin: total contact moment about the world origin, N·m, (3,).
        corners_by_contact: world corners (4, 3), m, of each supporting contact patch.
        tol_m: coplanarity tolerance of :func:`candidate_planes`, m.
        min_margin_m: margin the plane ZMP must exceed to count as inside, m.

    Returns:
        The result; ``equilibrated`` when some plane has n · f > 0 and a margin > ``min_margin_m``.
    """
    f = np.asarray(force, dtype=float)
    m_o = np.asarray(moment_about_origin, dtype=float)
    planes = tuple(candidate_planes(corners_by_contact, tol_m))
    margins: list[float] = []
    zmps: list[np.ndarray | None] = []
    for plane in planes:
        if f @ plane.normal <= 0.0:
            margins.append(-np.inf)
            zmps.append(None)
            continue
        moment = m_o - np.cross(plane.origin, f)  # about p0
        zmp = plane_zmp(f[None], moment[None], plane.origin, plane.normal)[0]
        margins.append(float(polygon_margin(plane.polygon_along(f), zmp)))
        zmps.append(zmp)
    if not planes or max(margins) == -np.inf:
        return EquilibriumResult(False, None, None, -np.inf, planes, tuple(margins))
    best = int(np.argmax(margins))
    return EquilibriumResult(
        equilibrated=margins[best] > min_margin_m,
        plane=planes[best],
        zmp=zmps[best],
        margin=margins[best],
        planes=planes,
        margins=tuple(margins),
    )


def zmp_margin_on_floor(zmp: np.ndarray, corners: np.ndarray, active: np.ndarray | None = None) -> np.ndarray:
    """Signed distance (T,) of the ZMP inside the virtual sole on a flat floor, sample by sample, m.

    The virtual sole at sample t is the convex hull of the x, y of the corners of the contacts active
    then (two feet: the hull of both soles). Vectorised over samples, no hull is built: a pair of
    points is a counter-clockwise hull edge when no point lies to its right, and the margin is the
    smallest distance to those edge lines inside, minus the distance to the nearest edge outside.

    Args:
        zmp: ZMP per sample, world, m, (T, 2) or (T, 3) (z is ignored).
        corners: patch corners per sample, world, m, (T, k, 4, 3) or (T, P, 2|3) points.
        active: which contacts (T, k) or points (T, P) support the body; None: all.

    Returns:
        Margin, m, (T,): positive inside, negative outside, -inf with no active contact, 0 or less
        for degenerate (collinear) supports.
    """
    zmp = np.asarray(zmp, dtype=float)
    T = len(zmp)
    pts = np.asarray(corners, dtype=float)
    if pts.ndim == 4:
        mask = np.ones(pts.shape[:2], bool) if active is None else np.asarray(active, bool)
        mask = np.repeat(mask, pts.shape[2], axis=1)
        pts = pts.reshape(T, -1, pts.shape[-1])
    else:
        mask = np.ones(pts.shape[:2], bool) if active is None else np.asarray(active, bool)
    pts = pts[..., :2]
    n_points = pts.shape[1]
    out = np.empty(T)
    block = max(1, 1_000_000 // max(1, n_points**3))
    for start in range(0, T, block):
        s = slice(start, start + block)
        out[s] = _hull_margin(zmp[s, :2], pts[s], mask[s])
    return out


def _hull_margin(x: np.ndarray, pts: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Signed distance (B,) of x (B, 2) inside the hull of the masked points (B, P, 2)."""
    a = pts[:, :, None, :]
    e = pts[:, None, :, :] - a  # edge i -> j, (B, P, P, 2)
    length = np.linalg.norm(e, axis=-1)
    rel = pts[:, None, None, :, :] - a[:, :, :, None, :]  # point k relative to i, (B, P, P, P, 2)
    cross = e[..., None, 0] * rel[..., 1] - e[..., None, 1] * rel[..., 0]
    right = (cross < -_DEGENERATE_M * length[..., None]) & mask[:, None, None, :]
    edge = mask[:, :, None] & mask[:, None, :] & (length > _DEGENERATE_M) & ~right.any(axis=-1)
    xr = x[:, None, None, :] - a
    line = (e[..., 0] * xr[..., 1] - e[..., 1] * xr[..., 0]) / np.where(edge, length, 1.0)
    inside = np.where(edge, line, np.inf).min(axis=(1, 2))
    den = np.where(edge, length**2, 1.0)
    s = np.clip(np.einsum("bijk,bijk->bij", xr, e) / den, 0.0, 1.0)
    seg = np.where(edge, np.linalg.norm(xr - s[..., None] * e, axis=-1), np.inf).min(axis=(1, 2))
    point = np.where(mask, np.linalg.norm(pts - x[:, None, :], axis=-1), np.inf).min(axis=1)
    return np.where((inside > 0.0) & np.isfinite(inside), inside, -np.minimum(seg, point))


def __getattr__(name: str) -> Any:
    """``floor_margin``, the float twin of :func:`zmp_margin_on_floor`, under its old home."""
    if name == "floor_margin":
        from h5gym.dynamics import scalar

        return scalar.floor_margin
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
