"""One GridChaos row of a study at the paper's budget, beside Table 5's, as a markdown table.

    .venv/bin/python studies/table5_rows.py studies/gridchaos_E_1250 --row E

Reads the study's ``tables/results.csv`` and ``tables/survival.csv`` (what ``ovde table``
wrote; ``bash studies/report.sh STUDY`` regenerates them) and prints, per algorithm: the
seeds, the last-100-epoch return as mean +- half the std over seeds (ddof=1), the full std
and the population std (ddof=0): Table 5's caption says "half standard derivation", but its
numbers are population stds (docs/experiments.md, the spread); the evaluation and training
first success (seeds that succeeded, the paper's FRG: the earliest seed's epoch, and the
Kaplan-Meier median: N+ while fewer than half the seeds succeeded by the follow-up N); and
Table 5's numbers for the row. Epochs are ours,
the warm-up epochs included. docs/reproduction.md holds these tables verbatim, and
tests/test_table5_rows.py checks that they equal this script's output on the committed
tables. Pure function of the two files.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

import numpy as np

# Table 5 (Liu et al., AAAI 2024, App. E.3): last-100-epoch return "±" and FRG epoch.
TABLE5: dict[str, dict[str, tuple[str, str]]] = {
    "S": {"dsac": ("0.00 ± 0.00", "1250+"), "ovde": ("59.30 ± 48.42", "229"),
          "doac": ("3.02 ± 6.03", "1222")},
    "A": {"dsac": ("18.94 ± 37.87", "1161"), "ovde": ("58.99 ± 48.18", "180"),
          "doac": ("38.42 ± 47.08", "662")},
    "B": {"dsac": ("39.78 ± 48.72", "694"), "ovde": ("79.52 ± 39.77", "144"),
          "doac": ("18.71 ± 37.41", "846")},
    "C": {"dsac": ("0.05 ± 0.10", "1250+"), "ovde": ("39.64 ± 48.55", "180"),
          "doac": ("20.59 ± 39.66", "309")},
    "D": {"dsac": ("20.00 ± 40.00", "284"), "ovde": ("40.46 ± 48.61", "276"),
          "doac": ("39.99 ± 48.97", "321")},
    "E": {"dsac": ("0.00 ± 0.00", "1250+"), "ovde": ("20.20 ± 39.90", "185"),
          "doac": ("14.60 ± 29.20", "1118")},
}
# The algorithm of ours that stands for each of Table 5's columns; any other OVDE variant
# (ovde_q, ovde_g_full, ...) gets OVDE's numbers in parentheses.
COLUMN = {"dsac": "dsac", "doac": "doac", "ovde_g": "ovde"}


def _paper_cell(row: str, algo: str) -> str:
    if algo in COLUMN:
        ret, frg = TABLE5[row][COLUMN[algo]]
        return f"{ret}, FRG {frg}"
    if algo.startswith("ovde"):
        ret, frg = TABLE5[row]["ovde"]
        return f"(OVDE's: {ret}, FRG {frg})"
    return ""


def _survival_cell(r: dict[str, str]) -> str:
    km = r["km_median"]
    if km == "":
        median = "-"
    elif math.isinf(float(km)):
        median = f"{r['followup']}+"  # fewer than half the seeds succeeded by the follow-up
    else:
        median = str(int(float(km)))
    return f"{r['succeeded']}/{r['seeds']}, {r['frg']}, {median}"


def _pop_std(seed_scores: str) -> float:
    """ddof=0 over the finite per-seed scores (a blank is a nan score), as ``spread()``."""
    v = [float(x) for x in seed_scores.split(";") if x.strip() != ""]
    v = [x for x in v if math.isfinite(x)]
    return float(np.std(v, ddof=0)) if len(v) >= 2 else math.nan


def _read(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def table5_rows(tables: Path, row: str) -> str:
    """The markdown table of one study's ``tables/`` folder beside Table 5's row ``row``.

    Raises ValueError where the tables are not such a row: more than one setting, another
    noise than ``row``, a window other than the last 100 epochs, a spread other than
    ``std``, or an algorithm without its survival rows."""
    if row not in TABLE5:
        raise ValueError(f"row must be one of {sorted(TABLE5)}, got {row!r}")
    results = _read(tables / "results.csv")
    survival = _read(tables / "survival.csv")
    settings = sorted({r["setting"] for r in results})
    if len(settings) != 1:
        raise ValueError(f"{tables}: expected one setting, got {settings}")
    lines = [
        "| algorithm | seeds | last-100-epoch return: mean +- std/2 (+- std; pop. std) | "
        "evaluation: succeeded, FRG, KM median | training: succeeded, FRG, KM median | "
        f"paper (Table 5, row {row}) |",
        "|---|---:|---|---|---|---|",
    ]
    short = [r["algorithm"].split(" ")[0] for r in results]
    for r, algo in zip(results, short, strict=True):
        noise = r.get("env_kwargs.noise", "")
        if noise != row:
            raise ValueError(f"{tables}: the runs' noise is {noise!r}, not row {row!r}")
        if r["metric"] != "last100" or r["epochs_max"] != "100":
            raise ValueError(f"{tables}: results.csv averages {r['metric']} over up to "
                             f"{r['epochs_max']} epochs; Table 5's window is the last 100 "
                             "(ovde table's default on GridChaos)")
        if r["spread"] != "std":
            raise ValueError(f"{tables}: results.csv has spread {r['spread']!r}; this table "
                             "needs ovde table's default, std")
        kinds = {s["kind"]: s for s in survival
                 if s["algorithm"] == r["algorithm"] and s["setting"] == r["setting"]}
        if set(kinds) != {"evaluation", "training"}:
            raise ValueError(f"{tables}: survival.csv lacks the evaluation and training rows "
                             f"of {r['algorithm']!r}")
        # Two variants of one algorithm keep their whole labels, so no two rows read alike.
        name = algo if short.count(algo) == 1 else r["algorithm"]
        sd = float(r["return_spread"]) if r["return_spread"] else math.nan
        spread = "" if math.isnan(sd) else \
            f" +- {sd / 2:.2f} (+- {sd:.2f}; pop. {_pop_std(r['seed_scores']):.2f})"
        lines.append(f"| {name} | {r['seeds']} | {float(r['return_mean']):.2f}{spread} | "
                     f"{_survival_cell(kinds['evaluation'])} | "
                     f"{_survival_cell(kinds['training'])} | {_paper_cell(row, algo)} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("study", type=Path, help="a study folder with tables/ (ovde table's)")
    ap.add_argument("--row", required=True, choices=sorted(TABLE5), help="Table 5's row")
    args = ap.parse_args(argv)
    tables = args.study / "tables"
    for name in ("results.csv", "survival.csv"):
        if not (tables / name).is_file():
            ap.error(f"{tables / name} not found: run `bash studies/report.sh {args.study}`")
    try:
        sys.stdout.write(table5_rows(tables, args.row))
    except ValueError as e:
        ap.error(str(e))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
