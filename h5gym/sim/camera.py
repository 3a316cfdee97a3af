"""The video camera and what is drawn on its frames, engine-independent (numpy and Pillow only).

A :class:`Camera` is an OpenGL pinhole camera given as PyBullet's ``getDebugVisualizerCamera``
gives one (target, distance, yaw, pitch): :meth:`Camera.view_matrix` and
:meth:`Camera.projection_matrix` are the matrices a renderer draws with, and :meth:`Camera.project`
maps world points to the pixels they land on through the same matrices, so that what is drawn
afterwards (:func:`draw_overlay`: the desired and measured ZMP, the support polygon, the motion
time) sits where the renderer put the floor. A simulator world renders the image, a mask of the
pixels that show the floor, and calls :func:`draw_overlay`; the robot then hides what it stands on.

World frame, z up, m; pixels: (column, row) from the top-left corner.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from h5gym.palette import (
    CAPTURE_POINT_RGB,
    FLOOR_DARK_RGB,
    FLOOR_LIGHT_RGB,
    LEFT_SOLE_RGB,
    RIGHT_SOLE_RGB,
    SUPPORT_RGB,
    ZMP_DESIRED_RGB,
    ZMP_MEASURED_RGB,
)


def checker_texture(pixels_per_tile: int = 8) -> np.ndarray:
    """A 2 × 2-tile checker image (2p, 2p, 3) uint8, to be repeated across the floor."""
    p = int(pixels_per_tile)
    parity = (np.arange(2 * p)[:, None] // p + np.arange(2 * p)[None, :] // p) % 2
    image = np.where(parity[..., None] == 0, FLOOR_LIGHT_RGB, FLOOR_DARK_RGB)
    return image.astype(np.uint8)


@dataclass(frozen=True)
class Camera:
    """A pinhole camera looking at ``target_m`` from ``distance_m`` away.

    Attributes:
        width, height: image size, pixels.
        target_m: the point looked at, world, m (3,).
        distance_m: distance from the eye to the target, m.
        yaw_deg: rotation about world z, degrees (0: looking along +y, 90: along -x).
        pitch_deg: elevation, degrees (negative: from above).
        fov_deg: vertical field of view, degrees.
        near_m, far_m: clipping distances, m.
    """

    width: int = 640
    height: int = 480
    target_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    distance_m: float = 2.2
    yaw_deg: float = 50.0
    pitch_deg: float = -15.0
    fov_deg: float = 50.0
    near_m: float = 0.05
    far_m: float = 50.0

    @property
    def eye_m(self) -> np.ndarray:
        """Position of the eye, world, m (3,): PyBullet's ``computeViewMatrixFromYawPitchRoll``
        with z up, ``target + d (cos p sin y, -cos p cos y, -sin p)``."""
        y, p = math.radians(self.yaw_deg), math.radians(self.pitch_deg)
        d = self.distance_m
        offset = d * np.array([math.cos(p) * math.sin(y), -math.cos(p) * math.cos(y), -math.sin(p)])
        return np.asarray(self.target_m, dtype=float) + offset

    def view_matrix(self) -> np.ndarray:
        """World → camera transform (4, 4) (OpenGL look-at: the camera looks along its -z)."""
        y, p = math.radians(self.yaw_deg), math.radians(self.pitch_deg)
        up = np.array([math.sin(p) * math.sin(y), -math.sin(p) * math.cos(y), math.cos(p)])
        eye = self.eye_m
        forward = np.asarray(self.target_m, dtype=float) - eye
        forward /= np.linalg.norm(forward)
        side = np.cross(forward, up)
        side /= np.linalg.norm(side)
        up = np.cross(side, forward)
        view = np.eye(4)
        view[0, :3], view[1, :3], view[2, :3] = side, up, -forward
        view[:3, 3] = -view[:3, :3] @ eye
        return view

    def projection_matrix(self) -> np.ndarray:
        """Camera → clip coordinates (4, 4): OpenGL perspective, PyBullet's
        ``computeProjectionMatrixFOV(fov_deg, width / height, near_m, far_m)``."""
        f = 1.0 / math.tan(math.radians(self.fov_deg) / 2.0)
        n, far = self.near_m, self.far_m
        proj = np.zeros((4, 4))
        proj[0, 0] = f * self.height / self.width
        proj[1, 1] = f
        proj[2, 2] = (far + n) / (n - far)
        proj[2, 3] = 2.0 * far * n / (n - far)
        proj[3, 2] = -1.0
        return proj

    def project(self, points_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (N, 2) (column, row; float) of world points (N, 3), and which lie in front of the
        eye (N,) bool (the others' pixels are meaningless)."""
        pts = np.atleast_2d(np.asarray(points_m, dtype=float))
        homogeneous = np.c_[pts, np.ones(len(pts))]
        clip = homogeneous @ (self.projection_matrix() @ self.view_matrix()).T
        w = clip[:, 3]
        front = w > self.near_m
        ndc = clip[:, :2] / np.where(front, w, 1.0)[:, None]
        pixels = np.c_[(ndc[:, 0] + 1.0) * 0.5 * self.width, (1.0 - ndc[:, 1]) * 0.5 * self.height]
        return pixels, front


@dataclass(frozen=True)
class Overlay:
    """What is drawn on a frame: world points on the floor, m, and the motion time, s.

    Attributes:
        time_s: motion time written in the top-left corner (None: nothing written).
        zmp_desired: desired ZMP (3,), drawn as a black ring (None or NaN: not drawn).
        zmp_measured: measured ZMP (3,), drawn as a red disc (None or NaN: airborne).
        support_polygon: corners (K, 3) of the support polygon, in order, drawn as a green outline.
        capture_point: the measured capture point (DCM) (3,), drawn as a cyan cross (None: not
            drawn).
        footholds: the coming footholds, each its sole's corners (4, 3) in order and the sole's
            colour, drawn as outlines of that colour.
        label: a line written under the time (e.g. the motion's name).
        legend: write the legend of the marks and the sole colours (bottom left).
    """

    time_s: float | None = None
    zmp_desired: np.ndarray | None = None
    zmp_measured: np.ndarray | None = None
    support_polygon: np.ndarray | None = None
    capture_point: np.ndarray | None = None
    footholds: tuple[tuple[np.ndarray, tuple[int, int, int]], ...] = ()
    label: str = ""
    legend: bool = True


@cache
def _font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    return ImageFont.load_default(size=size)


def _disc_radius(height: int) -> int:
    """Radius of the ZMP discs in a frame ``height`` pixels high, pixels (the legend's too)."""
    return max(3, round(height / 80))


def draw_overlay(
    image: np.ndarray, camera: Camera, overlay: Overlay, floor_mask: np.ndarray | None = None
) -> np.ndarray:
    """``image`` (H, W, 3) uint8 with ``overlay`` drawn on it, a new array.

    The floor marks (support polygon, ZMPs) are drawn only on the pixels where ``floor_mask``
    (H, W) bool is true, so that the robot hides them where it stands in front; text and legend
    are drawn everywhere.
    """
    base = Image.fromarray(image)
    marks = base.copy()
    draw = ImageDraw.Draw(marks)
    width = max(2, round(camera.height / 240))
    polygon = overlay.support_polygon
    if polygon is not None and len(polygon) >= 2:
        px, front = camera.project(np.asarray(polygon))
        if front.all():
            corners = [tuple(p) for p in px.tolist()]
            draw.line([*corners, corners[0]], fill=SUPPORT_RGB, width=width)
    for corners_m, rgb in overlay.footholds:
        px, front = camera.project(np.asarray(corners_m))
        if front.all():
            corners = [tuple(p) for p in px.tolist()]
            draw.line([*corners, corners[0]], fill=rgb, width=width)
    radius = _disc_radius(camera.height)
    if overlay.capture_point is not None and np.all(np.isfinite(overlay.capture_point)):
        pixels, front = camera.project(np.asarray(overlay.capture_point))
        if front[0]:
            cx, cy = pixels[0]
            r = 2 * radius
            draw.line([cx - r, cy - r, cx + r, cy + r], fill=CAPTURE_POINT_RGB, width=width + 1)
            draw.line([cx - r, cy + r, cx + r, cy - r], fill=CAPTURE_POINT_RGB, width=width + 1)
    # the measured ZMP a red disc, the desired one a black ring around it (they often coincide)
    for point, rgb, r, ring in (
        (overlay.zmp_measured, ZMP_MEASURED_RGB, radius, False),
        (overlay.zmp_desired, ZMP_DESIRED_RGB, 2 * radius, True),
    ):
        if point is None or not np.all(np.isfinite(point)):
            continue
        pixels, front = camera.project(np.asarray(point))
        cx, cy = pixels[0]
        if front[0]:
            box = [cx - r, cy - r, cx + r, cy + r]
            draw.ellipse(box, outline=rgb, width=width) if ring else draw.ellipse(box, fill=rgb)
    mask = None if floor_mask is None else Image.fromarray(np.asarray(floor_mask, dtype=np.uint8) * 255)
    base.paste(marks, (0, 0), mask)
    _draw_text(base, camera, overlay)
    return np.asarray(base)


def _draw_text(image: Image.Image, camera: Camera, overlay: Overlay) -> None:
    """The motion time and label (top left) and the legend of the floor marks (bottom left)."""
    draw = ImageDraw.Draw(image)
    size = max(10, round(camera.height / 24))
    font = _font(size)
    lines = []
    if overlay.time_s is not None:
        lines.append(f"t = {overlay.time_s:5.2f} s")
    if overlay.label:
        lines.append(overlay.label)
    for k, line in enumerate(lines):
        draw.text(
            (8, 6 + k * (size + 4)), line, fill=(0, 0, 0), font=font, stroke_width=2, stroke_fill="white"
        )
    if overlay.legend:
        layer = _legend(
            camera.width, camera.height, overlay.capture_point is not None, bool(overlay.footholds)
        )
        image.paste(layer, (0, 0), layer)


@cache
def _legend(width: int, height: int, capture_point: bool = False, footholds: bool = False) -> Image.Image:
    """The legend of the floor marks (the capture point's and the footholds' when drawn) and the
    sole colours, bottom left, on a transparent layer (drawn once per frame size and set of marks:
    the text is the costly part of a frame's overlay)."""
    layer = Image.new("RGBA", (width, height), (0, 0, 0, 0))
    draw = ImageDraw.Draw(layer)
    size = max(10, round(height / 24))
    small = _font(max(9, round(size * 0.75)))
    radius = _disc_radius(height)
    entries: Sequence[tuple[str, tuple[int, int, int], str]] = (
        ("desired ZMP", ZMP_DESIRED_RGB, "ring"),
        ("measured ZMP", ZMP_MEASURED_RGB, "disc"),
        *((("capture point", CAPTURE_POINT_RGB, "cross"),) if capture_point else ()),
        ("support polygon", SUPPORT_RGB, "line"),
        *((("next footholds (sole colour)", SUPPORT_RGB, "outline"),) if footholds else ()),
        ("left sole", LEFT_SOLE_RGB, "box"),
        ("right sole", RIGHT_SOLE_RGB, "box"),
    )
    step = round(size * 0.75) + 6
    y0 = height - 8 - step * len(entries)
    for k, (text, rgb, kind) in enumerate(entries):
        y = y0 + k * step + step // 2
        x = 8 + radius
        if kind == "disc":
            draw.ellipse([x - radius, y - radius, x + radius, y + radius], fill=rgb)
        elif kind == "ring":
            draw.ellipse([x - radius, y - radius, x + radius, y + radius], outline=rgb, width=2)
        elif kind == "line":
            draw.line([x - radius - 2, y, x + radius + 2, y], fill=rgb, width=3)
        elif kind == "cross":
            draw.line([x - radius, y - radius, x + radius, y + radius], fill=rgb, width=3)
            draw.line([x - radius, y + radius, x + radius, y - radius], fill=rgb, width=3)
        elif kind == "outline":
            draw.rectangle([x - radius, y - radius, x + radius, y + radius], outline=LEFT_SOLE_RGB, width=2)
        else:
            draw.rectangle([x - radius, y - radius, x + radius, y + radius], fill=rgb)
        draw.text(
            (x + 2 * radius + 4, y),
            text,
            fill=(0, 0, 0),
            font=small,
            anchor="lm",
            stroke_width=2,
            stroke_fill="white",
        )
    return layer


def floor_polygon(corners_m: Sequence[Sequence[float]], floor_z_m: float) -> np.ndarray | None:
    """The support polygon of contact corners (K, 3) as the counter-clockwise convex hull of their x, y
    at height ``floor_z_m`` (H, 3), or None without corners."""
    if not corners_m:
        return None
    from h5gym.dynamics.scalar import convex_hull

    hull = convex_hull(corners_m)
    return np.array([[x, y, floor_z_m] for x, y in hull])


def camera_settings(
    mode: str,
    width: int,
    height: int,
    distance_m: float,
    yaw_deg: float,
    pitch_deg: float,
    torso_path_m: np.ndarray,
) -> dict[str, Any]:
    """The keyword arguments of a world's ``render`` for a camera ``mode``.

    ``"follow"`` looks at the torso (``target_m`` None); ``"fixed"`` looks at the middle of the
    torso path (T, 3) (world, m) from ``distance_m`` plus the path's horizontal extent, so that the
    whole motion stays in view and the robot is seen to move over the floor.
    """
    target: tuple[float, float, float] | None = None
    distance = float(distance_m)
    if mode == "fixed":
        path = np.asarray(torso_path_m, dtype=float)
        low, high = path.min(axis=0), path.max(axis=0)
        middle = 0.5 * (low + high)
        target = (float(middle[0]), float(middle[1]), float(path[:, 2].mean()))
        distance += float(np.max(high[:2] - low[:2]))
    elif mode != "follow":
        raise ValueError(f"camera must be 'follow' or 'fixed', got {mode!r}")
    return {
        "width": int(width),
        "height": int(height),
        "distance_m": distance,
        "yaw_deg": float(yaw_deg),
        "pitch_deg": float(pitch_deg),
        "target_m": target,
    }


def frame_overlay(
    time_s: float,
    zmp_desired: np.ndarray,
    zmp_measured: np.ndarray,
    support_corners_m: Sequence[Sequence[float]],
    floor_z_m: float,
    label: str = "",
    capture_point: np.ndarray | None = None,
    footholds: Sequence[tuple[np.ndarray, tuple[int, int, int]]] = (),
) -> Overlay:
    """The overlay of one frame: the ZMPs (3,), the hull of the loaded patches' corners, and the
    capture point (x, y, m) and coming footholds (corners (4, 2 or 3), m, and colour) when a
    controller gives them, laid on the floor at height ``floor_z_m`` (the marks are seen, not
    buried in the floor)."""

    def on_floor(point: np.ndarray) -> np.ndarray:
        return np.array([point[0], point[1], floor_z_m])

    return Overlay(
        time_s=time_s,
        zmp_desired=on_floor(np.asarray(zmp_desired, dtype=float)),
        zmp_measured=on_floor(np.asarray(zmp_measured, dtype=float)),
        support_polygon=floor_polygon(support_corners_m, floor_z_m),
        capture_point=None if capture_point is None else on_floor(np.asarray(capture_point, dtype=float)),
        footholds=tuple(
            (np.array([on_floor(c) for c in np.asarray(corners, dtype=float)]), rgb)
            for corners, rgb in footholds
        ),
        label=label,
    )
