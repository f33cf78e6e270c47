"""``ovde eval RUN_DIR``: play a trained run's deterministic policy for a few episodes, print a
table of the returns, optionally write a video (docs/use.md; RL Zoo's ``enjoy``).

Nothing heavy is imported at module level: torch and imageio are imported in ``main``.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

_EPILOG = """\
examples:
  ovde eval runs/quickstart                             # 10 episodes of the newest checkpoint
  ovde eval runs/gc --episodes 50 --checkpoint 134900   # a kept checkpoint
  ovde eval runs/gc --env-kwargs noise=A max_steps=200  # the same agent under other noise
  ovde eval runs/quickstart --video quickstart.mp4      # also a video of the first episode

prints one table (episodes, mean, std, min and max of the returns, mean length, and the goal
rate where the env reports one, as GridChaos does). The same from Python:
ovde.load(run_dir).evaluate(episodes, seed, env_kwargs=..., video=...).
"""


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "eval", help="play a trained run's policy: a table of returns, optionally a video",
        description="Play the deterministic policy tanh(mu_T) of a run's checkpoint on its env "
                    "for some episodes and print the returns' mean, std, min and max.",
        epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run directory (ovde train --run-dir)")
    p.add_argument("--episodes", type=int, default=10, metavar="N",
                   help="episodes to play (default: 10)")
    p.add_argument("--checkpoint", type=int, default=None, metavar="STEP",
                   help="the checkpoint written at this env step: the newest or a kept one "
                        "(default: the newest)")
    p.add_argument("--seed", type=int, default=0, metavar="S",
                   help="seed of the env's first reset; the later episodes follow from it "
                        "(default: 0)")
    p.add_argument("--env-kwargs", nargs="+", default=[], metavar="KEY=VALUE",
                   help="env arguments over the run's own (values parsed as YAML scalars), "
                        "e.g. noise=A max_steps=200")
    p.add_argument("--stochastic", action="store_true",
                   help="sample actions from pi_T instead of playing tanh(mu_T)")
    p.add_argument("--video", default=None, metavar="FILE",
                   help="write a video (.mp4 or .gif) of the first --video-episodes episodes, "
                        "one frame per env step")
    p.add_argument("--video-episodes", type=int, default=1, metavar="K",
                   help="episodes in the video (default: 1)")


def parse_env_kwargs(items: list[str]) -> dict[str, Any]:
    """``["noise=A", "max_steps=200"]`` -> ``{"noise": "A", "max_steps": 200}`` (YAML scalars);
    ConfigError for an item without ``=``."""
    import yaml

    from ovde.config import ConfigError

    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--env-kwargs {item!r}: expected KEY=VALUE")
        try:
            out[key.strip()] = yaml.safe_load(raw)
        except yaml.YAMLError:
            out[key.strip()] = raw
    return out


def _fmt(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{x:.2f}"


def format_table(summary: dict[str, float]) -> str:
    """The one-row Markdown table ``ovde eval`` prints."""
    cols = ["episodes", "mean", "std", "min", "max", "mean length"]
    vals = [str(int(summary["episodes"])), *(_fmt(summary[k]) for k in
                                             ("mean", "std", "min", "max", "mean_length"))]
    if math.isfinite(summary["goal_rate"]):
        cols.append("goal rate")
        vals.append(f"{summary['goal_rate']:.2f}")
    return (f"| {' | '.join(cols)} |\n|{'|'.join('---:' for _ in cols)}|\n"
            f"| {' | '.join(vals)} |")


def offscreen_gl_default() -> None:
    """Without a display (no DISPLAY or WAYLAND_DISPLAY) and no ``MUJOCO_GL`` of the user's,
    have MuJoCo render offscreen through EGL (its default, GLFW, needs a window system). Set
    before MuJoCo is imported: it reads the variable once."""
    import os

    if "MUJOCO_GL" not in os.environ and not (os.environ.get("DISPLAY")
                                              or os.environ.get("WAYLAND_DISPLAY")):
        os.environ["MUJOCO_GL"] = "egl"


def main(args: argparse.Namespace) -> int:
    import ovde
    from ovde.config import ConfigError

    if args.episodes < 1:
        raise ConfigError(f"--episodes {args.episodes}: must be >= 1")
    if args.video_episodes < 1:
        raise ConfigError(f"--video-episodes {args.video_episodes}: must be >= 1")
    env_kwargs = parse_env_kwargs(args.env_kwargs)
    if args.video is not None:
        offscreen_gl_default()
    agent = ovde.load(args.run_dir, checkpoint=args.checkpoint)
    c = agent.config
    kind = "stochastic" if args.stochastic else "deterministic"
    print(f"{Path(args.run_dir)}: {c.algo} on {c.env_id}, seed {c.seed}, env step {agent.step} "
          f"(epoch {agent.epoch}); {args.episodes} {kind} episode"
          f"{'s' if args.episodes != 1 else ''} from seed {args.seed}"
          + (f", env_kwargs {env_kwargs}" if env_kwargs else ""))
    try:
        result = agent.evaluate(args.episodes, seed=args.seed, env_kwargs=env_kwargs,
                                deterministic=not args.stochastic, video=args.video,
                                video_episodes=args.video_episodes, progress=True)
    except ConfigError:
        # A GL context that failed to start also fails in its destructor at exit (MuJoCo's,
        # Gymnasium's viewer): keep the one-line error the only output.
        sys.unraisablehook = lambda _: None
        raise
    print(format_table(result.summary()))
    if result.video is not None:
        frames = int(result.lengths[:min(args.video_episodes, args.episodes)].sum())
        print(f"ovde: wrote {result.video} ({frames} frames)", file=sys.stderr)
    return 0
