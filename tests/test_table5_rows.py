"""studies/table5_rows.py: its formatting by hand, and docs/reproduction.md's row tables equal
its output on the committed tables."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from helpers import study_script

ROOT = Path(__file__).resolve().parent.parent
SETTING = "ovde/GridChaos-v0 noise=E noise_model=mapped"


def _write(path: Path, rows: list[dict[str, str]]) -> None:
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def _survival(algo: str, kind: str, seeds: str, succeeded: str, frg: str, km: str) -> dict:
    return {"setting": SETTING, "algorithm": algo, "kind": kind, "seeds": seeds,
            "succeeded": succeeded, "frg": frg, "km_median": km, "followup": "1350"}


def test_rows_by_hand(tmp_path):
    mod = study_script("table5_rows")
    # Two seeds of ovde_g with last-100 returns 3 and 1: mean 2, sample std sqrt(2) = 1.414,
    # population std 1.
    _write(tmp_path / "results.csv", [
        {"setting": SETTING, "algorithm": "ovde_g [explore_step=0.05]", "return_mean": "2.0",
         "return_spread": "1.4142135623730951", "seeds": "2", "spread": "std",
         "seed_scores": "3.0;1.0"},
        {"setting": SETTING, "algorithm": "dsac", "return_mean": "0.0", "return_spread": "",
         "seeds": "1", "spread": "std", "seed_scores": "0.0"},
        {"setting": SETTING, "algorithm": "ovde_g_full [explore_step=25]", "return_mean": "0.0",
         "return_spread": "0.0", "seeds": "2", "spread": "std", "seed_scores": "0.0;0.0"},
    ])
    _write(tmp_path / "survival.csv", [
        _survival("ovde_g [explore_step=0.05]", "evaluation", "2", "2", "300", "410.0"),
        _survival("ovde_g [explore_step=0.05]", "training", "2", "1", "500", "inf"),
        _survival("dsac", "evaluation", "1", "0", "1350+", ""),
        _survival("dsac", "training", "1", "0", "1350+", "inf"),
        _survival("ovde_g_full [explore_step=25]", "evaluation", "2", "0", "1350+", "inf"),
        _survival("ovde_g_full [explore_step=25]", "training", "2", "0", "1350+", "inf"),
    ])
    lines = mod.table5_rows(tmp_path, "E").splitlines()
    assert lines[0].endswith("| paper (Table 5, row E) |")
    assert lines[2] == ("| ovde_g | 2 | 2.00 +- 0.71 (+- 1.41; pop. 1.00) | 2/2, 300, 410 | "
                        "1/2, 500, 1350+ | 20.20 ± 39.90, FRG 185 |")
    # One seed has no spread: blank, not a false 0.
    assert lines[3] == ("| dsac | 1 | 0.00 | 0/1, 1350+, 1350+ | 0/1, 1350+, 1350+ | "
                        "0.00 ± 0.00, FRG 1250+ |")
    assert lines[4].endswith("| (OVDE's: 20.20 ± 39.90, FRG 185) |")
    assert len(lines) == 5
    with pytest.raises(ValueError, match="row must be one of"):
        mod.table5_rows(tmp_path, "Z")


def test_a_bad_study_is_one_clear_error(tmp_path, capsys):
    mod = study_script("table5_rows")
    with pytest.raises(SystemExit):
        mod.main([str(tmp_path), "--row", "E"])
    err = capsys.readouterr().err
    assert "results.csv not found: run `bash studies/report.sh" in err
    assert "Traceback" not in err


@pytest.mark.parametrize("row", ["S", "E"])
def test_docs_hold_the_committed_rows(row):
    mod = study_script("table5_rows")
    table = mod.table5_rows(ROOT / "studies" / f"gridchaos_{row}_1250" / "tables", row)
    assert table in (ROOT / "docs" / "reproduction.md").read_text(), table
