"""``ovde table SWEEP``: the paper's results table, IQM and probability of improvement of
the runs below a sweep directory, and where the env reports the goal (GridChaos) first
success as a time-to-event (Kaplan-Meier, log-rank) (docs/experiments.md).

Nothing heavy is imported at module level: numpy, rliable and pandas are imported in
``main``, so that ``ovde --help`` stays fast.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

FORMATS = ("md", "csv", "tex")

_EPILOG = """\
examples:
  ovde table runs/table5                      # Markdown on stdout, all files in ./tables/table5
  ovde table runs/table3 --metric last8pct --spread half-std --out results/ --format md,tex

files written to --out: results.md, results.csv, results.tex (the --format ones), iqm.md,
iqm.csv, pi.md, pi.csv; separation.md, separation.csv where a setting has two or more
algorithms (when one learning curve separates from another, Fig. 4b); where an env reports the
goal (GridChaos) also survival.md, survival.csv (first success as a time-to-event) and, where
a setting has two or more algorithms, logrank.md, logrank.csv. A run directory
is any folder holding config.yaml and metrics.csv, at any depth below SWEEP.
docs/experiments.md explains every column.
"""


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "table", help="the results table, IQM and probability of improvement of a sweep",
        description="Per setting and algorithm: the average evaluation return over the last "
                    "epochs with its spread across seeds, the seeds, the FRG epoch; IQM with "
                    "95% stratified-bootstrap intervals and the probability of improvement "
                    "between algorithms (rliable); where the env reports the goal, the "
                    "Kaplan-Meier median first-success epoch, the share of seeds that "
                    "succeeded and log-rank tests between algorithms (scipy).",
        epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    from ovde.commands import add_study_args

    add_study_args(p)
    p.add_argument("--out", default=None, metavar="DIR",
                   help="where the files go (default: tables/<SWEEP's name> in the current "
                        "directory; the sweep directory is left as it is)")
    p.add_argument("--format", default="md,csv,tex", metavar="LIST",
                   help="comma-separated formats of the results table: md, csv, tex "
                        "(default: md,csv,tex; IQM and PI are always md and csv)")
    p.add_argument("--metric", default=None, metavar="M",
                   help="last100: mean over the last --last epochs (Tables 5, 6); last8pct: "
                        "over the last ceil(8%% of the epochs), at most --last (Table 3) "
                        "(default: last100 on GridChaos, last8pct on every other env)")
    p.add_argument("--last", type=int, default=100, metavar="N",
                   help="the window of last100 and the cap of last8pct, in epochs; a run with "
                        "fewer epochs is averaged over all of them (default: 100)")
    p.add_argument("--spread", default="std", metavar="S",
                   help="spread across seeds: std (sample standard deviation, ddof=1), "
                        "half-std (half of it, as the paper's captions say), pop-std "
                        "(ddof=0, what Table 5's numbers are), sem (std / sqrt(seeds)) "
                        "(default: std)")
    p.add_argument("--smooth", type=int, default=10, metavar="K",
                   help="the separation table's curves: a trailing moving average over K "
                        "epochs, as ovde plot --kind curves (default: 10; 1: none)")
    p.add_argument("--reps", type=int, default=2000, metavar="R",
                   help="bootstrap replications of the IQM and PI intervals (default: 2000)")
    p.add_argument("--seed", type=int, default=0, metavar="S",
                   help="seed of the bootstrap's random generator (default: 0)")


CONDITIONAL = tuple(f"{name}.{ext}" for name in ("iqm", "pi", "separation", "survival",
                                                 "logrank") for ext in ("md", "csv"))
"""Tables written only where the study (or rliable, scipy) allows: one left in --out by an
earlier run that this run does not write is removed, so that no stale table sits beside
fresh ones. (results.* follow --format, the user's choice, and are never removed.)"""


def main(args: argparse.Namespace) -> int:
    from ovde.analysis import collect, tables
    from ovde.config import ConfigError

    formats = [f.strip() for f in args.format.split(",") if f.strip()]
    for f in formats or [""]:
        tables.check_choice("--format", f, FORMATS)
    if args.metric is not None:
        tables.check_choice("--metric", args.metric, tables.METRICS)
    tables.check_choice("--spread", args.spread, tables.SPREADS)
    from ovde.analysis import figures, separation

    figures.moving_average([], args.smooth)  # type: ignore[arg-type]  # checks --smooth first
    from ovde.commands import study_args

    algos, seeds = study_args(args.sweep, args.out, args.algos, args.seeds)
    study = collect.load_study(args.sweep, finished_only=args.finished_only, algos=algos,
                               seeds=seeds)
    rows = tables.results(study, args.metric, args.last, args.spread)
    text = {"results.md": tables.results_markdown(rows, args.spread, args.last),
            "results.csv": tables.results_csv(rows, study, args.spread),
            "results.tex": tables.results_latex(rows, args.spread, args.last)}
    text = {k: v for k, v in text.items() if k.rsplit(".", 1)[1] in formats}
    missing = ""
    try:
        iqm = tables.iqm(rows, args.reps, args.seed)
        pi = tables.probability_of_improvement(rows, args.reps, args.seed)
        text.update({"iqm.md": tables.iqm_markdown(iqm, args.reps, args.seed),
                     "iqm.csv": tables.iqm_csv(iqm),
                     "pi.md": tables.pi_markdown(pi, args.reps, args.seed),
                     "pi.csv": tables.pi_csv(pi)})
    except ImportError as exc:  # the results table needs only numpy; IQM and PI rliable
        missing = f"IQM and PI left out: they need rliable ({exc}); pip install 'ovde[analysis]'"
    sep = separation.separation(study, args.smooth)
    if sep:  # only where a setting has two or more algorithms
        text.update({"separation.md": separation.separation_markdown(sep),
                     "separation.csv": separation.separation_csv(sep)})
    no_scipy = ""
    try:
        from ovde.analysis import survival

        surv = survival.survival(study)
        if surv:  # only where an env reports the goal (GridChaos)
            pairs = survival.logrank_pairs(surv)
            text.update({"survival.md": survival.survival_markdown(surv),
                         "survival.csv": survival.survival_csv(surv)})
            if pairs:  # only where a setting has two or more algorithms
                text.update({"logrank.md": survival.logrank_markdown(pairs),
                             "logrank.csv": survival.logrank_csv(pairs)})
    except ImportError as exc:  # scipy >= 1.11: stats.ecdf, stats.logrank
        no_scipy = (f"survival tables left out: they need scipy >= 1.11 ({exc}); pip install "
                    "'ovde[analysis]'")
    out = (Path(args.out) if args.out is not None  # never into the sweep's own directory
           else Path("tables", Path(args.sweep[0]).resolve().name))
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: exists and is not a directory")
    from ovde.commands import writes_to

    with writes_to(out, args.out is not None):
        out.mkdir(parents=True, exist_ok=True)
        for name, content in text.items():
            (out / name).write_text(content)
        stale = [name for name in CONDITIONAL if name not in text and (out / name).is_file()]
        for name in stale:
            (out / name).unlink()
    print(tables.results_markdown(rows, args.spread, args.last))
    if "pi.md" in text:
        print(text["iqm.md"])
        print(text["pi.md"], end="")
    else:
        print(f"ovde: note: {missing}", file=sys.stderr)
    if "survival.md" in text:
        if "pi.md" in text:
            print()
        print(text["survival.md"], end="")
        if "logrank.md" in text:
            print()
            print(text["logrank.md"], end="")
    if no_scipy:
        print(f"ovde: note: {no_scipy}", file=sys.stderr)
    for note in study.notes:
        print(f"ovde: note: {note}", file=sys.stderr)
    for path in study.skipped:
        print(f"ovde: note: {path} has no finished epoch yet; left out", file=sys.stderr)
    if stale:
        print(f"ovde: note: removed {', '.join(stale)} from {out}: an earlier run wrote them, "
              "and this study gives none", file=sys.stderr)
    print(f"ovde: wrote {', '.join(text)} to {out} ({len(study.runs)} runs)", file=sys.stderr)
    return 0
