"""The explorer diagnostics and the exploration of a study's finished runs, per algorithm.

    .venv/bin/python studies/summarize.py studies/gridchaos_S

Reads every finished run directory below the study (config.yaml, metrics.csv, summary.json,
state_visits.npy) and writes STUDY/diagnostics.md and STUDY/diagnostics.csv: per run, the means
over the epochs after the warm-up (``learning_starts``) of the logged explorer diagnostics
(sigma_epistemic, sigma_aleatoric, phi, m, frac_m_negative, shift_norm; docs/runs.md) and of
sigma_aleatoric and shift_norm over the last tenth of the epochs, its Table 3 score (the mean
evaluation return over the last 8% of the training epochs, as ``ovde table``), the
first epoch a training episode reached the goal, and where the training steps went: the
fraction of state visits right of the map's centre (x >= 0) and in the first quadrant (the
goal's; nan for envs without state visits). Then the mean of each over the seeds of an
algorithm (of an algorithm and grid setting where the sweep had a grid: the run id's
``key=value`` parts, e.g. ``ovde_g explore_step=0.005``; the env is not part of the label, so
run it on one env's study). Pure function of the files.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path

import numpy as np

from ovde.analysis.report import fmt_cell, group_means, markdown_table, setting_of
from ovde.config import read_yaml_file
from ovde.scoring import last_fraction_mean, warmup_epochs

DIAG = ("sigma_epistemic", "sigma_aleatoric", "phi", "m", "frac_m_negative", "shift_norm",
        "shift_std", "frac_shift_over_0p1_std")
LAST = ("sigma_aleatoric", "shift_norm", "shift_std")


def run_row(run: Path) -> dict[str, object]:
    cfg = read_yaml_file(run / "config.yaml", str(run / "config.yaml"))
    summary = json.loads((run / "summary.json").read_text())
    with (run / "metrics.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    warm_epochs = warmup_epochs(cfg["learning_starts"], cfg["steps_per_epoch"])
    out: dict[str, object] = {"algo": setting_of(run, cfg["algo"]), "seed": cfg["seed"],
                              "epochs": len(rows),
                              "last8pct_return": last_fraction_mean(  # Table 3's score
                                  [float(r["eval_return_mean"]) for r in rows],
                                  warmup=warm_epochs),
                              "frg_train_epoch": summary.get("frg_train_epoch")}
    for k in DIAG:
        vals = [float(r[k]) for r in rows[warm_epochs:] if k in r]
        vals = [v for v in vals if math.isfinite(v)]
        out[k] = float(np.mean(vals)) if vals else math.nan
    for k in LAST:  # the last tenth of the epochs: where a growing value ends up
        vals = [float(r[k]) for r in rows[-max(1, len(rows) // 10):] if k in r]
        vals = [v for v in vals if math.isfinite(v)]
        out[f"{k}_last10pct"] = float(np.mean(vals)) if vals else math.nan
    visits = run / "state_visits.npy"
    if not visits.exists():  # an env without a 2-D position (the noisy MuJoCo tasks)
        out["visits_x_pos"] = out["visits_quadrant_1"] = math.nan
        return out
    counts = np.load(visits, allow_pickle=False).astype(np.float64)
    half = counts.shape[0] // 2  # counts[ix, iy] over [-1, 1]^2: ix >= half is x >= 0
    total = counts.sum()
    out["visits_x_pos"] = float(counts[half:, :].sum() / total)
    out["visits_quadrant_1"] = float(counts[half:, half:].sum() / total)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("study", type=Path)
    args = p.parse_args(argv)
    runs = sorted(d for d in args.study.rglob("summary.json"))
    if not runs:
        print(f"{args.study}: no finished runs", file=sys.stderr)
        return 2
    rows = [run_row(r.parent) for r in runs]
    last = [f"{k}_last10pct" for k in LAST]
    cols = ["algo", "seed", "epochs", "last8pct_return", "frg_train_epoch", *DIAG, *last,
            "visits_x_pos", "visits_quadrant_1"]
    with (args.study / "diagnostics.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({k: r[k] for k in cols})
    num = [*DIAG, *last, "visits_x_pos", "visits_quadrant_1"]
    groups = group_means(rows, lambda r: str(r["algo"]), num)
    lines = ["Per algorithm: the mean over its finished seeds of each run's mean after the "
             "warm-up (explorer diagnostics; nan where the explorer logs none) and of the "
             "fraction of its training steps' states with x >= 0 and in the first quadrant. "
             "Made by `studies/summarize.py` from the run files.", "",
             *markdown_table(["algorithm", "seeds", *num],
                             [[a, str(n), *cells] for a, n, cells in groups], right_from=1)]
    lines += ["", "Per run:", "",
              *markdown_table(cols, [[fmt_cell(r[k]) for k in cols] for r in rows])]
    (args.study / "diagnostics.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines[:4 + len(groups)]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
