"""The ``ovde`` command line: ``ovde train ...``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from ovde.config import Config, ConfigError


def _train_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train one agent and write its metrics",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--algo", default="ovde_g", help="algorithm name (see `ovde.ALGORITHMS`)")
    p.add_argument("--env", default="ovde/GridChaos-v0", help="Gymnasium env id")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    p.add_argument("--total-steps", type=int, default=None,
                   help="environment steps (default: the config's)")
    p.add_argument("--run-dir", default=None, help="directory for metrics.csv")


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="ovde", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    _train_parser(sub)
    args = parser.parse_args(argv)
    try:
        if args.command == "train":
            from ovde.train import train

            cfg = Config(algo=args.algo, env_id=args.env, seed=args.seed)
            if args.total_steps is not None:
                cfg = cfg.with_overrides({"total_steps": args.total_steps})
            result = train(cfg, run_dir=args.run_dir)
            print(f"done: {result.env_steps} steps, final eval return "
                  f"{result.final_eval_return:.2f}")
    except ConfigError as exc:
        print(f"ovde: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
