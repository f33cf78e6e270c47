"""studies/table5_rows.py: its formatting by hand, and docs/reproduction.md's row tables equal
its output on the committed tables."""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers import study_script, write_csv

ROOT = Path(__file__).resolve().parent.parent
SETTING = "ovde/GridChaos-v0 noise=E noise_model=mapped"




def _result(algo: str, mean: str, sd: str, seeds: str, scores: str, **kw: str) -> dict:
    return {"setting": SETTING, "env_kwargs.noise": "E", "algorithm": algo, "metric": "last100",
            "epochs_max": "100", "return_mean": mean, "return_spread": sd, "spread": "std",
            "seeds": seeds, "seed_scores": scores, **kw}


def _survival(algo: str, kind: str, seeds: str, succeeded: str, frg: str, km: str) -> dict:
    return {"setting": SETTING, "algorithm": algo, "kind": kind, "seeds": seeds,
            "succeeded": succeeded, "frg": frg, "km_median": km, "followup": "1350"}


def test_rows_by_hand(tmp_path):
    mod = study_script("table5_rows")
    # Two seeds of ovde_g with last-100 returns 3 and 1: mean 2, sample std sqrt(2) = 1.414,
    # population std 1.
    write_csv(tmp_path / "results.csv", [
        _result("ovde_g [explore_step=0.05]", "2.0", "1.4142135623730951", "2", "3.0;1.0"),
        _result("dsac", "0.0", "", "1", "0.0"),
        # A seed without evaluations has a blank score, left out as ovde table leaves it out.
        _result("ovde_g_full [explore_step=25]", "0.0", "0.0", "2", "0.0;0.0;"),
    ])
    write_csv(tmp_path / "survival.csv", [
        _survival("ovde_g [explore_step=0.05]", "evaluation", "2", "2", "300", "410.0"),
        _survival("ovde_g [explore_step=0.05]", "training", "2", "1", "500", "inf"),
        _survival("dsac", "evaluation", "1", "0", "1350+", "inf"),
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
    assert lines[4] == ("| ovde_g_full | 2 | 0.00 +- 0.00 (+- 0.00; pop. 0.00) | "
                        "0/2, 1350+, 1350+ | 0/2, 1350+, 1350+ | "
                        "(OVDE's: 20.20 ± 39.90, FRG 185) |")
    assert len(lines) == 5
    with pytest.raises(ValueError, match="row must be one of"):
        mod.table5_rows(tmp_path, "Z")
    with pytest.raises(ValueError, match="noise is 'E', not row 'S'"):
        mod.table5_rows(tmp_path, "S")


@pytest.mark.parametrize("change, message", [
    ({"metric": "last8pct"}, "averages last8pct over up to 100 epochs"),
    ({"epochs_max": "50"}, "averages last100 over up to 50 epochs"),
    ({"spread": "half-std"}, "has spread 'half-std'"),
    ({"algorithm": "doac"}, "lacks the evaluation and training rows of 'doac'"),
])
def test_tables_that_are_not_a_table5_row_are_refused(tmp_path, change, message):
    mod = study_script("table5_rows")
    write_csv(tmp_path / "results.csv", [{**_result("dsac", "0.0", "", "1", "0.0"), **change}])
    write_csv(tmp_path / "survival.csv", [
        _survival("dsac", "evaluation", "1", "0", "1350+", "inf"),
        _survival("dsac", "training", "1", "0", "1350+", "inf"),
    ])
    with pytest.raises(ValueError, match=message):
        mod.table5_rows(tmp_path, "E")


def test_two_variants_of_one_algorithm_keep_their_labels(tmp_path):
    mod = study_script("table5_rows")
    a, b = "ovde_g [explore_step=0.05]", "ovde_g [explore_step=25]"
    write_csv(tmp_path / "results.csv", [_result(a, "1.0", "0.0", "2", "1.0;1.0"),
                                      _result(b, "nan", "", "2", "nan;")])
    write_csv(tmp_path / "survival.csv", [_survival(x, k, "2", "0", "1350+", "")
                                       for x in (a, b) for k in ("evaluation", "training")])
    lines = mod.table5_rows(tmp_path, "E").splitlines()
    assert lines[2].startswith(f"| {a} | 2 | 1.00 +- 0.00 (+- 0.00; pop. 0.00) | 0/2, 1350+, - |")
    assert lines[3].startswith(f"| {b} | 2 | nan | ")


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
