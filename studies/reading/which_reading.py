"""The reading study's tables (docs/reproduction.md, "Which reading") from its committed files.

    .venv/bin/python studies/reading/which_reading.py

Reads the diagnostics.csv that ``studies/report.sh`` wrote for studies/reading/pendulum,
studies/reading/gridchaos_short and studies/reading/gridchaos_S_candidate (and study 3's
studies/noisy_idp for the paper's reading and DSAC on the pendulum), and the
shift_direction.csv that ``studies/shift_direction.py`` wrote from the runs' checkpoints;
writes studies/reading/which_reading.md: per setting, the mean over its seeds of each run's
numbers. A pure function of those files.
"""

from __future__ import annotations

import csv
import math
from collections import defaultdict
from pathlib import Path

from ovde.analysis.report import markdown_table

HERE = Path(__file__).resolve().parent
STUDIES = HERE.parent


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


def _mean(values: list[float]) -> float:
    vals = [v for v in values if math.isfinite(v)]
    return sum(vals) / len(vals) if vals else math.nan


def _f(v: float, digits: int = 3) -> str:
    return "-" if not math.isfinite(v) else f"{v:.{digits}g}"


def _by_setting(rows: list[dict[str, str]]) -> dict[str, list[dict[str, str]]]:
    out: dict[str, list[dict[str, str]]] = defaultdict(list)
    for r in rows:
        out[r["algo"]].append(r)
    return dict(out)


def _setting_of_run(run_id: str) -> str:
    parts = run_id.split("__")
    return " ".join([parts[0], *[p for p in parts[2:-1] if "=" in p]])


def pendulum_table() -> list[str]:
    groups = {**{k: v for k, v in _by_setting(_rows(STUDIES / "noisy_idp" / "diagnostics.csv"))
                 .items() if k in ("dsac", "ovde_g")},
              **_by_setting(_rows(HERE / "pendulum" / "diagnostics.csv"))}
    body = []
    for name, rs in groups.items():
        ret = [float(r["last8pct_return"]) for r in rs]
        mean = _mean(ret)
        std = (math.sqrt(sum((x - mean) ** 2 for x in ret) / (len(ret) - 1))
               if len(ret) > 1 else math.nan)
        label = {"dsac": "dsac (study 3)", "ovde_g": "ovde_g, paper reading (study 3)"}.get(
            name, name)
        body.append([label, str(len(rs)), f"{mean:.2f} ± {std:.2f}",
                     ", ".join(f"{x:.1f}" for x in ret),
                     _f(_mean([float(r.get("shift_std", "nan") or "nan") for r in rs])),
                     _f(_mean([float(r.get("shift_std_last10pct", "nan") or "nan")
                               for r in rs])),
                     _f(_mean([float(r["shift_norm"]) for r in rs])),
                     _f(_mean([float(r.get("frac_shift_over_0p1_std", "nan") or "nan")
                               for r in rs]))])
    return markdown_table(["setting", "seeds", "last 8% (mean ± std)", "per seed",
                           "shift_std", "shift_std, last 10%", "shift_norm (pre-tanh)",
                           "frac_shift_over_0p1_std"], body)


def gridchaos_table(study: str) -> list[str]:
    diag = _by_setting(_rows(HERE / study / "diagnostics.csv"))
    towards: dict[str, list[dict[str, str]]] = defaultdict(list)
    shift_csv = HERE / study / "shift_direction.csv"
    if shift_csv.exists():
        for r in _rows(shift_csv):
            if r["half"] == "x < 0":
                towards[_setting_of_run(r["run"])].append(r)
    body = []
    for name, rs in sorted(diag.items()):
        tw = towards.get(name, [])
        body.append([name, str(len(rs)),
                     _f(_mean([float(r["shift_std"]) for r in rs])),
                     _f(_mean([float(r["frac_shift_over_0p1_std"]) for r in rs])),
                     f"{100 * _mean([float(r['visits_x_pos']) for r in rs]):.2f}%",
                     f"{100 * _mean([float(r['visits_quadrant_1']) for r in rs]):.2f}%",
                     _f(_mean([float(r["sigma_epistemic"]) for r in rs])),
                     _f(_mean([float(r["share_towards_gate"]) for r in tw]), 2),
                     _f(_mean([float(r["towards_gate"]) for r in tw])),
                     _f(_mean([float(r["d_distance"]) for r in tw])),
                     _f(_mean([float(r["last8pct_return"]) for r in rs]))])
    return markdown_table(["setting", "seeds", "shift_std", "frac_shift_over_0p1_std",
                           "steps at x >= 0", "steps in Q1", "sigma_epistemic",
                           "left half: share shifted towards the gate",
                           "left half: shift's move towards the gate",
                           "left half: change of the move's length", "last 8% return"], body)


def main() -> int:
    lines = ["The reading study's tables (docs/reproduction.md, \"Which reading\"), made by "
             "`studies/reading/which_reading.py` from the studies' diagnostics.csv and "
             "shift_direction.csv. Means over each setting's seeds.", "",
             "## Noisy InvertedDoublePendulum (Table 3's metric)", "", *pendulum_table()]
    for study, title in (("gridchaos_short", "GridChaos S, 20,000 steps (studies 2 and 3)"),
                         ("gridchaos_S_candidate", "GridChaos S, 40,000 steps (study 4)")):
        if (HERE / study / "diagnostics.csv").exists():
            lines += ["", f"## {title}", "", *gridchaos_table(study)]
    (HERE / "which_reading.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
