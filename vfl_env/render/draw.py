"""A thin supersampling canvas over Pillow's ImageDraw, in final-frame pixel coordinates.

Everything is drawn ``factor`` times larger and shrunk once at the end (box filter), which gives
smooth edges without an anti-aliasing library.  Colours are RGB tuples.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from PIL import Image, ImageDraw, ImageFont

__all__ = ["Canvas", "blend"]

Color = tuple[int, int, int]


def blend(color: Color, background: Color, alpha: float) -> Color:
    """``alpha`` of ``color`` over ``background``."""
    return tuple(int(round(alpha * c + (1 - alpha) * b)) for c, b in zip(color, background))


@lru_cache(maxsize=32)
def _font(size: int):
    try:
        return ImageFont.load_default(size=size)  # scalable font shipped with Pillow >= 10.1
    except (TypeError, AttributeError, OSError):
        return ImageFont.load_default()


class Canvas:
    """An RGB image of ``size`` (width, height) pixels, drawn ``factor`` times larger."""

    def __init__(self, size: tuple[int, int], background: Color, factor: int = 2, unit: float = 1.0):
        self.size = (int(size[0]), int(size[1]))
        self.k = int(factor)
        self.unit = float(unit)
        self.image = Image.new("RGB", (self.size[0] * self.k, self.size[1] * self.k), background)
        self.draw = ImageDraw.Draw(self.image)

    # coordinates ----------------------------------------------------------------------------
    def _pts(self, points) -> list[tuple[float, float]]:
        pts = np.asarray(points, dtype=float).reshape(-1, 2) * self.k
        return [tuple(p) for p in pts]

    def _w(self, width: float) -> int:
        return max(1, int(round(width * self.unit * self.k)))

    # primitives (widths and radii in design pixels, i.e. scaled by ``unit``) ------------------
    def polygon(self, points, fill: Color | None = None, outline: Color | None = None,
                width: float = 1.0) -> None:
        self.draw.polygon(self._pts(points), fill=fill, outline=outline,
                          width=self._w(width) if outline is not None else 0)

    def line(self, points, fill: Color, width: float = 1.0) -> None:
        pts = self._pts(points)
        if len(pts) >= 2:
            self.draw.line(pts, fill=fill, width=self._w(width), joint="curve")

    def dashed_line(self, points, fill: Color, width: float = 1.0, dash: float = 5.0) -> None:
        """A dashed straight segment from ``points[0]`` to ``points[1]`` (``dash`` design pixels)."""
        a, b = np.asarray(points, dtype=float).reshape(2, 2)
        length = float(np.linalg.norm(b - a))
        step = dash * self.unit
        n = int(length // step)
        for i in range(0, n + 1, 2):
            t0, t1 = i * step / max(length, 1e-9), min((i + 1) * step / max(length, 1e-9), 1.0)
            if t0 < 1.0:
                self.line([a + t0 * (b - a), a + t1 * (b - a)], fill, width)

    def circle(self, center, radius: float, fill: Color | None = None, outline: Color | None = None,
               width: float = 1.0, scaled: bool = True) -> None:
        """A disk or ring; ``radius`` in design pixels (``scaled``) or frame pixels."""
        r = radius * (self.unit if scaled else 1.0) * self.k
        cx, cy = self._pts(center)[0]
        self.draw.ellipse([cx - r, cy - r, cx + r, cy + r], fill=fill, outline=outline,
                          width=self._w(width) if outline is not None else 0)

    def dashed_circle(self, center, radius: float, outline: Color, width: float = 1.0,
                      dash: float = 6.0) -> None:
        """A dashed ring of ``radius`` frame pixels (dashes of about ``dash`` design pixels); only the
        dashes that fall on the canvas are drawn."""
        if radius <= 0:
            return
        n = max(8, 2 * int(math.pi * radius / (dash * self.unit) / 2))
        t = 2 * math.pi * np.arange(2 * n + 1) / (2 * n)  # dash i spans t[2i] .. t[2i + 1]
        pts = np.asarray(center, dtype=float) + radius * np.stack([np.cos(t), np.sin(t)], axis=-1)
        w, h = self.size
        pad = 4 * self.unit
        for i in range(0, 2 * n, 4):
            seg = pts[i:i + 3]
            inside = (seg[:, 0] > -pad) & (seg[:, 0] < w + pad) & (seg[:, 1] > -pad) & (seg[:, 1] < h + pad)
            if np.any(inside):
                self.line(seg, outline, width)

    def rectangle(self, box, fill: Color | None = None, outline: Color | None = None,
                  width: float = 1.0, exact: bool = False) -> None:
        """A rectangle; ``exact`` covers whole frame pixels ``[x0, x1) x [y0, y1)`` (no soft edge)."""
        (x0, y0), (x1, y1) = self._pts(box)
        if exact:
            x1, y1 = x1 - 1, y1 - 1
        self.draw.rectangle([x0, y0, x1, y1], fill=fill, outline=outline,
                            width=self._w(width) if outline is not None else 0)

    def text(self, xy, text: str, fill: Color, size: float = 11.0, anchor: str = "la") -> None:
        """Text at ``xy`` (frame pixels); ``size`` in design pixels; Pillow ``anchor`` codes."""
        font = _font(max(6, int(round(size * self.unit * self.k))))
        self.draw.text(self._pts(xy)[0], text, fill=fill, font=font, anchor=anchor)

    def to_array(self) -> np.ndarray:
        """The frame as a fresh ``(height, width, 3)`` uint8 array."""
        img = self.image if self.k == 1 else self.image.reduce(self.k)
        return np.array(img, dtype=np.uint8)
