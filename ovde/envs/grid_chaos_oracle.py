"""A map-aware reference controller for GridChaos: how solvable is a noise setting?

Not an ovde algorithm and not a baseline of the paper: a hand-written, closed-loop controller
that reads the map from the env (walls, gate, chamber, goal, the triangle) and acts on the
observation only. It gives an upper-bound-style reference for learning curves
(benchmarks/gridchaos_difficulty.py, docs/envs.md) and is pinned by tests/test_envs_gridchaos.py.

Safety by clearance. The agent is a translating convex triangle, so a move of length ``L`` in
*any* direction cannot touch a wall when ``L`` is below the triangle's current Euclidean
distance to the nearest wall (its clearance): every point of the moved triangle lies within
``L`` of a point of the unmoved one, at every fraction of the move. The controller commands
``L = min(distance to its target, max_move, SAFETY * clearance)``, so the angle noise, however
large, cannot make it stick; only a distance perturbation of more than ``(1 - SAFETY)`` of the
clearance can. Far from walls this is a full move; in the gate it creeps: the clearance there
shrinks to ``gate_ratio * agent_base / 2`` times ``2 / sqrt(5)`` (the triangle's legs have
slope 2), 0.0134 with the defaults, so the steps shrink to 0.0067.

Targets, chosen from the position alone each step (closed loop, no memory):

1. inside the chamber with the triangle's base above the floor: the goal's centre;
2. in the corridor below and inside the gate (``|x - gate_x| <= agent_base / 2`` and ``y``
   between ``floor - 2.5 * agent_base`` and ``floor + agent_base / 2``): up along the gate's
   centre line, aiming ``LOOKAHEAD`` step lengths ahead on the line (at most to
   ``floor + agent_base``), which steers the lateral offset back to the line while it climbs;
3. left of the chamber and above ``floor - 2 * agent_base``: the point ``agent_base`` left of
   the chamber's left wall and ``2 * agent_base`` below its floor, so the way to the gate does
   not run along the chamber's walls;
4. otherwise: the point ``2 * agent_base`` below the gate's centre, far enough below the floor
   that the approach does not creep along it.

The two constants were set once from the geometry (half the clearance; a lookahead that turns
an offset of one step length into a 18-degree correction) and are the same for every noise
setting and model; nothing is tuned per preset. (In a first trial the points of rules 3 and 4
were one base below the floor and rule 2's corridor began 1.5 bases below it; 3 of 100
episodes of F, mapped, crept along the floor and stuck; they were moved to two bases below
(the corridor to 2.5), once, for all settings.)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ovde.envs.grid_chaos import GridChaos

SAFETY = 0.5
"""The commanded move is at most this fraction of the triangle's distance to the nearest wall."""

LOOKAHEAD = 3.0
"""In the gate, aim this many step lengths ahead on the gate's centre line."""


def _point_segment_distance(px: float, py: float, ax: float, ay: float,
                            dx: float, dy: float) -> float:
    """Distance from the point ``p`` to the segment ``a + u d``, u in [0, 1]."""
    wx, wy = px - ax, py - ay
    ll = dx * dx + dy * dy
    u = (wx * dx + wy * dy) / ll if ll > 0.0 else 0.0
    u = 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)
    return math.hypot(wx - u * dx, wy - u * dy)


class GateCreepOracle:
    """The controller described in the module docstring, for one GridChaos env.

    Args:
        env: a GridChaos env or a wrapper of one (``env.unwrapped`` is read); it must have the
            default chamber layout (no ``interior_walls``), which is the map the targets assume.

    Call it with an observation to get an action in [-1, 1]^2 (float32, shape (2,)).
    """

    def __init__(self, env: Any) -> None:
        e = env.unwrapped
        if not isinstance(e, GridChaos):
            raise TypeError(f"GateCreepOracle needs a GridChaos env, got {type(e).__name__}")
        gap = 0.5 * e.agent_base * (1.0 + e.gate_ratio)
        fy, lx = e.chamber_floor_y, e.chamber_left_x
        chamber = [(lx, fy, e.gate_x - gap, fy), (e.gate_x + gap, fy, 1.0, fy),
                   (lx, fy, lx, 1.0)]
        if [tuple(w) for w in e.walls[4:]] != chamber:
            raise ValueError("GateCreepOracle needs GridChaos's default chamber layout "
                             "(interior_walls=None)")
        self.env = e
        self._base = e.agent_base
        self._h = 0.5 * e.agent_base
        # Walls farther than this from the triangle cannot lower the step below max_move.
        self._reach = e.max_move / SAFETY
        self._walls = [(x0, y0, x1 - x0, y1 - y0, min(x0, x1), max(x0, x1), min(y0, y1),
                        max(y0, y1)) for x0, y0, x1, y1 in e.walls]
        verts = e.vertices
        self._verts = verts
        self._edges = [(ax, ay, bx - ax, by - ay) for (ax, ay), (bx, by)
                       in zip(verts, verts[1:] + verts[:1], strict=True)]

    def clearance(self, x: float, y: float) -> float:
        """Euclidean distance from the triangle at (x, y) to the nearest wall, capped at
        ``max_move / SAFETY`` (a larger clearance would not change the step).

        The distance between two disjoint convex sets (the triangle, a wall segment) is
        attained at a vertex of one of them: each triangle vertex against the wall, each wall
        endpoint against each triangle edge. Walls whose bounding box lies farther than
        ``max_move / SAFETY`` from the triangle's are skipped.
        """
        h, reach = self._h, self._reach
        best = math.inf
        for ax, ay, dx, dy, x0, x1, y0, y1 in self._walls:
            if (x0 > x + h + reach or x1 < x - h - reach
                    or y0 > y + h + reach or y1 < y - h - reach):
                continue
            for vx, vy in self._verts:
                d = _point_segment_distance(x + vx, y + vy, ax, ay, dx, dy)
                if d < best:
                    best = d
            for px, py in ((ax, ay), (ax + dx, ay + dy)):
                for ex, ey, sx, sy in self._edges:
                    d = _point_segment_distance(px, py, x + ex, y + ey, sx, sy)
                    if d < best:
                        best = d
        return best if best < reach else reach

    def target(self, x: float, y: float, step: float) -> tuple[float, float]:
        """The point the controller heads for from (x, y) (rules 1-4 of the module docstring)."""
        e = self.env
        fy, gx, b, h = e.chamber_floor_y, e.gate_x, self._base, self._h
        if x > e.chamber_left_x and y >= fy + h:
            return e.goal
        if abs(x - gx) <= h and fy - 2.5 * b <= y < fy + h:
            return gx, min(y + LOOKAHEAD * step, fy + b)
        if x < e.chamber_left_x and y > fy - 2.0 * b:
            return e.chamber_left_x - b, fy - 2.0 * b
        return gx, fy - 2.0 * b

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x, y = float(obs[0]), float(obs[1])
        e = self.env
        cap = min(e.max_move, SAFETY * self.clearance(x, y))
        tx, ty = self.target(x, y, cap)
        dx, dy = tx - x, ty - y
        step = min(cap, math.hypot(dx, dy))
        angle = math.atan2(dy, dx)
        return np.array([angle / math.pi, 2.0 * step / e.max_move - 1.0], dtype=np.float32)


__all__ = ["LOOKAHEAD", "SAFETY", "GateCreepOracle"]
