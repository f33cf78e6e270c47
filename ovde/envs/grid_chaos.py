"""GridChaos: a 2-D continuous maze whose transition noise differs by quadrant.

The task of the paper's Section 5.2 (Table 2, Figure 3a), Appendix D.1 (Figure 5) and the noise
settings of Appendix E.3 (Table 5) and E.4 (Table 6).

The map is the square [-1, 1]^2 with the origin at its centre. An isosceles triangle (base =
height, apex pointing up, never rotating) is the agent; its position, and the observation, is
the midpoint of its altitude (Appendix D.1), which is also the centre of the square the
triangle is cut from. An action ``(a0, a1)`` in [-1, 1]^2 is a move: ``a0`` maps to an angle
``pi * a0`` in [-pi, pi] and ``a1`` to a distance in Table 2's ``[0, MAX_STEP]``, ``MAX_STEP *
(a1 + 1) / 2`` units with ``MAX_STEP = 100`` (Section 5.2), which is ``max_move * (a1 + 1) / 2``
in map units: one unit is ``max_move / 100`` (Table 2).

Gaussian noise with the variance ``v`` of the quadrant the agent is in is added "to the action"
(Appendix D.1). Two readings, the ``noise_model`` argument:

- ``"mapped"`` (the default): the noise is added to the mapped action, the movement angle and
  distance of Section 5.2. The angle gets ``N(0, v)`` in radians; the distance gets ``N(0, v)``
  in ``[0, MAX_STEP]`` units, i.e. a standard deviation of ``sqrt(v) * max_move / 100`` in map
  units, and is clipped to ``[0, max_move]``.
- ``"raw"``: the noise is added to ``a0`` and ``a1`` before the mapping, in action units (Table
  2 lists the variances next to the [-1, 1] action rows); the noisy ``a1`` is clipped to
  [-1, 1], i.e. the distance to [0, max_move]. The angle is then ``pi * (a0 + N(0, v))``: a
  standard deviation of ``pi * sqrt(v)`` radians, and the distance's is ``sqrt(v) * max_move /
  2`` map units, fifty times the mapped one.

The noisy angle needs no clipping in either model (an angle is periodic). Both models draw the
same two standard normals per step, and with zero variance both give exactly the noiseless
move. ``info["action_noise"]`` is the drawn pair before clipping: (radians, MAX_STEP units)
under ``"mapped"``, action units under ``"raw"``. docs/envs.md gives the reasons for the
default and the difficulty of each preset under each model.

Walls (black lines in Figure 5) are line segments; the map's border is a wall too. The
triangle sticks to a wall it touches ("adsorbed once hits the wall", Appendix D.1): if the
triangle, translated along the move, would touch or cross a wall, it stops at the first
contact and stays there, immobile, for the rest of the episode. Contact is found exactly by
sweeping: each triangle vertex's path is intersected with each wall, and each wall
endpoint's path relative to the triangle (the move reversed) is intersected with each
triangle edge; the smallest move fraction over all hits is the contact. For a convex body
under translation these two cases are all the ways first contact can happen.

The goal sits in a chamber in the first quadrant, reached only through a gate in the
chamber's floor. Appendix E.3 says the gate is "only 30% of the length of agent, i.e., the
base of the isosceles triangle", "which means that at the doorway the agent can only move a
very small distance horizontally". A rigid triangle cannot pass an opening narrower than its
smallest width (0.89 base), so we read the 30% as the gate's width in the space of the
agent's position: the opening is ``agent_base * (1 + gate_ratio)``, and the agent's
reference point has ``gate_ratio * agent_base`` of lateral play, +/- half of that about the
gate's centre line. (Departure from a literal reading, with this reason.)

Reaching the goal (+100, episode terminates, Section 5.2) means the triangle's reference
point ends a step within ``goal_tolerance`` of the goal centre along both axes: with the
default ``goal_tolerance = agent_base / 2`` the triangle lies inside the goal's square, which
is the paper's "embedded in the goal to recover the original square" (Appendix D.1) up to a
tolerance. Otherwise the reward is 0. The episode is truncated after ``max_steps`` (the
paper's MAX_STEP, 100) steps.

All numbers are constructor arguments; docs/envs.md lists each with its default and reason.
The layout is fixed once chosen: it must not be tuned to favour any algorithm.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ovde.envs.grid_chaos_render import MapCanvas

Segment = tuple[float, float, float, float]
"""A wall ``(x0, y0, x1, y1)``."""

NOISE_PRESETS: dict[str, tuple[float, float, float, float]] = {
    # Table 5 (Appendix E.3): variances in quadrants 1, 2, 3, 4.
    "S": (0.1, 0.5, 0.5, 0.1),
    "A": (0.0, 0.5, 0.1, 0.1),
    "B": (0.0, 0.05, 0.01, 0.01),
    "C": (0.05, 0.1, 0.1, 0.05),
    "D": (0.001, 0.005, 0.005, 0.001),
    "E": (0.0, 0.0, 0.0, 0.0),
    # Table 6 (Appendix E.4): columns "1&4" and "2&3".
    "F": (0.5, 0.1, 0.1, 0.5),
    "G": (0.1, 0.05, 0.05, 0.1),
    "H": (0.05, 0.005, 0.005, 0.05),
    "I": (0.01, 0.005, 0.005, 0.01),
    "J": (0.005, 0.001, 0.001, 0.005),
}
"""Per-quadrant variances of the Gaussian action noise, by the paper's row names."""

NOISE_MODELS: tuple[str, ...] = ("mapped", "raw")
"""Where the noise is added: to the mapped angle and distance, or to the raw a0, a1."""

MAX_STEP_UNITS = 100.0
"""The top of Table 2's distance range ``[0, MAX_STEP]``, MAX_STEP = 100 (Section 5.2)."""


def resolve_noise(noise: str | Sequence[float]) -> tuple[float, float, float, float]:
    """Four quadrant variances from a preset name (Tables 5, 6) or a sequence of four."""
    if isinstance(noise, str):
        key = noise.upper()
        if key not in NOISE_PRESETS:
            raise ValueError(f"unknown GridChaos noise preset {noise!r}; "
                             f"known: {sorted(NOISE_PRESETS)}")
        return NOISE_PRESETS[key]
    values = tuple(float(v) for v in noise)
    if len(values) != 4 or any(not math.isfinite(v) or v < 0.0 for v in values):
        raise ValueError(f"noise must be 4 finite non-negative variances, got {noise!r}")
    return values  # type: ignore[return-value]


def quadrant_of(x: float, y: float) -> int:
    """Quadrant 1-4 as in the paper (Table 5): 1 = (+,+), 2 = (-,+), 3 = (-,-), 4 = (+,-).

    Points on an axis belong to the side with the non-negative coordinate.
    """
    if x >= 0.0:
        return 1 if y >= 0.0 else 4
    return 2 if y >= 0.0 else 3


def _segment_hit(px: float, py: float, rx: float, ry: float,
                 qx: float, qy: float, sx: float, sy: float) -> float:
    """Smallest t in [0, 1] with p + t r on the segment q + u s (u in [0, 1]); inf if none."""
    rxs = rx * sy - ry * sx
    wx = qx - px
    wy = qy - py
    if rxs != 0.0:
        t = (wx * sy - wy * sx) / rxs
        if t < 0.0 or t > 1.0:
            return math.inf
        u = (wx * ry - wy * rx) / rxs
        if u < 0.0 or u > 1.0:
            return math.inf
        return t
    if wx * ry - wy * rx != 0.0:  # parallel, not collinear
        return math.inf
    rr = rx * rx + ry * ry
    if rr == 0.0:
        return math.inf
    t0 = (wx * rx + wy * ry) / rr
    t1 = ((wx + sx) * rx + (wy + sy) * ry) / rr
    lo, hi = (t0, t1) if t0 <= t1 else (t1, t0)
    if hi < 0.0 or lo > 1.0:
        return math.inf
    return max(lo, 0.0)


class GridChaos(gym.Env[np.ndarray, np.ndarray]):
    """GridChaos (Section 5.2, Table 2, Appendix D.1, E.3, E.4).

    Args:
        noise: four variances of the Gaussian action noise in quadrants 1-4, or a preset name
            of Tables 5 and 6 ("S", the paper's standard setting, and "A"-"J").
        noise_model: ``"mapped"`` (noise on the movement angle, in radians, and distance, in
            Table 2's [0, MAX_STEP] units) or ``"raw"`` (noise on a0, a1 before the mapping);
            see the module docstring.
        max_steps: episode length before truncation (the paper's MAX_STEP, 100).
        max_move: the longest move, the distance that ``a1 = 1`` maps to.
        agent_base: the triangle's base, equal to its height (Appendix D.1).
        start_low, start_high: corners of the rectangle the reference point starts in,
            uniformly (Appendix D.1's cyan rectangle, in quadrants 2 and 3).
        goal: the goal's centre, the reference point of a triangle embedded in it.
        goal_tolerance: the largest per-axis distance from ``goal`` that counts as reached;
            ``None`` means ``agent_base / 2``.
        gate_ratio: the gate's lateral play for the reference point, as a fraction of the
            base (Appendix E.3's 30%); the opening is ``agent_base * (1 + gate_ratio)``.
        gate_x: the x of the gate's centre.
        chamber_floor_y: the y of the chamber's floor, the wall the gate is cut into; the floor
            runs from ``chamber_left_x`` to the right border.
        chamber_left_x: the x of the chamber's left wall, which runs from the floor to the top.
        interior_walls: replaces the chamber and gate by these segments when given (the
            border is always a wall).
        reward_goal: the reward on reaching the goal (Section 5.2, +100).
        render_mode: ``None`` or ``"rgb_array"``.
        render_size: the side of the rendered square image in pixels.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}
    position_dims = (0, 1)
    """The observation entries holding the agent's position (``ovde.callbacks.position_spec``)."""
    position_bounds = ((-1.0, 1.0), (-1.0, 1.0))
    """The map's extent along x and y."""

    def __init__(
        self,
        noise: str | Sequence[float] = "S",
        noise_model: str = "mapped",
        max_steps: int = 100,
        max_move: float = 0.2,
        agent_base: float = 0.1,
        start_low: tuple[float, float] = (-0.8, -0.4),
        start_high: tuple[float, float] = (-0.6, 0.4),
        goal: tuple[float, float] = (0.5, 0.75),
        goal_tolerance: float | None = None,
        gate_ratio: float = 0.3,
        gate_x: float = 0.5,
        chamber_floor_y: float = 0.5,
        chamber_left_x: float = 0.0,
        interior_walls: Sequence[Segment] | None = None,
        reward_goal: float = 100.0,
        render_mode: str | None = None,
        render_size: int = 256,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if max_steps < 1 or max_move <= 0.0 or agent_base <= 0.0 or gate_ratio < 0.0:
            raise ValueError("max_steps >= 1, max_move > 0, agent_base > 0, gate_ratio >= 0")
        if noise_model not in NOISE_MODELS:
            raise ValueError(f"noise_model must be one of {list(NOISE_MODELS)}, "
                             f"got {noise_model!r}")
        self.noise_model = noise_model
        self._mapped = noise_model == "mapped"
        self.noise_variances = resolve_noise(noise)
        self._noise_std = (0.0,) + tuple(math.sqrt(v) for v in self.noise_variances)
        self.max_steps = int(max_steps)
        self.max_move = float(max_move)
        self._unit = self.max_move / MAX_STEP_UNITS
        self.agent_base = float(agent_base)
        self._half = 0.5 * self.agent_base
        self.start_low = (float(start_low[0]), float(start_low[1]))
        self.start_high = (float(start_high[0]), float(start_high[1]))
        self.goal = (float(goal[0]), float(goal[1]))
        self.goal_tolerance = self._half if goal_tolerance is None else float(goal_tolerance)
        self.gate_ratio = float(gate_ratio)
        self.gate_x = float(gate_x)
        self.chamber_floor_y = float(chamber_floor_y)
        self.chamber_left_x = float(chamber_left_x)
        self.reward_goal = float(reward_goal)
        self.render_mode = render_mode
        self.render_size = int(render_size)

        h = self._half
        if interior_walls is None:
            gap = 0.5 * self.agent_base * (1.0 + self.gate_ratio)
            fy = self.chamber_floor_y
            interior_walls = [
                (self.chamber_left_x, fy, self.gate_x - gap, fy),
                (self.gate_x + gap, fy, 1.0, fy),
                (self.chamber_left_x, fy, self.chamber_left_x, 1.0),
            ]
        border = [(-1.0, -1.0, 1.0, -1.0), (1.0, -1.0, 1.0, 1.0),
                  (1.0, 1.0, -1.0, 1.0), (-1.0, 1.0, -1.0, -1.0)]
        self.walls: list[Segment] = [tuple(map(float, w))  # type: ignore[misc]
                                     for w in [*border, *interior_walls]]
        # (x0, y0, sx, sy, xmin, xmax, ymin, ymax) per wall, for the swept-box pre-filter.
        self._wall_data = [
            (x0, y0, x1 - x0, y1 - y0, min(x0, x1), max(x0, x1), min(y0, y1), max(y0, y1))
            for x0, y0, x1, y1 in self.walls
        ]
        # Triangle relative to the reference point: vertices and edges (start, direction).
        self._verts = ((-h, -h), (h, -h), (0.0, h))
        self._edges = tuple(
            (ax, ay, bx - ax, by - ay)
            for (ax, ay), (bx, by) in zip(self._verts, self._verts[1:] + self._verts[:1],
                                          strict=True)
        )
        for lo, hi in zip(self.start_low, self.start_high, strict=True):
            if lo > hi:
                raise ValueError("start_low must not exceed start_high")
        if not self._start_box_is_free():
            raise ValueError("the start rectangle lets the triangle touch a wall")

        self.observation_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)

        self._x = 0.0
        self._y = 0.0
        self._steps = 0
        self._stuck = False
        self._canvas: MapCanvas | None = None
        """Draws the frames; made (with the fixed background) on the first ``render()``."""

    # ----------------------------------------------------------------------------- geometry
    def _overlaps_wall(self, x: float, y: float) -> bool:
        """Whether the triangle at (x, y) touches a wall (a zero-length sweep plus edges)."""
        for ex, ey, dx, dy in self._edges:
            if self._sweep_point(x + ex, y + ey, dx, dy) <= 1.0:
                return True
        return False

    def _start_box_is_free(self) -> bool:
        """Whether the triangle touches no wall anywhere in the start rectangle.

        Checks the triangle at the corners, swept along the rectangle's sides, and that no wall
        endpoint lies inside the rectangle grown by half the base.
        """
        (lx, ly), (hx, hy) = self.start_low, self.start_high
        corners = [(lx, ly), (hx, ly), (hx, hy), (lx, hy)]
        for (ax, ay), (bx, by) in zip(corners, corners[1:] + corners[:1], strict=True):
            if self._overlaps_wall(ax, ay) or self._sweep(ax, ay, bx - ax, by - ay) <= 1.0:
                return False
        h = self._half
        for x0, y0, x1, y1 in self.walls:
            for ex, ey in ((x0, y0), (x1, y1)):
                if lx - h < ex < hx + h and ly - h < ey < hy + h:
                    return False
        return True

    def _sweep_point(self, px: float, py: float, rx: float, ry: float) -> float:
        """First t in [0, 1] where the point path p + t r touches a wall; inf if none."""
        best = math.inf
        for qx, qy, sx, sy, _, _, _, _ in self._wall_data:
            t = _segment_hit(px, py, rx, ry, qx, qy, sx, sy)
            if t < best:
                best = t
        return best

    def _sweep(self, x: float, y: float, dx: float, dy: float) -> float:
        """First fraction t in [0, 1] of the move (dx, dy) at which the triangle touches a wall.

        Returns inf when the whole move is free. Vertex paths against walls, and wall
        endpoints' reversed paths against triangle edges (see the module docstring).
        """
        h = self._half
        bx0 = (x if dx >= 0.0 else x + dx) - h
        bx1 = (x + dx if dx >= 0.0 else x) + h
        by0 = (y if dy >= 0.0 else y + dy) - h
        by1 = (y + dy if dy >= 0.0 else y) + h
        best = math.inf
        for qx, qy, sx, sy, wx0, wx1, wy0, wy1 in self._wall_data:
            if wx1 < bx0 or wx0 > bx1 or wy1 < by0 or wy0 > by1:
                continue
            for vx, vy in self._verts:
                t = _segment_hit(x + vx, y + vy, dx, dy, qx, qy, sx, sy)
                if t < best:
                    best = t
            for ex, ey in ((qx, qy), (qx + sx, qy + sy)):
                if ex < bx0 or ex > bx1 or ey < by0 or ey > by1:
                    continue
                for ax, ay, sx2, sy2 in self._edges:
                    t = _segment_hit(ex, ey, -dx, -dy, x + ax, y + ay, sx2, sy2)
                    if t < best:
                        best = t
        return best

    # ------------------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        rng = self.np_random
        self._x = float(rng.uniform(self.start_low[0], self.start_high[0]))
        self._y = float(rng.uniform(self.start_low[1], self.start_high[1]))
        self._steps = 0
        self._stuck = False
        info = {"reached_goal": False, "stuck": False, "quadrant": quadrant_of(self._x, self._y),
                "action_noise": np.zeros(2)}
        return np.array((self._x, self._y), dtype=np.float32), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a0 = float(action[0])
        a1 = float(action[1])
        a0 = -1.0 if a0 < -1.0 else (1.0 if a0 > 1.0 else a0)
        a1 = -1.0 if a1 < -1.0 else (1.0 if a1 > 1.0 else a1)
        x = self._x
        y = self._y
        quadrant = quadrant_of(x, y)
        std = self._noise_std[quadrant]
        # Drawn every step, even at zero variance or when stuck, so the random stream does
        # not depend on the noise setting or the trajectory.
        n0, n1 = self.np_random.standard_normal(2).tolist()
        n0 *= std
        n1 *= std
        if not self._stuck:
            if self._mapped:
                # Noise on the mapped action: the angle in radians, the distance in
                # [0, MAX_STEP] units (max_move / MAX_STEP_UNITS map units each).
                dist = self.max_move * 0.5 * (a1 + 1.0) + n1 * self._unit
                dist = 0.0 if dist < 0.0 else (self.max_move if dist > self.max_move else dist)
                angle = math.pi * a0 + n0
            else:
                # Noise on the raw action, before the mapping.
                b = a1 + n1
                b = -1.0 if b < -1.0 else (1.0 if b > 1.0 else b)
                dist = self.max_move * 0.5 * (b + 1.0)
                angle = math.pi * (a0 + n0)
            if dist > 0.0:
                dx = dist * math.cos(angle)
                dy = dist * math.sin(angle)
                t = self._sweep(x, y, dx, dy)
                if t <= 1.0:
                    self._stuck = True
                    dx *= t
                    dy *= t
                self._x = x = x + dx
                self._y = y = y + dy
        self._steps += 1
        tol = self.goal_tolerance
        reached = abs(x - self.goal[0]) <= tol and abs(y - self.goal[1]) <= tol
        truncated = not reached and self._steps >= self.max_steps
        info = {"reached_goal": reached, "stuck": self._stuck, "quadrant": quadrant,
                "action_noise": np.array((n0, n1))}
        obs = np.array((x, y), dtype=np.float32)
        return obs, (self.reward_goal if reached else 0.0), reached, truncated, info

    @property
    def position(self) -> tuple[float, float]:
        """The reference point (x, y) in float64 (the observation is its float32 copy)."""
        return self._x, self._y

    @property
    def vertices(self) -> tuple[tuple[float, float], ...]:
        """The triangle's vertices relative to the reference point: base left, base right, apex."""
        return self._verts

    @property
    def stuck(self) -> bool:
        """Whether the agent has touched a wall this episode (and so no longer moves)."""
        return self._stuck

    def get_state(self) -> dict[str, Any]:
        """The episode's state (position, step count, stuck), JSON-able, for checkpoints.

        With ``np_random``'s state (saved separately, see ``ovde.runs``) it determines every
        later step exactly.
        """
        return {"x": self._x, "y": self._y, "steps": self._steps, "stuck": self._stuck}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`get_state` returned."""
        self._x, self._y = float(state["x"]), float(state["y"])
        self._steps, self._stuck = int(state["steps"]), bool(state["stuck"])

    def render(self) -> np.ndarray | None:
        """An RGB image of the map: quadrant noise as shading (darker orange = more noise),
        walls and gate in black, the goal in dark blue, the start rectangle outlined in cyan,
        the agent as a cyan triangle with its reference point in red (Figure 5's colours;
        ``ovde.envs.grid_chaos_render``)."""
        if self.render_mode != "rgb_array":
            return None
        if self._canvas is None:
            self._canvas = MapCanvas(self)
        return self._canvas.frame(self._x, self._y, self._stuck)
