"""studies/table3_rows.py: its formatting by hand, and docs/reproduction.md's noisy MuJoCo
tables equal its output on the committed tables."""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers import study_script, write_csv

ROOT = Path(__file__).resolve().parent.parent
SETTING = "ovde/NoisyAnt-v0 horizon=100"




def _result(algo: str, mean: str, sd: str, seeds: str) -> dict[str, str]:
    return {"setting": SETTING, "env_id": "ovde/NoisyAnt-v0", "algorithm": algo,
            "metric": "last8pct", "epochs_min": "100", "epochs_max": "100", "return_mean": mean,
            "return_spread": sd, "spread": "std", "seeds": seeds}


def test_rows_by_hand(tmp_path):
    mod = study_script("table3_rows")
    # Listed out of order: the table puts DSAC before OVDE_G (Table 3's column order).
    write_csv(tmp_path / "results.csv", [_result("ovde_g", "110.0", "5.0", "2"),
                                      _result("dsac", "100.0", "", "1")])
    write_csv(tmp_path / "iqm.csv", [
        {"setting": SETTING, "algorithm": "ovde_g", "seeds": "2", "iqm": "110",
         "ci_low": "105", "ci_high": "115"},
        {"setting": SETTING, "algorithm": "dsac", "seeds": "1", "iqm": "100",
         "ci_low": "100", "ci_high": "100"}])
    # pi.csv holds the pair once, as P(DSAC > OVDE_G) = 0.25 in [0, 0.5]; the table turns it
    # into P(OVDE_G > DSAC) = 0.75 in [0.5, 1].
    write_csv(tmp_path / "pi.csv", [{"setting": SETTING, "x": "dsac", "y": "ovde_g", "seeds_x": "1",
                                  "seeds_y": "2", "p_x_gt_y": "0.25", "ci_low": "0.0",
                                  "ci_high": "0.5"}])
    lines = mod.table3_rows(tmp_path).splitlines()
    assert lines[0] == (f"`{SETTING}`: the mean evaluation return of the last 100 epochs of "
                        "each run (last8pct), over seeds:")
    assert lines[2] == ("| algorithm | seeds | mean ± std | IQM [95% CI] | "
                        "P(OVDE_G > it) [95% CI] | paper (Table 3, 2500 epochs) |")
    # One seed has no spread: no "± 0.00".
    assert lines[4] == ("| DSAC | 1 | 100.00 | 100.00 [100.00, 100.00] | 0.75 [0.50, 1.00] | "
                        "416.38 ± 42.16 |")
    assert lines[5] == ("| OVDE_G | 2 | 110.00 ± 5.00 | 110.00 [105.00, 115.00] |  | "
                        "492.54 ± 50.44 |")
    assert len(lines) == 6


def test_a_study_without_tables_is_one_clear_error(tmp_path, capsys):
    mod = study_script("table3_rows")
    with pytest.raises(SystemExit, match="results.csv: not found; run `bash studies/report.sh"):
        mod.main([str(tmp_path)])


def test_docs_hold_the_committed_noisy_ant_table():
    mod = study_script("table3_rows")
    table = mod.table3_rows(ROOT / "studies" / "noisy_ant" / "tables")
    assert table in (ROOT / "docs" / "reproduction.md").read_text(), table


def test_docs_per_run_table_holds_each_committed_noisy_ant_run():
    """Each committed run's Table 3 metric is in its row of the per-run table."""
    import json

    doc = (ROOT / "docs" / "reproduction.md").read_text()
    runs = sorted((ROOT / "studies" / "noisy_ant" / "runs").glob("*/summary.json"))
    assert runs
    for f in runs:
        s = json.loads(f.read_text())
        row = (f"| {s['algo'].upper()} s{s['seed']} | {s['last_8pct_eval_return']:.2f} | "
               f"{s['wall_s']:.0f} s")
        assert row in doc, row


def test_the_header_names_the_tables_spread_and_window(tmp_path):
    mod = study_script("table3_rows")
    # ovde table --spread half-std, and one run shorter than the 100-epoch window.
    write_csv(tmp_path / "results.csv", [{**_result("dsac", "100.0", "2.0", "2"),
                                       "spread": "half-std", "epochs_min": "50"}])
    write_csv(tmp_path / "iqm.csv", [{"setting": SETTING, "algorithm": "dsac", "seeds": "2",
                                   "iqm": "100", "ci_low": "98", "ci_high": "102"}])
    write_csv(tmp_path / "pi.csv", [{"setting": "", "x": "", "y": "", "seeds_x": "", "seeds_y": "",
                                  "p_x_gt_y": "0", "ci_low": "0", "ci_high": "0"}])
    lines = mod.table3_rows(tmp_path).splitlines()
    assert "the last 50-100 epochs" in lines[0]
    assert lines[2].startswith("| algorithm | seeds | mean ± half std | IQM [95% CI] | paper")
    assert lines[4] == "| DSAC | 2 | 100.00 ± 2.00 | 100.00 [98.00, 102.00] | 416.38 ± 42.16 |"
