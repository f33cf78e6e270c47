"""``ovde train``: one run from flags, a preset or a config file (docs/runs.md).

Settings are applied in this order, each over the one before, key by key: the Config
defaults, the ``--preset``, the ``--config`` file, the flags ``--algo --env --seed
--total-steps --device``, then every ``--set key=value`` in order. A source replaces only the
keys it gives (a config file holding only ``lr`` changes only ``lr``); ``env_kwargs``, the
env's arguments, is replaced whole by the source that gives it. ``config.yaml`` records the
result.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ovde.config import Config, ConfigError, merge_settings

if TYPE_CHECKING:
    from ovde.progress import Mode

_EPILOG = """\
examples:
  ovde train --preset quickstart --run-dir runs/quickstart
  ovde train --algo ovde_q --env ovde/GridChaos-v0 --preset paper-gridchaos --seed 1
  ovde train --algo dsac --env ovde/NoisyHopper-v1 --preset paper-noisy-mujoco --set ovd.beta=2.4
  ovde train --resume runs/quickstart        # continue a stopped run exactly
  ovde train --config runs/quickstart/config.yaml --run-dir runs/again   # rerun a run's config

presets:
{presets}

A run directory holds config.yaml, metrics.csv, checkpoints/, summary.json (at the end),
learning_curve.png, on GridChaos state_visits.png, and with --tensorboard tb/. See docs/runs.md.
"""


def _presets_text() -> str:
    from ovde.presets import describe, preset_names

    return "\n".join(f"  {n:<20s}{describe(n)}" for n in preset_names())


def add_parser(sub: Any) -> None:
    """Add ``ovde train`` to the subparsers ``sub``."""
    from ovde import ALGORITHMS

    p = sub.add_parser(
        "train", help="train one agent and write a run directory",
        description="Train one agent; write its config, metrics, checkpoints and summary.",
        epilog=_EPILOG.format(presets=_presets_text()),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--algo", default=None, metavar="A",
                   help=f"algorithm: {', '.join(sorted(ALGORITHMS))} (default: the preset's, "
                        "else ovde_g)")
    p.add_argument("--env", default=None, metavar="ID",
                   help="Gymnasium env id with a Box action space, e.g. ovde/GridChaos-v0, "
                        "ovde/NoisyHopper-v1, Hopper-v5 (default: the preset's, else "
                        "ovde/GridChaos-v0)")
    p.add_argument("--preset", default=None, metavar="NAME",
                   help="named settings applied over the defaults (listed below; default: "
                        "none)")
    p.add_argument("--config", default=None, metavar="FILE",
                   help="a config YAML, e.g. a run's config.yaml, applied after the preset "
                        "(default: none)")
    p.add_argument("--seed", type=int, default=None, metavar="S",
                   help="random seed of networks, replay, noise and envs (default: 0)")
    p.add_argument("--total-steps", type=int, default=None, metavar="N",
                   help="environment steps of training, > 0 (default: the preset's, else "
                        "100000)")
    p.add_argument("--run-dir", default=None, metavar="DIR",
                   help="new directory for the run; must not exist or be empty (default: "
                        "runs/<algo>_<env>_s<seed>_<date-time>)")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="KEY=VALUE",
                   help="override one Config field, e.g. --set ovd.beta=2.4 --set "
                        "hidden_sizes=[64,64]; repeatable, applied last (default: none)")
    p.add_argument("--tensorboard", action="store_true",
                   help="also write TensorBoard events to DIR/tb (needs the tensorboard "
                        "package; default: off)")
    p.add_argument("--resume", default=None, metavar="DIR",
                   help="continue the run in DIR exactly from its last checkpoint; takes no "
                        "settings flags (default: start a new run)")
    p.add_argument("--device", default=None, choices=["cpu", "cuda"],
                   help="where the networks and the replay buffer live (default: cpu)")
    p.add_argument("--quiet", action="store_true",
                   help="no progress output, only the final line and errors (default: a "
                        "progress bar on a terminal, a log line every 10 s otherwise)")


def build_config(args: argparse.Namespace) -> Config:
    """The run's config from the parsed flags (see the module docstring for the order)."""
    from ovde.config import read_config_settings
    from ovde.presets import load_preset

    data = Config().to_dict()
    data["env_id"] = "ovde/GridChaos-v0"  # the CLI's default env, as --help says
    if args.preset is not None:
        data = merge_settings(data, load_preset(args.preset))
    if args.config is not None:
        data = merge_settings(data, read_config_settings(args.config))
    cfg = Config.from_dict(data)
    flags = {"algo": args.algo, "env_id": args.env, "seed": args.seed,
             "total_steps": args.total_steps, "device": args.device}
    cfg = cfg.with_overrides({k: v for k, v in flags.items() if v is not None})
    if args.overrides:
        cfg = cfg.with_overrides(list(args.overrides))
    return cfg


def _default_run_dir(cfg: Config) -> Path:
    env = cfg.env_id.replace("/", "-")
    return Path("runs") / f"{cfg.algo}_{env}_s{cfg.seed}_{time.strftime('%Y%m%d-%H%M%S')}"


def main(args: argparse.Namespace) -> int:
    """Run ``ovde train`` with its parsed arguments; the exit code."""
    from ovde.errors import RunFinished
    from ovde.runs import train

    progress: Mode = "none" if args.quiet else "auto"
    if args.resume is not None:
        changed = [f for f, v in (("--algo", args.algo), ("--env", args.env),
                                  ("--preset", args.preset), ("--config", args.config),
                                  ("--seed", args.seed), ("--total-steps", args.total_steps),
                                  ("--run-dir", args.run_dir), ("--device", args.device))
                   if v is not None] + (["--set"] if args.overrides else [])
        if changed:
            raise ConfigError(f"--resume keeps the run's own settings; drop {', '.join(changed)}")
        try:
            result = train(None, args.resume, resume=True, tensorboard=args.tensorboard,
                           progress=progress, handle_signals=True)
        except RunFinished as exc:
            print(f"ovde: {exc}")
            return 0
    else:
        cfg = build_config(args)
        run_dir = Path(args.run_dir) if args.run_dir is not None else _default_run_dir(cfg)
        result = train(cfg, run_dir, tensorboard=args.tensorboard, progress=progress,
                       handle_signals=True)
    print(f"done: {result.env_steps} steps in {result.wall_s:.1f} s, final eval return "
          f"{result.final_eval_return:.2f}; run dir {result.run_dir}")
    return 0


