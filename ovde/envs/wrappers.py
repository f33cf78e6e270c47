"""Wrappers that add the protocols ovde's callbacks read (docs/architecture.md)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym


class PositionObservation(gym.Wrapper[Any, Any, Any, Any]):
    """Declares which two observation entries are a 2-D position, and their bounds, so that
    ``ovde.callbacks.StateVisits`` (state-visit heatmaps) works for any env.

    Args:
        env: the env to wrap (unchanged otherwise).
        dims: the indices ``(i, j)`` of x and y in the observation.
        bounds: ``((x_low, x_high), (y_low, y_high))``; positions outside are counted in the
            nearest edge cell.
    """

    def __init__(self, env: gym.Env[Any, Any], dims: tuple[int, int] = (0, 1),
                 bounds: tuple[tuple[float, float], tuple[float, float]] = ((-1.0, 1.0),
                                                                            (-1.0, 1.0))
                 ) -> None:
        super().__init__(env)
        n = env.observation_space.shape[0] if env.observation_space.shape else 0
        if len(dims) != 2 or not all(0 <= int(d) < n for d in dims):
            raise ValueError(f"dims must be two indices into the observation of size {n}; "
                             f"got {dims!r}")
        (x0, x1), (y0, y1) = bounds
        if not (x0 < x1 and y0 < y1):
            raise ValueError(f"bounds must be ((x_low, x_high), (y_low, y_high)) with low < "
                             f"high; got {bounds!r}")
        self.position_dims = (int(dims[0]), int(dims[1]))
        self.position_bounds = ((float(x0), float(x1)), (float(y0), float(y1)))
