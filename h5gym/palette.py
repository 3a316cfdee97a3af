"""The look of the pictures: colours (RGB, 0-255) and the floor's tiles, shared by the video, the
plots and the browser viewer, so that the left sole is the same orange everywhere."""

from __future__ import annotations

BODY_RGB = (77, 115, 179)
LEFT_SOLE_RGB = (242, 128, 26)
RIGHT_SOLE_RGB = (153, 64, 191)
HAND_RGB = (242, 204, 38)
FLOOR_LIGHT_RGB = (214, 214, 206)
FLOOR_DARK_RGB = (150, 150, 142)
ZMP_DESIRED_RGB = (20, 20, 20)
ZMP_MEASURED_RGB = (220, 30, 30)
SUPPORT_RGB = (30, 150, 60)
CAPTURE_POINT_RGB = (0, 160, 200)
#: Side of a floor tile, m (the video's checker, the viewer's grid).
FLOOR_TILE_M = 0.25


def part_rgb(limb: str | None) -> tuple[int, int, int]:
    """Colour of a link by the limb of the contact patch it carries: left sole, right sole, hand, or
    the body's (``limb`` None or another limb)."""
    if limb is None:
        return BODY_RGB
    if limb.endswith("leg"):
        return LEFT_SOLE_RGB if limb.startswith("left") else RIGHT_SOLE_RGB
    if limb.endswith("arm"):
        return HAND_RGB
    return BODY_RGB


def unit_rgb(rgb: tuple[int, int, int]) -> tuple[float, float, float]:
    """``rgb`` scaled to 0-1 (matplotlib's, PyBullet's)."""
    return (rgb[0] / 255, rgb[1] / 255, rgb[2] / 255)
