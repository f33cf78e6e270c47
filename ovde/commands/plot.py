"""``ovde plot SWEEP --kind curves|sensitivity|runtime|visits|frg``: the paper's figures from the
runs below a sweep directory (docs/experiments.md, docs/inspect.md).

Nothing heavy is imported at module level: numpy and matplotlib are imported in ``main``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

KINDS = ("curves", "sensitivity", "runtime", "visits", "frg")

_EPILOG = """\
examples:
  ovde plot runs/table5 --kind curves --smooth 20        # Figs. 4a-b, 8, 9, 11
  ovde plot runs/fig4c --kind sensitivity                # Figs. 4c, 10 (the key that varies)
  ovde plot runs/fig6 --kind runtime --out figures/      # Fig. 6
  ovde plot runs/fig7 --kind visits --from 100000 --to 135000   # Fig. 7a-c
  ovde plot runs/table5 --kind frg                       # Kaplan-Meier curves of first success
  ovde plot runs/fig4c runs/table3 --algos ovde_g --seeds 0-2 --kind sensitivity --out f4c
                                  # a grid joined by a main study's ovde_g runs, seeds 0-2

writes <kind>.png and <kind>.pdf into --out (visits: also visits.csv). docs/experiments.md
explains each figure, docs/inspect.md the visit heatmaps.
"""


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "plot", help="learning curves, sensitivity, runtime or state-visit figures of a sweep",
        description="Draw one figure of the runs below SWEEP as PNG and PDF.",
        epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    from ovde.commands import add_study_args

    add_study_args(p)
    p.add_argument("--kind", required=True, metavar="K",
                   help="curves: mean evaluation return across seeds against the epoch with "
                        "a shaded spread; sensitivity: final return against a grid parameter "
                        "with error bars; runtime: wall time per env step relative to SAC; "
                        "visits: the runs' state-visit heatmaps side by side over one window "
                        "of env steps (Fig. 7a-c); frg: Kaplan-Meier curves of the first "
                        "epoch at which a run reached the goal (GridChaos), censoring marked +")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="where the files go (default: figures/<SWEEP's name> in the current "
                        "directory; the sweep directory is left as it is)")
    p.add_argument("--smooth", type=int, default=10, metavar="K",
                   help="curves: uniform trailing moving average over K epochs, 1 = none "
                        "(default: 10)")
    p.add_argument("--key", default=None, metavar="KEY",
                   help="sensitivity: the config key on the x axis, e.g. ovd.explore_step "
                        "(default: the one key that differs across the runs' settings); "
                        "curves: draw its values as lines in one panel instead of one panel "
                        "per value (default: none)")
    p.add_argument("--metric", default=None, metavar="M",
                   help="sensitivity: last100 or last8pct, as in ovde table (default: last100 "
                        "on GridChaos, last8pct on every other env)")
    p.add_argument("--last", type=int, default=100, metavar="N",
                   help="sensitivity: the window of last100 and the cap of last8pct "
                        "(default: 100)")
    p.add_argument("--from", dest="start", type=int, default=None, metavar="N",
                   help="visits: from after env step N, a multiple of the runs' visit_window "
                        "(default: 0)")
    p.add_argument("--to", dest="stop", type=int, default=None, metavar="M",
                   help="visits: up to env step M (default: the fewest steps any run "
                        "recorded)")
    p.add_argument("--spread", default="half-std", metavar="S",
                   help="shading and error bars: std (sample standard deviation, ddof=1), "
                        "half-std (half of it, as the paper's figure captions say), pop-std "
                        "(ddof=0) or sem (default: half-std)")


def main(args: argparse.Namespace) -> int:
    from ovde.analysis import collect, figures, tables

    tables.check_choice("--kind", args.kind, KINDS)
    tables.check_choice("--spread", args.spread, tables.SPREADS)
    if args.metric is not None:
        tables.check_choice("--metric", args.metric, tables.METRICS)
    if args.kind != "visits" and (args.start is not None or args.stop is not None):
        from ovde.config import ConfigError

        raise ConfigError("--from / --to: only for --kind visits")
    if args.last < 1:
        from ovde.config import ConfigError

        raise ConfigError(f"--last {args.last}: must be >= 1")
    figures.moving_average([], args.smooth)  # type: ignore[arg-type]  # checks --smooth before anything is read
    from ovde.commands import study_args

    algos, seeds = study_args(args.sweep, args.out, args.algos, args.seeds)
    study = collect.load_study(args.sweep, finished_only=args.finished_only, algos=algos,
                               seeds=seeds)
    out = (Path(args.out) if args.out is not None  # never into the sweep's own directory
           else Path("figures", Path(args.sweep[0]).resolve().name))
    if out.exists() and not out.is_dir():
        from ovde.config import ConfigError

        raise ConfigError(f"--out {out}: exists and is not a directory")
    from ovde.commands import writes_to

    with writes_to(out, args.out is not None):
        paths = figures.plot(study, args.kind, out, smooth=args.smooth, key=args.key,
                             metric=args.metric, last=args.last, spread_kind=args.spread,
                             start=args.start, stop=args.stop)
    for note in study.notes:
        print(f"ovde: note: {note}", file=sys.stderr)
    for path in study.skipped:
        print(f"ovde: note: {path} has no finished epoch yet; left out", file=sys.stderr)
    print(f"wrote {', '.join(str(p) for p in paths)} ({len(study.runs)} runs)")
    return 0
