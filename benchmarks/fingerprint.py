"""Fingerprint of short fixed-seed runs, to show that a speed change changes no numbers.

    .venv/bin/python benchmarks/fingerprint.py --out /tmp/before.json   # on the old code
    .venv/bin/python benchmarks/fingerprint.py --out /tmp/after.json    # on the new code
    .venv/bin/python benchmarks/fingerprint.py --compare /tmp/before.json /tmp/after.json

Every algorithm on GridChaos and Hopper-v5: 2 epochs of 700 steps (500 uniform warm-up steps,
64x64 networks, batch 64, one evaluation episode per epoch), seed 0. The fingerprint is every
metrics column but wall_s, plus the sum of the actor's weights. ``--compare`` prints, per run,
"identical" or the largest relative difference and the column it is in; exit 1 if any differ.
A column only the second file has (a newly recorded metric) is listed, not counted as a
difference; one only the first has is a difference.

``--set KEY=VALUE`` (repeatable) runs every configuration with that setting, e.g. the
compiled update against the eager one on the same code (docs/benchmarks.md):

    .venv/bin/python benchmarks/fingerprint.py --algos dsac sac ovde_g --out /tmp/eager.json
    .venv/bin/python benchmarks/fingerprint.py --algos dsac sac ovde_g --out /tmp/compiled.json \
        --set update_path=compiled
    .venv/bin/python benchmarks/fingerprint.py --compare /tmp/eager.json /tmp/compiled.json
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from pathlib import Path

ENVS = ("ovde/GridChaos-v0", "Hopper-v5")


def fingerprint(algos: list[str] | None = None,
                settings: list[str] | None = None) -> dict[str, dict[str, float]]:
    import torch

    from ovde import Config
    from ovde.registry import ALGORITHMS
    from ovde.trainer import Trainer

    out: dict[str, dict[str, float]] = {}
    for algo in sorted(algos or ALGORITHMS):
        for env in ENVS:
            cfg = Config(algo=algo, env_id=env, total_steps=1400, steps_per_epoch=700,
                         learning_starts=500, eval_episodes=1, buffer_size=2000,
                         hidden_sizes=(64, 64), batch_size=64)
            if settings:
                cfg = cfg.with_overrides(list(settings)).validate()
            tr = Trainer(cfg)
            row: dict[str, float] = {}
            for epoch in range(2):
                metrics = tr.run_epoch()
                assert metrics is not None
                row.update({f"{k}@{epoch + 1}": v for k, v in metrics.items() if k != "wall_s"})
            with torch.no_grad():
                row["actor_weight_sum"] = float(sum(p.double().sum()
                                                    for p in tr.learner.actor.parameters()))
            tr.close()
            out[f"{algo} | {env}"] = row
    return out


def compare(a: dict[str, dict[str, float]], b: dict[str, dict[str, float]]) -> bool:
    same = True
    for run in sorted(set(a) | set(b)):
        if run not in a or run not in b:
            print(f"{run}: only in {'the first' if run in a else 'the second'} file")
            same = False
            continue
        worst, where = 0.0, ""
        new = sorted(set(b[run]) - set(a[run]))
        for k in sorted(a[run]):
            x, y = a[run].get(k, math.nan), b[run].get(k, math.nan)
            if x == y or (math.isnan(x) and math.isnan(y)):
                continue
            rel = abs(x - y) / max(abs(x), abs(y), 1e-300) if math.isfinite(x - y) else math.inf
            if rel > worst or not where:
                worst, where = rel, k
        if where:
            same = False
            print(f"{run}: differs, largest relative difference {worst:.1e} in {where}")
        else:
            print(f"{run}: identical" + (f" (new columns: {', '.join(new)})" if new else ""))
    return same


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--out", type=Path)
    g.add_argument("--compare", type=Path, nargs=2, metavar=("A", "B"))
    p.add_argument("--algos", nargs="+", help="these algorithms only (default: every one)")
    p.add_argument("--set", dest="settings", action="append", default=[], metavar="KEY=VALUE",
                   help="a setting for every run (repeatable), e.g. update_path=compiled")
    args = p.parse_args(argv)
    if args.compare:
        missing = [str(f) for f in args.compare if not f.is_file()]
        if missing:
            p.error(f"--compare: no such file: {', '.join(missing)}")
        a, b = (json.loads(f.read_text()) for f in args.compare)
        return 0 if compare(a, b) else 1
    warnings.filterwarnings("ignore")
    from ovde import ConfigError
    from ovde.registry import ALGORITHMS

    bad = [a for a in args.algos or () if a not in ALGORITHMS]
    if bad:
        p.error(f"--algos {' '.join(bad)}: unknown; choose from {', '.join(sorted(ALGORITHMS))}")
    try:
        result = fingerprint(args.algos, args.settings)
    except ConfigError as exc:
        p.error(f"--set: {exc}")
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
