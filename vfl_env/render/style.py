"""Colours and shapes of the renderer (one place to restyle it)."""

from __future__ import annotations

import numpy as np

BACKGROUND = (250, 250, 247)
PANEL = (238, 240, 244)
GRID = (228, 229, 226)
GRID_MAJOR = (170, 173, 168)
GRID_DOT = (196, 198, 194)
TEXT = (40, 42, 48)
MUTED = (120, 124, 132)
LEADER = (214, 39, 40)
FOLLOWERS = ((31, 119, 180), (44, 160, 44), (148, 103, 189), (23, 190, 207), (140, 86, 75),
             (188, 189, 34), (127, 127, 127), (227, 119, 194))
DEAD = (150, 150, 150)
CAMERA = (20, 20, 24)
MARKER = (255, 255, 255)
R_MIN = (235, 130, 20)
R_MAX = (150, 156, 168)
SIGHT = (110, 114, 124)
MIRROR = (28, 32, 44)
MIRROR_RING = (92, 100, 118)
BANNER = (255, 214, 102)
BANNER_TEXT = (40, 42, 48)

#: robot body around its axle, metres (x ahead, y left): an arrowhead pointing along the heading
BODY = np.array([[0.34, 0.0], [-0.16, 0.19], [-0.07, 0.0], [-0.16, -0.19]])
#: the two wheels on the axle, as (centre y, half length, half width) in metres
WHEEL = (0.155, 0.085, 0.03)


def follower_color(i: int) -> tuple[int, int, int]:
    """Colour of follower ``i`` (the palette cycles)."""
    return FOLLOWERS[i % len(FOLLOWERS)]


def robot_outline(pose: np.ndarray, shape: np.ndarray = BODY) -> np.ndarray:
    """World points of ``shape`` (metres, body frame) placed at ``pose`` ``(x, y, theta)``."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    return pose[:2] + shape @ np.array([[c, s], [-s, c]])


def wheel_outlines(pose: np.ndarray) -> list[np.ndarray]:
    """World rectangles of the two wheels of a robot at ``pose``."""
    y, hl, hw = WHEEL
    out = []
    for side in (1.0, -1.0):
        rect = np.array([[hl, side * y + hw], [-hl, side * y + hw], [-hl, side * y - hw],
                         [hl, side * y - hw]])
        out.append(robot_outline(pose, rect))
    return out
