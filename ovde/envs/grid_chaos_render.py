"""GridChaos's ``rgb_array`` rendering: the fixed background (quadrant noise, goal, axes, walls,
start rectangle) drawn once, then the agent on a copy of it per frame. Numpy only."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ovde.envs.grid_chaos import GridChaos


class MapCanvas:
    """The pixel grid of one GridChaos map (``render_size`` squared) and its background."""

    def __init__(self, env: GridChaos) -> None:
        self.n = env.render_size
        self.verts = env.vertices
        n = self.n
        yy, xx = np.mgrid[0:n, 0:n]
        self.grid = (xx.astype(np.float64), yy.astype(np.float64))
        self.background = self._draw_background(env)

    def to_pixel(self, x: float, y: float) -> tuple[float, float]:
        n = self.n
        return (x + 1.0) * 0.5 * (n - 1), (1.0 - y) * 0.5 * (n - 1)

    def _draw_background(self, env: GridChaos) -> np.ndarray:
        n = self.n
        img = np.empty((n, n, 3), dtype=np.uint8)
        # Quadrant shading: white at zero variance, towards orange at the largest of
        # max(0.5, variances) (0.5 is the largest variance in the paper's presets).
        top = max(0.5, *env.noise_variances)
        cols = np.arange(n)
        right = cols >= (n - 1) / 2.0
        for q, var in zip((1, 2, 3, 4), env.noise_variances, strict=True):
            rows = slice(0, n // 2) if q in (1, 2) else slice(n // 2, n)
            mask = right if q in (1, 4) else ~right
            k = var / top
            colour = np.array([255, 255 - 110 * k, 255 - 200 * k]).round().astype(np.uint8)
            img[rows, mask] = colour
        # Goal: the square minus the triangle (Appendix D.1), dark blue.
        gx, gy = env.goal
        h = 0.5 * env.agent_base
        inside_sq = self.polygon_mask([(gx - h, gy - h), (gx + h, gy - h), (gx + h, gy + h),
                                       (gx - h, gy + h)])
        tri = self.polygon_mask([(gx + vx, gy + vy) for vx, vy in self.verts])
        img[inside_sq & ~tri] = (20, 40, 140)
        # Quadrant boundaries (the axes), grey.
        self.draw_line(img, -1.0, 0.0, 1.0, 0.0, (170, 170, 170), width=0.6)
        self.draw_line(img, 0.0, -1.0, 0.0, 1.0, (170, 170, 170), width=0.6)
        # Walls, black, 2 px.
        for x0, y0, x1, y1 in env.walls:
            self.draw_line(img, x0, y0, x1, y1, (0, 0, 0), width=2.0)
        # Start rectangle outline, cyan.
        lx, ly = env.start_low
        hx, hy = env.start_high
        for a, b in (((lx, ly), (hx, ly)), ((hx, ly), (hx, hy)), ((hx, hy), (lx, hy)),
                     ((lx, hy), (lx, ly))):
            self.draw_line(img, *a, *b, (0, 170, 190), width=1.0)
        return img

    def polygon_mask(self, pts: Sequence[tuple[float, float]]) -> np.ndarray:
        """Pixels inside a convex polygon given counter-clockwise in map coordinates."""
        xx, yy = self.grid
        mask = np.ones(xx.shape, dtype=bool)
        pix = [self.to_pixel(px, py) for px, py in pts]
        for (ax, ay), (bx, by) in zip(pix, pix[1:] + pix[:1], strict=True):
            # Pixel y points down, so counter-clockwise in the map is clockwise here.
            mask &= (bx - ax) * (yy - ay) - (by - ay) * (xx - ax) <= 0.5
        return mask

    def draw_line(self, img: np.ndarray, x0: float, y0: float, x1: float, y1: float,
                  colour: tuple[int, int, int], width: float) -> None:
        xx, yy = self.grid
        (ax, ay), (bx, by) = self.to_pixel(x0, y0), self.to_pixel(x1, y1)
        dx, dy = bx - ax, by - ay
        ll = dx * dx + dy * dy
        t = np.clip(((xx - ax) * dx + (yy - ay) * dy) / ll, 0.0, 1.0) if ll > 0 else 0.0
        dist2 = (xx - ax - t * dx) ** 2 + (yy - ay - t * dy) ** 2
        img[dist2 <= width * width] = colour

    def frame(self, x: float, y: float, stuck: bool) -> np.ndarray:
        """The background with the agent at (x, y): a cyan triangle (grey when stuck) and its
        reference point in red."""
        img = self.background.copy()
        tri = self.polygon_mask([(x + vx, y + vy) for vx, vy in self.verts])
        img[tri] = (0, 200, 220) if not stuck else (120, 120, 120)
        px, py = self.to_pixel(x, y)
        xx, yy = self.grid
        img[(xx - px) ** 2 + (yy - py) ** 2 <= 2.5] = (220, 30, 30)
        return img
