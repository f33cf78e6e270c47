"""When one learning curve separates from another (``ovde.analysis.separation``): the gap
statistics of two hand-computed curves, the limiting cases, and ``ovde table``'s
separation.md/csv on a synthetic study with and without smoothing."""

from __future__ import annotations

import csv
import io
import math

import pytest
from helpers import one_error_line, write_run

from ovde.analysis import collect, separation
from ovde.cli import main

# Two curves of 7 epochs, the first 2 the warm-up (index 2 is the first training epoch):
X = [0, 0, 1, 3, 2, 5, 6]
Y = [0, 1, 2, 1, 3, 4, 5]


def test_gap_of_two_hand_computed_curves():
    g = separation.gap(X, Y, start=2)
    # X - Y from index 2: [1-2, 3-1, 2-3, 5-4, 6-5] = [-1, 2, -1, 1, 1]
    #   end gap 1; mean (-1 + 2 - 1 + 1 + 1) / 5 = 0.4; above at 3 of 5 -> 0.6;
    #   the last index not above is 4 (X=2 < Y=3), so X stays above from index 5 (epoch 6).
    assert (g.end_gap, g.mean_gap, g.share_above, g.separation_index) == (
        1.0, pytest.approx(0.4), pytest.approx(0.6), 5)
    # Above from the first training epoch on: the separation is that epoch.
    assert separation.gap([0, 5, 5, 5], [0, 0, 1, 2], start=1).separation_index == 1


def test_gap_limiting_cases():
    # Tied at the end (equal curves, or a tie only at the last epoch): no separation.
    tied = separation.gap([1, 2, 3], [1, 2, 3], start=0)
    assert (tied.end_gap, tied.mean_gap, tied.share_above, tied.separation_index) == (
        0.0, 0.0, 0.0, None)
    assert separation.gap([5, 5, 3], [0, 0, 3], start=0).separation_index is None
    # No training epoch (the curves end inside the warm-up): nothing to say.
    none = separation.gap([1, 2], [0, 1], start=2)
    assert math.isnan(none.end_gap) and none.separation_index is None
    with pytest.raises(ValueError, match="ends higher"):
        separation.gap(Y, X, start=0)
    with pytest.raises(ValueError, match="equal 1-d"):
        separation.gap([1, 2, 3], [1, 2], start=0)


def _study(root):
    # dsac: X and X + 2 (mean X + 1); ovde_g: Y and Y + 2 (mean Y + 1); 2 warm-up epochs of 100
    # steps. Listed so that ovde_g, second in the table's order, is the one that ends lower.
    for algo, base in (("dsac", X), ("ovde_g", Y)):
        for seed, off in ((0, 0), (1, 2)):
            write_run(root / f"{algo}_s{seed}", [v + off for v in base], algo=algo, seed=seed,
                      env_id="Pendulum-v1", learning_starts=200)
    return root


def test_study_pairs_and_smoothing(tmp_path):
    study = collect.load_study(_study(tmp_path / "sweep"))
    (row,) = separation.separation(study, smooth=1)
    assert (row.x, row.y, row.seeds_x, row.seeds_y, row.epochs, row.warmup) == (
        "dsac", "ovde_g", 2, 2, 7, 2)
    # The means are X + 1 and Y + 1: the same differences as test_gap_of_two_hand_computed_curves.
    assert (row.gap.end_gap, row.separation_epoch) == (1.0, 6)
    assert row.gap.mean_gap == pytest.approx(0.4)
    # Trailing moving average of 2 epochs (the first point is itself):
    #   dsac   [1, 1, 2, 4, 3, 6, 7] -> [1, 1, 1.5, 3, 3.5, 4.5, 6.5]
    #   ovde_g [1, 2, 3, 2, 4, 5, 6] -> [1, 1.5, 2.5, 2.5, 3, 4.5, 5.5]
    #   from index 2: [-1, 0.5, 0.5, 0, 1]: end 1, mean 0.2, above 3 of 5, and the tie at
    #   index 5 (epoch 6) puts the separation at epoch 7.
    (row,) = separation.separation(study, smooth=2)
    assert (row.gap.end_gap, row.separation_epoch) == (1.0, 7)
    assert (row.gap.mean_gap, row.gap.share_above) == (pytest.approx(0.2), pytest.approx(0.6))


def test_table_writes_separation_and_checks_smooth(tmp_path, capsys):
    sweep = _study(tmp_path / "sweep")
    out = tmp_path / "out"
    assert main(["table", str(sweep), "--out", str(out), "--reps", "20", "--smooth", "1"]) == 0
    capsys.readouterr()
    md = (out / "separation.md").read_text()
    assert "| Pendulum-v1 | dsac | ovde_g | 2 / 2 | 7 | 2 | 1.00 | 0.40 | 0.600 | 6 |" in md
    (r,) = list(csv.DictReader(io.StringIO((out / "separation.csv").read_text())))
    assert (r["x"], r["y"], r["smooth"], r["separation_epoch"]) == ("dsac", "ovde_g", "1", "6")
    assert float(r["share_above"]) == pytest.approx(0.6)
    # One algorithm only: no pair, no file.
    solo = tmp_path / "solo"
    write_run(solo / "r", X, env_id="Pendulum-v1")
    assert main(["table", str(solo), "--out", str(tmp_path / "o2"), "--reps", "20"]) == 0
    capsys.readouterr()
    assert not (tmp_path / "o2" / "separation.md").exists()
    assert main(["table", str(sweep), "--out", str(tmp_path / "o3"), "--smooth", "0"]) == 2
    one_error_line(capsys.readouterr().err, "--smooth 0")
    assert not (tmp_path / "o3").exists()
