"""Render the GridChaos map for a few noise presets into docs/img/gridchaos_<preset>.png.

    .venv/bin/python benchmarks/render_gridchaos.py
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.image

from ovde.envs.grid_chaos import GridChaos

PRESETS = ("S", "A", "E", "F")


def main(out_dir: Path = Path(__file__).parent.parent / "docs" / "img") -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    for preset in PRESETS:
        env = GridChaos(noise=preset, render_mode="rgb_array", render_size=400)
        env.reset(seed=0)
        img = env.render()
        assert img is not None
        path = out_dir / f"gridchaos_{preset}.png"
        matplotlib.image.imsave(path, img)
        print(path)


if __name__ == "__main__":
    main()
