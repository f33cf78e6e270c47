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
    "E": {"dsac": ("0.00 ± 0.00", "1250+"), "ovde": ("20.20 ± 39.90", "185"),
          "doac": ("14.60 ± 29.20", "1118")},
}


def _paper_cell(row: str, name: str) -> str:
    key = "ovde" if name.startswith("ovde") else name
    if key not in TABLE5[row]:
        return ""
    ret, frg = TABLE5[row][key]
    cell = f"{ret}, FRG {frg}"
    return cell if name in ("dsac", "doac", "ovde_g") else f"(OVDE's: {cell})"


def _survival_cell(r: dict[str, str]) -> str:
    km = r["km_median"]
    median = f"{r['followup']}+" if km in ("", "inf") or math.isinf(float(km)) \
        else str(int(float(km)))
    return f"{r['succeeded']}/{r['seeds']}, {r['frg']}, {median}"


def table5_rows(tables: Path, row: str) -> str:
    """The markdown table of one study's ``tables/`` folder beside Table 5's row ``row``."""
    if row not in TABLE5:
        raise ValueError(f"row must be one of {sorted(TABLE5)}, got {row!r}")
    results = list(csv.DictReader((tables / "results.csv").open()))
    survival = list(csv.DictReader((tables / "survival.csv").open()))
    if len({r["setting"] for r in results}) != 1:
        raise ValueError(f"{tables}: expected one setting, got "
                         f"{sorted({r['setting'] for r in results})}")
    lines = [
        "| algorithm | seeds | last-100-epoch return: mean +- std/2 (+- std; pop. std) | "
        "evaluation: "
        "succeeded, FRG, KM median | training: succeeded, FRG, KM median | paper "
        f"(Table 5, row {row}) |",
        "|---|---:|---|---|---|---|",
    ]
    for r in results:
        name = r["algorithm"].split(" ")[0]
        kinds = {s["kind"]: s for s in survival
                 if s["algorithm"] == r["algorithm"] and s["setting"] == r["setting"]}
        if r.get("spread", "std") != "std":
            raise ValueError(f"{tables}: results.csv has spread {r['spread']!r}; this table "
                             "needs ovde table's default, std")
        sd = float(r["return_spread"]) if r["return_spread"] else math.nan
        pop = float(np.std([float(x) for x in r["seed_scores"].split(";")], ddof=0))
        spread = "" if math.isnan(sd) else f" +- {sd / 2:.2f} (+- {sd:.2f}; pop. {pop:.2f})"
        lines.append(f"| {name} | {r['seeds']} | {float(r['return_mean']):.2f}{spread} | "
                     f"{_survival_cell(kinds['evaluation'])} | "
                     f"{_survival_cell(kinds['training'])} | {_paper_cell(row, name)} |")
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
    sys.stdout.write(table5_rows(tables, args.row))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
