"""One noisy MuJoCo row of a study, beside Table 3's, as a markdown table.

    .venv/bin/python studies/table3_rows.py studies/noisy_ant

Reads the study's ``tables/results.csv``, ``tables/iqm.csv`` and ``tables/pi.csv`` (what
``ovde table`` wrote; ``bash studies/report.sh STUDY`` regenerates them) and prints, per
algorithm: the seeds, Table 3's metric (the mean evaluation return of the last 8% of the
training epochs, at most 100) as mean +- the tables' spread over seeds (``ovde table``'s
default: the sample std, ddof=1; Table 3 reports "the averaged performance and standard
deviation of 5 runs"), the IQM with its 95%
stratified-bootstrap interval, the probabilities of improvement P(OVDE_G > it) and
P(OVDE_Q > it) with their intervals, and Table 3's number for the task (Liu et al., AAAI
2024; at the paper's epochs, which may differ from the study's). docs/reproduction.md holds
these tables verbatim, and tests/test_table3_rows.py checks that they equal this script's
output on the committed tables. Pure function of the three files.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

# Table 3 (Liu et al., AAAI 2024), noisy rows: (epochs, {algorithm: "mean ± std"}), the same
# for our v0 and v1 readings of the noise (docs/envs.md, "Who pays for the noise").
TABLE3: dict[str, tuple[int, dict[str, str]]] = {
    "ovde/NoisyAnt-v0": (2500, {"sac": "261.5 ± 57.6", "dsac": "416.38 ± 42.16",
                                "doac": "337.39 ± 11.96", "ovde_g": "492.54 ± 50.44",
                                "ovde_q": "450.34 ± 58.42"}),
    "ovde/NoisyHalfCheetah-v0": (1250, {"sac": "351.91 ± 6.68", "dsac": "431.39 ± 35.68",
                                        "doac": "417.47 ± 39.62", "ovde_g": "445.28 ± 37.52",
                                        "ovde_q": "429.63 ± 34.45"}),
    "ovde/NoisyHopper-v0": (1250, {"sac": "207.06 ± 19.49", "dsac": "244.53 ± 4.71",
                                   "doac": "242.74 ± 7.87", "ovde_g": "252.09 ± 7.82",
                                   "ovde_q": "237.68 ± 13.11"}),
    "ovde/NoisyPusher-v0": (1250, {"sac": "-46.92 ± 12.12", "dsac": "-25.31 ± 2.46",
                                   "doac": "-39.13 ± 9.06", "ovde_g": "-23.41 ± 0.69",
                                   "ovde_q": "-28.51 ± 4.53"}),
}
TABLE3.update({k.replace("-v0", "-v1"): v for k, v in list(TABLE3.items())})  # both readings
ORDER = ("sac", "dsac", "doac", "ovde_g", "ovde_q")
SPREAD_LABEL = {"std": "std", "half-std": "half std", "pop-std": "pop. std", "sem": "sem"}
OVDE = ("ovde_g", "ovde_q")


def _rows(path: Path) -> list[dict[str, str]]:
    if not path.is_file():
        raise SystemExit(f"{path}: not found; run `bash studies/report.sh STUDY` first")
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _p(pi: list[dict[str, str]], setting: str, x: str, y: str) -> str:
    """P(x > y) [low, high] from pi.csv, which holds each unordered pair once."""
    for r in pi:
        if r["setting"] != setting:
            continue
        p, lo, hi = float(r["p_x_gt_y"]), float(r["ci_low"]), float(r["ci_high"])
        if (r["x"], r["y"]) == (x, y):
            return f"{p:.2f} [{lo:.2f}, {hi:.2f}]"
        if (r["x"], r["y"]) == (y, x):
            return f"{1 - p:.2f} [{1 - hi:.2f}, {1 - lo:.2f}]"
    return ""


def table3_rows(tables: Path) -> str:
    """The markdown table for every setting of a study's tables (one block per setting)."""
    results = _rows(tables / "results.csv")
    iqm = {(r["setting"], r["algorithm"]): r for r in _rows(tables / "iqm.csv")}
    pi = _rows(tables / "pi.csv")
    blocks = []
    for setting in dict.fromkeys(r["setting"] for r in results):
        rows = [r for r in results if r["setting"] == setting]
        env_id = rows[0]["env_id"]
        epochs, paper = TABLE3.get(env_id, (0, {}))
        algos = {r["algorithm"] for r in rows}
        ovde = [a for a in OVDE if a in algos]
        lo, hi = (min(int(r["epochs_min"]) for r in rows), max(int(r["epochs_max"]) for r in rows))
        window = str(hi) if lo == hi else f"{lo}-{hi}"
        spreads = {r["spread"] for r in rows}
        label = SPREAD_LABEL.get(spreads.pop(), "spread") if len(spreads) == 1 else "spread"
        lines = [f"`{setting}`: the mean evaluation return of the last {window} "
                 f"epochs of each run ({rows[0]['metric']}), over seeds:", "",
                 f"| algorithm | seeds | mean ± {label} | IQM [95% CI] | "
                 + "".join(f"P({a.upper()} > it) [95% CI] | " for a in ovde)
                 + (f"paper (Table 3, {epochs} epochs) |" if paper else "paper |"),
                 "|---|---:|---:|---:|" + "---:|" * len(ovde) + "---|"]
        rank = {a: i for i, a in enumerate(ORDER)}
        for r in sorted(rows, key=lambda r: (rank.get(r["algorithm"], len(ORDER)), r["algorithm"])):
            a = r["algorithm"]
            sd = f" ± {float(r['return_spread']):.2f}" if r["return_spread"] else ""
            q = iqm.get((setting, a))
            iq = (f"{float(q['iqm']):.2f} [{float(q['ci_low']):.2f}, {float(q['ci_high']):.2f}]"
                  if q else "")
            ps = "".join(f"{'' if o == a else _p(pi, setting, o, a)} | " for o in ovde)
            lines.append(f"| {a.upper()} | {r['seeds']} | {float(r['return_mean']):.2f}{sd} | "
                         f"{iq} | {ps}{paper.get(a, '')} |")
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study", type=Path, help="a study directory with tables/ (ovde table's output)")
    args = ap.parse_args(argv)
    print(table3_rows(args.study / "tables"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
