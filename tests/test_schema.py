"""The torch-free layers below the loop and the analysis: the metrics schema (columns, their
order, the CSV writer and reader), the score windows, the atomic writer, the flattener and
the report helpers the studies share."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from ovde import ConfigError, registry
from ovde.analysis.report import RunId, fmt_cell, group_means, markdown_table, setting_of
from ovde.dotted import flatten
from ovde.fileio import atomic_write
from ovde.metrics import LOOP_COLUMNS, fixed_columns, order_row, read_metrics, write_metrics_csv

PAPER_COLUMNS = (
    "epoch", "env_steps", "wall_s", "eval_return_mean", "eval_return_std", "train_return",
    "reached_goal", "critic_loss", "actor_loss", "entropy_coef", "entropy", "rnd_loss",
    "sigma_epistemic", "sigma_aleatoric", "phi", "m", "frac_m_negative", "shift_norm",
    "shift_std", "frac_shift_over_0p1_std",
)
"""metrics.csv's fixed columns (docs/runs.md): the order before they were declared at
registration, then the shift in policy stds that OVD and DOAC added since."""


def test_the_schema_modules_import_no_torch():
    code = ("import sys, ovde.metrics, ovde.scoring, ovde.fileio, ovde.dotted, "
            "ovde.analysis.report, ovde.analysis.tables, ovde.analysis.collect, ovde.callbacks; "
            "assert 'torch' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_fixed_columns_come_from_the_registrations_in_the_old_order():
    assert fixed_columns() == PAPER_COLUMNS
    assert fixed_columns()[:len(LOOP_COLUMNS)] == LOOP_COLUMNS


def test_an_extensions_declared_columns_follow_the_built_in_ones():
    registry.register_explorer("test_cols", lambda s, ctx: None, columns=("zeta", "m"))
    try:
        assert fixed_columns() == (*PAPER_COLUMNS, "zeta")  # m is there already
    finally:
        registry.unregister("explorer", "test_cols")
    assert fixed_columns() == PAPER_COLUMNS


def test_rows_are_ordered_fixed_first_then_sorted_and_round_trip(tmp_path):
    fixed = ("epoch", "a")
    row = order_row({"z": 1, "epoch": 1, "b": 2.5}, fixed)
    assert list(row) == ["epoch", "a", "b", "z"] and math.isnan(row["a"])
    path = tmp_path / "metrics.csv"
    write_metrics_csv(path, [row, {**row, "epoch": 2.0, "c": 0.1}], fixed)
    assert path.read_text().splitlines()[0] == "epoch,a,b,c,z"  # extras of all rows, sorted
    got = read_metrics(path, columns=None)
    assert list(got) == ["epoch", "a", "b", "c", "z"]
    assert got["epoch"].tolist() == [1.0, 2.0] and got["c"][0] != got["c"][0]  # nan: absent
    assert not list(tmp_path.glob("*.tmp"))
    with pytest.raises(ConfigError, match=r"missing column\(s\) reached_goal"):
        read_metrics(path, columns=("epoch", "reached_goal"))
    path.write_text("epoch,a\n1,0\n3,0\n")
    with pytest.raises(ConfigError, match=r"line 3: epoch=3, expected 2"):
        read_metrics(path, columns=("epoch",))


def test_a_failed_atomic_write_keeps_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "f.json"
    atomic_write(path, "old")
    import os

    def broken(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", broken)
    with pytest.raises(OSError):
        atomic_write(path, b"new")
    monkeypatch.undo()
    assert path.read_text() == "old" and not (tmp_path / "f.json.tmp").exists()
    atomic_write(path, b"new")
    assert path.read_bytes() == b"new"
    atomic_write(path, "third", unique=True)  # a per-process temporary name, also removed
    assert path.read_text() == "third" and sorted(p.name for p in tmp_path.iterdir()) == [
        "f.json"]


def test_flatten():
    data = {"ovd": {"beta": 1, "hidden": [[1, 2], 3]}, "env_kwargs": {}, "seed": 0}
    assert flatten(data) == {"ovd.beta": 1, "ovd.hidden": [[1, 2], 3], "seed": 0}
    assert flatten(data, hashable=True)["ovd.hidden"] == ((1, 2), 3)
    assert flatten(data, keep_empty=True)["env_kwargs"] == {}


def test_run_ids_and_settings():
    rid = RunId.parse("ovde_g__NoisyInvertedDoublePendulum-v0__explore_step=0.0005__s2")
    assert rid == RunId("ovde_g", "NoisyInvertedDoublePendulum-v0", ("explore_step=0.0005",), 2)
    assert RunId.parse("dsac__GridChaos-v0__s0").grid == ()
    assert setting_of(Path("x/ovde_q__G__beta=1__c=2__s0"), "ovde_q") == "ovde_q beta=1 c=2"
    assert setting_of(Path("x/dsac__G__s0"), "dsac") == "dsac"


def test_markdown_tables_cells_and_group_means():
    assert markdown_table(["a", "b", "c"], [["x|y", "1", "2"]], right_from=1) == [
        "| a | b | c |", "|---|---:|---:|", "| x\\|y | 1 | 2 |"]
    assert markdown_table(["a", "b"], [])[1] == "|---|---|"
    assert [fmt_cell(v) for v in (0.123456, math.nan, None, 3, "s")] == [
        "0.1235", "nan", "-", "3", "s"]
    rows = [{"g": "b", "v": 1.0}, {"g": "a", "v": math.nan}, {"g": "b", "v": 2.0},
            {"g": "a", "v": 4.0}]
    # Group a: nan skipped -> 4; group b: (1 + 2) / 2 = 1.5; groups in sorted order.
    assert group_means(rows, lambda r: r["g"], ["v"]) == [("a", 2, ["4"]), ("b", 2, ["1.5"])]
    assert group_means([{"g": 1, "v": math.nan}], lambda r: r["g"], ["v"]) == [(1, 1, ["nan"])]
