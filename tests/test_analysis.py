"""``ovde table`` and ``ovde plot`` on hand-made run directories whose numbers are computed by
hand here: the average over the last 100 epochs and its spread, FRG, the IQM of a known
sample, the probability of improvement, the three output formats, each figure, and bad input
(one line, exit 2, nothing written)."""

from __future__ import annotations

import ast
import csv
import io
import math
from pathlib import Path

import numpy as np
import pytest
from helpers import one_error_line, write_run

from ovde.analysis import collect, figures, tables
from ovde.cli import main
from ovde.config import ConfigError

GC = "ovde/GridChaos-v0"


def ramp(epochs: int, offset: float) -> list[float]:
    """eval return e - 0.5 + offset at epoch e = 1..epochs."""
    return [e - 0.5 + offset for e in range(1, epochs + 1)]


@pytest.fixture
def sweep(tmp_path) -> Path:
    """GridChaos noise=A: dsac seeds 0-2 with 120 epochs (ramps, offsets 0, 10, 20), ovde_g
    seeds 0-1 with 120 epochs that never reach the goal; Pendulum: dsac seeds 0-1 with 40
    epochs (no goal reported). Nested at different depths."""
    root = tmp_path / "sweep"
    reached0 = [0.0] * 120
    reached0[36] = 0.4  # seed 0 first reaches the goal at epoch 37
    reached1 = [0.0] * 120
    reached1[24] = 0.2  # seed 1 at epoch 25 (and again at 26)
    reached1[25] = 1.0
    for seed, offset, reached in ((0, 0, reached0), (1, 10, reached1), (2, 20, None)):
        write_run(root / "gc" / f"dsac_s{seed}", ramp(120, offset), seed=seed,
                  env_kwargs={"noise": "A"}, reached=reached)
    for seed in (0, 1):
        write_run(root / "gc" / "deeper" / f"ovde_g_s{seed}", [5.0 + seed] * 120,
                  algo="ovde_g", seed=seed, env_kwargs={"noise": "A"})
        write_run(root / f"pend_s{seed}", ramp(40, 100 * seed), seed=seed,
                  env_id="Pendulum-v1")
    return root


def _one_error_line(capsys, *needles: str) -> str:
    cap = capsys.readouterr()
    assert cap.out == ""
    return one_error_line(cap.err, *needles)


# -- the results table ------------------------------------------------------------------
def test_window_sizes():
    assert tables.window_size(120, "last100") == 100
    assert tables.window_size(40, "last100") == 40          # fewer epochs: all of them
    assert tables.window_size(120, "last100", last=50) == 50
    assert tables.window_size(1250, "last8pct") == 100      # ceil(0.08 * 1250) = 100
    assert tables.window_size(120, "last8pct") == 10        # ceil(9.6) = 10
    assert tables.window_size(13, "last8pct") == 2          # ceil(1.04) = 2
    assert tables.window_size(12, "last8pct") == 1          # ceil(0.96) = 1
    assert tables.window_size(3000, "last8pct") == 100      # ceil(240), capped at 100
    assert tables.window_size(25, "last8pct") == 2          # ceil(2.0) = 2 exactly
    # 8% of the training epochs (the paper's): 400 epochs, 100 of them warm-up -> 24
    assert tables.window_size(400, "last8pct", warmup=100) == 24
    assert tables.window_size(1350, "last8pct", warmup=100) == 100
    assert tables.window_size(5, "last8pct", warmup=10) == 1        # all warm-up: at least 1
    assert tables.window_size(400, "last100", warmup=100) == 100    # last100 ignores it
    assert tables.warmup_epochs(10_000, 100) == 100
    assert tables.warmup_epochs(1050, 100) == 10     # epoch 11 has updates: a training epoch


def test_last100_average_spread_seeds_and_frg(sweep):
    study = collect.load_study(sweep)
    rows = {(r.setting_label, r.algorithm): r for r in tables.results(study)}
    assert set(rows) == {("ovde/GridChaos-v0 noise=A", "dsac"),
                         ("ovde/GridChaos-v0 noise=A", "ovde_g"), ("Pendulum-v1", "dsac")}
    dsac = rows["ovde/GridChaos-v0 noise=A", "dsac"]
    # Last 100 of 120 epochs = epochs 21..120, mean epoch (21 + 120) / 2 = 70.5, so the ramp
    # e - 0.5 + offset averages 70 + offset: 70, 80, 90 (all 120 epochs would give 60, 70, 80).
    assert dsac.metric == "last100"
    assert dsac.scores == pytest.approx((70.0, 80.0, 90.0), abs=1e-12)
    assert dsac.windows == (100, 100, 100)
    assert dsac.mean == pytest.approx(80.0)
    # sample std: sqrt(((70-80)^2 + 0 + (90-80)^2) / (3 - 1)) = sqrt(100) = 10
    assert dsac.spread == pytest.approx(10.0)
    assert dsac.seeds == (0, 1, 2)
    # FRG: seed 0 first at epoch 37, seed 1 at 25, seed 2 never -> the first any seed: 25
    assert (dsac.frg_epoch, dsac.frg) == (25, "25")
    ovde_g = rows["ovde/GridChaos-v0 noise=A", "ovde_g"]
    assert ovde_g.mean == pytest.approx(5.5)                 # (5 + 6) / 2
    assert (ovde_g.frg_epoch, ovde_g.frg) == (None, "120+")  # no seed reached it in 120
    pend = rows["Pendulum-v1", "dsac"]
    # Not GridChaos: Table 3's last 8% by default, of the 30 epochs after the 10 warm-up ones
    # (learning_starts 1000 / 100 steps): ceil(0.08 * 30) = 3 epochs, 38..40, values 37.5,
    # 38.5, 39.5 + offset: 38.5 and 138.5; mean 88.5, std sqrt((50^2 + 50^2) / 1) = 70.711
    assert pend.metric == "last8pct"
    assert pend.windows == (3, 3)
    assert pend.scores == pytest.approx((38.5, 138.5))
    assert pend.spread == pytest.approx(math.sqrt(5000.0))
    assert pend.frg == ""                                    # Pendulum reports no goal


def test_metric_and_spread_options(sweep):
    study = collect.load_study(sweep)
    rows = {(r.setting_label, r.algorithm): r
            for r in tables.results(study, metric="last100", spread_kind="half-std")}
    # Pendulum's 40 epochs are fewer than 100: all of them, mean epoch 20.5 -> 20 and 120
    pend = rows["Pendulum-v1", "dsac"]
    assert pend.windows == (40, 40)
    assert pend.scores == pytest.approx((20.0, 120.0))
    assert pend.spread == pytest.approx(0.5 * math.sqrt(5000.0))   # half of 70.711
    assert rows["ovde/GridChaos-v0 noise=A", "dsac"].spread == pytest.approx(5.0)
    rows = {(r.setting_label, r.algorithm): r
            for r in tables.results(study, metric="last8pct", spread_kind="sem")}
    dsac = rows["ovde/GridChaos-v0 noise=A", "dsac"]
    # last 8% of the 110 epochs after the warm-up = ceil(8.8) = 9 epochs, 112..120, values
    # 111.5..119.5, mean 115.5 -> 115.5, 125.5, 135.5
    assert dsac.scores == pytest.approx((115.5, 125.5, 135.5))
    assert dsac.spread == pytest.approx(10.0 / math.sqrt(3.0))      # sem = 10 / sqrt(3)
    # --last 10 with last100: epochs 111..120 too
    rows = {(r.setting_label, r.algorithm): r
            for r in tables.results(study, metric="last100", last=10)}
    assert rows["ovde/GridChaos-v0 noise=A", "dsac"].scores == pytest.approx((115.0, 125.0, 135.0))
    assert tables.spread([3.0], "std") != tables.spread([3.0], "std")  # one seed: nan
    # pop-std (ddof=0): 115.5, 125.5, 135.5 -> sqrt(200 / 3) = 8.165
    rows = {(r.setting_label, r.algorithm): r
            for r in tables.results(study, metric="last8pct", spread_kind="pop-std")}
    assert rows["ovde/GridChaos-v0 noise=A", "dsac"].spread == pytest.approx(math.sqrt(200 / 3))
    # Table 5's pattern: one seed of five at x gives mean x/5 and a population std of 2x/5,
    # twice the mean (row A's DSAC 18.94 +- 37.87); the sample std is sqrt(5) x/5.
    assert tables.spread([100.0, 0.0, 0.0, 0.0, 0.0], "pop-std") == pytest.approx(40.0)
    assert tables.spread([100.0, 0.0, 0.0, 0.0, 0.0], "std") == pytest.approx(math.sqrt(2000))
    assert tables.spread([3.0], "pop-std") != tables.spread([3.0], "pop-std")  # one seed: nan


def test_grouping_settings_and_variants(tmp_path):
    root = tmp_path / "s"
    write_run(root / "a", [1.0], algo="ovde_g", **{"ovd.explore_step": 0.01})
    write_run(root / "b", [2.0], algo="ovde_g", **{"ovd.explore_step": 0.1})
    write_run(root / "c", [3.0], algo="ovde_g",
              **{"ovd.explore_step": 0.1, "ovd.ovd_gradient": "pdf"})
    write_run(root / "d", [4.0], algo="ovde_q", **{"ovd.explore_step": 0.1})
    write_run(root / "e", [5.0], algo="dsac", seed=3, torch_threads=1)
    study = collect.load_study(root)
    # explore_step (numeric) is a setting; ovd_gradient (a string) a variant; z_pi and
    # pessimistic follow from the algorithm; seed and torch_threads are never keys.
    assert study.setting_keys == ("env_id", "ovd.explore_step")
    assert study.variant_keys == ("ovd.ovd_gradient",)
    groups = {collect.setting_label(s): list(a) for s, a in study.groups().items()}
    assert groups == {
        "ovde/GridChaos-v0 explore_step=0.01": ["ovde_g [ovd_gradient=paper]"],
        "ovde/GridChaos-v0 explore_step=0.05": ["dsac"],   # OVD keys mean nothing to dsac
        "ovde/GridChaos-v0 explore_step=0.1": ["ovde_g [ovd_gradient=paper]",
                                               "ovde_g [ovd_gradient=pdf]",
                                               "ovde_q [ovd_gradient=paper]"]}


def test_a_number_no_algorithm_varies_names_the_algorithm_not_the_setting(tmp_path):
    """One explore step per algorithm (a spec per algorithm, as issue 22's row S): the key is a
    variant, so DSAC and both OVDE variants share one setting (and are compared); dsac's
    unused OVD value labels nothing."""
    root = tmp_path / "s"
    for seed in (0, 1):
        write_run(root / f"dsac{seed}", [1.0], seed=seed, **{"ovd.explore_step": 0.05})
        write_run(root / f"g{seed}", [2.0], algo="ovde_g", seed=seed,
                  **{"ovd.explore_step": 0.05})
        write_run(root / f"full{seed}", [3.0], algo="ovde_g_full", seed=seed,
                  **{"ovd.explore_step": 25.0})
    study = collect.load_study(root)
    assert study.setting_keys == ("env_id",)
    assert study.variant_keys == ("ovd.explore_step",)
    (algos,) = study.groups().values()
    assert list(algos) == ["dsac", "ovde_g [explore_step=0.05]",
                           "ovde_g_full [explore_step=25]"]
    assert all(len(runs) == 2 for runs in algos.values())


def test_variant_key_that_does_not_apply_still_separates_runs(tmp_path):
    # a grid over ovd.ovd_gradient that also ran dsac once per value: two dsac runs of seed 0
    for grad in ("paper", "pdf"):
        write_run(tmp_path / "s" / f"dsac_{grad}", [1.0], **{"ovd.ovd_gradient": grad})
        write_run(tmp_path / "s" / f"g_{grad}", [2.0], algo="ovde_g",
                  **{"ovd.ovd_gradient": grad})
    write_run(tmp_path / "s" / "doac", [3.0], algo="doac")
    (algos,) = collect.load_study(tmp_path / "s").groups().values()
    assert list(algos) == ["dsac [ovd_gradient=paper]", "dsac [ovd_gradient=pdf]", "doac",
                           "ovde_g [ovd_gradient=paper]", "ovde_g [ovd_gradient=pdf]"]


def test_a_config_older_than_an_option_reads_as_the_value_it_ran_with(tmp_path):
    """Row A's seeds 0-1 (ovde 0.1's configs: no var_floor, k_form, step, trust_radius or
    update_path) beside seeds 2-4 written later: dsac, which none of those keys change, is one
    group of 3 seeds; ovde_g's old runs ran m inside the K-sample average (k_form "eq15"),
    the new one as Eq. 17 prints it, so they stay apart, labelled by what they ran."""
    import yaml

    from ovde.config import KEYS_BEFORE_OPTIONS

    root = tmp_path / "s"
    new = {"ovd.var_floor": "absolute", "ovd.k_form": "eq17"}
    for algo in ("dsac", "ovde_g"):
        for seed in (0, 1):
            path = write_run(root / f"{algo}{seed}", [1.0], algo=algo, seed=seed)
            cfg = yaml.safe_load((path / "config.yaml").read_text())
            del cfg["update_path"]
            for key in ("var_floor", "k_form", "step", "trust_radius"):
                del cfg["ovd"][key]
            (path / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
        write_run(root / f"{algo}2", [2.0], algo=algo, seed=2, **new)
    old = collect.read_config(root / "dsac0" / "config.yaml")
    assert {k: old[k] for k in KEYS_BEFORE_OPTIONS} == {
        "ovd.var_floor": "absolute", "ovd.k_form": "eq15", "ovd.step": "gradient",
        "ovd.trust_radius": 0.5, "update_path": "eager"}
    study = collect.load_study(root)
    assert study.setting_keys == ("env_id",)
    (algos,) = study.groups().values()
    assert {a: [r.seed for r in runs] for a, runs in algos.items()} == {
        "dsac": [0, 1, 2], "ovde_g [k_form=eq15]": [0, 1], "ovde_g [k_form=eq17]": [2]}


def test_duplicate_run_is_an_error(tmp_path, capsys):
    write_run(tmp_path / "s" / "a", [1.0])
    write_run(tmp_path / "s" / "b", [1.0])
    assert main(["table", str(tmp_path / "s")]) == 2
    _one_error_line(capsys, "same setting", "seed (0)")


# -- rliable ----------------------------------------------------------------------------
def test_iqm_of_a_known_sample(tmp_path):
    from rliable import metrics

    scores = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 100.0]
    for seed, s in enumerate(scores):
        write_run(tmp_path / "s" / f"r{seed}", [s] * 5, seed=seed)
    rows = tables.results(collect.load_study(tmp_path / "s"))
    (iqm,) = tables.iqm(rows, reps=200, seed=0)
    # IQM = mean of the middle 50%: drop 2 of 8 at each end -> (3 + 4 + 5 + 6) / 4 = 4.5
    # (the mean would be 128 / 8 = 16)
    assert iqm.iqm == pytest.approx(4.5)
    assert metrics.aggregate_iqm(np.array(scores).reshape(-1, 1)) == pytest.approx(4.5)
    assert iqm.seeds == 8
    assert 1.0 <= iqm.low <= 4.5 <= iqm.high <= 100.0
    again = tables.iqm(rows, reps=200, seed=0)[0]
    assert (again.low, again.high) == (iqm.low, iqm.high)   # same seed, same interval
    # a constant sample has a zero-width interval at the value
    write_run(tmp_path / "c" / "r", [7.0] * 3)
    (const,) = tables.iqm(tables.results(collect.load_study(tmp_path / "c")), reps=50)
    assert (const.iqm, const.low, const.high) == pytest.approx((7.0, 7.0, 7.0))


def test_intervals_are_rliables_with_a_seeded_generator():
    """Our intervals equal rliable.library.get_interval_estimates' once numpy's global state
    (which rliable 1.2 draws from, ignoring random_state) is seeded the same way; ours leave
    the global state alone."""
    from rliable import library as rly
    from rliable import metrics

    x = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 100.0]).reshape(-1, 1)
    y = np.array([0.0, 2.0, 2.0, 9.0]).reshape(-1, 1)
    saved = np.random.get_state()  # noqa: NPY002 (rliable 1.2 reads the global state)
    try:
        ours_iqm = tables._interval(x, lambda a: np.array([metrics.aggregate_iqm(a)]), 300, 4)
        ours_pi = tables._interval((x, y), metrics.probability_of_improvement, 100, 4)
        assert np.array_equal(np.random.get_state()[1], saved[1])  # noqa: NPY002
        np.random.seed(4)  # noqa: NPY002
        p, ci = rly.get_interval_estimates({"x": x}, lambda a: np.array(
            [metrics.aggregate_iqm(a)]), reps=300)
        assert ours_iqm == pytest.approx((p["x"][0], ci["x"][0, 0], ci["x"][1, 0]), abs=0)
        np.random.seed(4)  # noqa: NPY002
        p, ci = rly.get_interval_estimates({"xy": (x, y)}, metrics.probability_of_improvement,
                                           reps=100)
        assert ours_pi == pytest.approx((p["xy"], ci["xy"][0][0], ci["xy"][1][0]), abs=0)
    finally:
        np.random.set_state(saved)  # noqa: NPY002


def test_probability_of_improvement_hand_computed(tmp_path):
    for seed, (x, y) in enumerate(zip([1.0, 2.0, 3.0], [0.0, 2.0, 2.0], strict=True)):
        write_run(tmp_path / "s" / f"dsac{seed}", [x] * 3, seed=seed)
        write_run(tmp_path / "s" / f"ovde{seed}", [y] * 3, algo="ovde_g", seed=seed)
    rows = tables.results(collect.load_study(tmp_path / "s"))
    (pi,) = tables.probability_of_improvement(rows, reps=100, seed=0)
    # P(X > Y) + P(X = Y) / 2 over the 9 pairs, X = dsac [1, 2, 3], Y = ovde_g [0, 2, 2]:
    # x=1: beats 0 -> 1; x=2: beats 0, ties 2 twice -> 1 + 0.5 + 0.5 = 2; x=3: beats all -> 3
    # (1 + 2 + 3) / 9 = 2/3
    assert (pi.x, pi.y) == ("dsac", "ovde_g")
    assert pi.p == pytest.approx(2.0 / 3.0)
    assert 0.0 <= pi.low <= pi.p <= pi.high <= 1.0


# -- the command and its formats -------------------------------------------------------
def test_table_command_writes_three_formats(sweep, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["table", str(sweep), "--out", str(out), "--reps", "50"]) == 0
    cap = capsys.readouterr()
    assert sorted(p.name for p in out.iterdir()) == [  # survival, logrank: GridChaos reports
        "iqm.csv", "iqm.md", "logrank.csv", "logrank.md", "pi.csv", "pi.md",  # the goal
        "results.csv", "results.md", "results.tex", "separation.csv", "separation.md",
        "survival.csv", "survival.md"]
    md = (out / "results.md").read_text()
    assert cap.out.startswith(md)
    assert "sample standard deviation across seeds (ddof=1)" in md
    assert "| ovde/GridChaos-v0 noise=A | dsac | last 100 | 100 | 80.00 | 10.00 | 3 | 25 |" in md
    # ovde_g: seeds 5 and 6, mean 5.5, std |6 - 5| / sqrt(2) = 0.71, no goal in 120 epochs
    assert "| ovde/GridChaos-v0 noise=A | ovde_g | last 100 | 100 | 5.50 | 0.71 | 2 | 120+ |" in md
    assert "| Pendulum-v1 | dsac | last 8% (<= 100) | 3 | 88.50 | 70.71 | 2 |  |" in md
    rows = list(csv.DictReader(io.StringIO((out / "results.csv").read_text())))
    by = {(r["setting"], r["algorithm"]): r for r in rows}
    d = by["ovde/GridChaos-v0 noise=A", "dsac"]
    assert (d["env_id"], d["env_kwargs.noise"], d["metric"]) == (GC, "A", "last100")
    assert float(d["return_mean"]) == pytest.approx(80.0)
    assert float(d["return_spread"]) == pytest.approx(10.0)
    assert [float(x) for x in d["seed_scores"].split(";")] == pytest.approx([70, 80, 90])
    assert (d["seeds"], d["seed_list"], d["frg_epoch"], d["frg"]) == ("3", "0;1;2", "25", "25")
    g = by["ovde/GridChaos-v0 noise=A", "ovde_g"]
    # std of [5, 6]: sqrt((0.5^2 + 0.5^2) / 1) = 0.70711
    assert float(g["return_spread"]) == pytest.approx(math.sqrt(0.5))
    assert (g["frg_epoch"], g["frg"]) == ("", "120+")
    p = by["Pendulum-v1", "dsac"]
    assert (p["metric"], p["epochs_min"], p["frg"]) == ("last8pct", "3", "")
    tex = (out / "results.tex").read_text()
    assert r"\begin{tabular}{lllrrrrr}" in tex and r"\end{table}" in tex
    assert (r"ovde/GridChaos-v0 noise=A & dsac & last 100 & 100 & 80.00 & 10.00 & 3 & 25 \\"
            in tex)
    assert r"ovde\_g & last 100" in tex and r"120+ \\" in tex
    assert r"last 8\% ($\leq$ 100) & 3 & 88.50" in tex
    iqm = list(csv.DictReader(io.StringIO((out / "iqm.csv").read_text())))
    # settings in case-insensitive sorted order ("ovde/..." < "Pendulum-v1"), algorithms in
    # the registry's (dsac before ovde_g)
    assert [(r["setting"], r["algorithm"], r["seeds"]) for r in iqm] == [
        ("ovde/GridChaos-v0 noise=A", "dsac", "3"), ("ovde/GridChaos-v0 noise=A", "ovde_g", "2"),
        ("Pendulum-v1", "dsac", "2")]
    # IQM of 3 values: scipy's trim_mean cuts int(0.25 * 3) = 0 -> the mean, 80
    assert float(iqm[0]["iqm"]) == pytest.approx(80.0)
    pi = list(csv.DictReader(io.StringIO((out / "pi.csv").read_text())))
    # one pair in the GridChaos setting; dsac's 70, 80, 90 all beat ovde_g's 5, 6: P = 1
    assert [(r["x"], r["y"], float(r["p_x_gt_y"])) for r in pi] == [("dsac", "ovde_g", 1.0)]


def test_table_format_subset_and_default_out(sweep, capsys, monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    assert main(["table", str(sweep), "--format", "csv", "--reps", "20",
                 "--spread", "half-std"]) == 0
    out = tmp_path / "tables" / "sweep"   # the default: never into the sweep directory
    assert not (sweep / "tables").exists()
    assert sorted(p.name for p in out.iterdir()) == [
        "iqm.csv", "iqm.md", "logrank.csv", "logrank.md", "pi.csv", "pi.md", "results.csv",
        "separation.csv", "separation.md", "survival.csv", "survival.md"]
    assert "half the sample standard deviation" in capsys.readouterr().out
    rows = list(csv.DictReader(io.StringIO((out / "results.csv").read_text())))
    assert [r["algorithm"] for r in rows] == ["dsac", "ovde_g", "dsac"]
    assert float(rows[0]["return_spread"]) == pytest.approx(5.0)   # 10 / 2
    assert rows[0]["spread"] == "half-std"
    # the tables/ folder holds no run directory: the sweep reads the same afterwards
    assert len(collect.load_study(sweep).runs) == 7


def test_run_without_a_finished_epoch_is_left_out(sweep, capsys, monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    d = sweep / "gc" / "dsac_s3"
    write_run(d, [], seed=3, env_kwargs={"noise": "A"})
    assert (d / "metrics.csv").read_text().count("\n") == 1   # the header only
    assert main(["table", str(sweep), "--reps", "20"]) == 0
    cap = capsys.readouterr()
    assert "| ovde/GridChaos-v0 noise=A | dsac | last 100 | 100 | 80.00 | 10.00 | 3 |" in cap.out
    assert f"{d} has no finished epoch yet" in cap.err


# -- figures ----------------------------------------------------------------------------
def test_moving_average():
    x = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    # k=2: [1, (1+2)/2, (2+3)/2, (3+4)/2, (4+5)/2]
    assert figures.moving_average(x, 2) == pytest.approx([1.0, 1.5, 2.5, 3.5, 4.5])
    # k=3: [1, 1.5, (1+2+3)/3, (2+3+4)/3, (3+4+5)/3]
    assert figures.moving_average(x, 3) == pytest.approx([1.0, 1.5, 2.0, 3.0, 4.0])
    assert figures.moving_average(x, 1) == pytest.approx(x)
    assert figures.moving_average(x, 50) == pytest.approx(np.cumsum(x) / np.arange(1, 6))


def test_curves_mean_and_spread_on_common_epochs(tmp_path):
    write_run(tmp_path / "s" / "a", [0.0, 2.0, 4.0, 6.0], seed=0)
    write_run(tmp_path / "s" / "b", [2.0, 4.0, 6.0], seed=1)   # one epoch fewer
    ((setting, (c,)),) = figures.curves(collect.load_study(tmp_path / "s"), smooth=1).items()
    # common epochs 1..3: mean [1, 3, 5]; each std sqrt((1^2 + 1^2) / 1) = sqrt(2)
    assert c.mean == pytest.approx([1.0, 3.0, 5.0])
    assert c.spread == pytest.approx([math.sqrt(2.0)] * 3)
    assert c.epochs == pytest.approx([1.0, 2.0, 3.0])
    ((_, (c2,)),) = figures.curves(collect.load_study(tmp_path / "s"), smooth=2).items()
    # smoothed per seed first: a -> [0, 1, 3], b -> [2, 3, 5]; mean [1, 2, 4]
    assert c2.mean == pytest.approx([1.0, 2.0, 4.0])


def test_curves_with_key_draws_its_values_as_lines(tmp_path):
    root = tmp_path / "s"
    for step, offset in ((0.01, 0.0), (0.1, 10.0)):
        for seed in (0, 1):
            write_run(root / f"g{step}_{seed}", [offset + seed] * 4, algo="ovde_g", seed=seed,
                      **{"ovd.explore_step": step})
    study = collect.load_study(root)
    assert len(figures.curves(study, smooth=1)) == 2              # a panel per value
    ((setting, lines),) = figures.curves(study, smooth=1, key="ovd.explore_step").items()
    assert collect.setting_label(setting) == "ovde/GridChaos-v0"
    assert [c.algorithm for c in lines] == ["ovde_g explore_step=0.01",
                                            "ovde_g explore_step=0.1"]
    # seeds 0 and 1 at offsets 0 and 10: means 0.5 and 10.5
    assert [c.mean[0] for c in lines] == pytest.approx([0.5, 10.5])


def test_long_panel_titles_wrap_instead_of_running_into_the_next_panel():
    from matplotlib.figure import Figure

    ax = Figure().add_subplot(1, 1, 1)
    label = "ovde/NoisyInvertedDoublePendulum-v0 horizon=100 explore_step=0.0005"
    figures._title(ax, label)
    assert ax.get_title() == ("ovde/NoisyInvertedDoublePendulum-v0 horizon=100\n"
                              "explore_step=0.0005")                    # at a space, <= 48
    figures._title(ax, "ovde/GridChaos-v0 noise=S\nrelative to dsac (no SAC run)")
    assert ax.get_title() == "ovde/GridChaos-v0 noise=S\nrelative to dsac (no SAC run)"


def test_sensitivity_axis_is_logarithmic_only_over_two_decades_of_positive_values():
    assert figures._log_axis([0.0005, 0.01, 0.05, 0.8])
    assert figures._log_axis([0.01, 1.0])
    assert figures._log_axis([0.007, 0.7])                   # 99.999... in floating point
    assert not figures._log_axis([0.01, 0.5])                # 50x: linear
    assert not figures._log_axis([0.0, 0.01, 1.0])           # a zero: linear
    assert not figures._log_axis([])


def test_sensitivity_numbers(tmp_path):
    root = tmp_path / "s"
    for seed, (lo, hi) in enumerate([(10.0, 30.0), (20.0, 50.0)]):
        write_run(root / f"lo{seed}", [lo] * 3, algo="ovde_g", seed=seed,
                  **{"ovd.explore_step": 0.01})
        write_run(root / f"hi{seed}", [hi] * 3, algo="ovde_g", seed=seed,
                  **{"ovd.explore_step": 0.1})
    study = collect.load_study(root)
    assert figures.sensitivity_key(study, None) == "ovd.explore_step"
    ((setting, (line,)),) = figures.sensitivity(study, "ovd.explore_step").items()
    assert collect.setting_label(setting) == "ovde/GridChaos-v0"
    assert line.x == (0.01, 0.1)
    assert line.mean == pytest.approx([15.0, 40.0])            # (10+20)/2, (30+50)/2
    # std: |20-10| / sqrt(2) = 7.0711, |50-30| / sqrt(2) = 14.142
    assert line.spread == pytest.approx([10 / math.sqrt(2), 20 / math.sqrt(2)])


def _grid_and_main_study(tmp_path: Path) -> tuple[Path, Path]:
    """A grid sweep of ovde_g's explore step without its 0.1 (and one dsac run), and a main
    study whose ovde_g ran at 0.1 (beside a dsac run of the same seed as the grid's)."""
    grid, main_study = tmp_path / "grid", tmp_path / "main"
    for seed, (lo, hi) in enumerate([(10.0, 30.0), (20.0, 50.0)]):
        write_run(grid / f"g001_{seed}", [lo] * 3, algo="ovde_g", seed=seed,
                  **{"ovd.explore_step": 0.01})
        write_run(main_study / f"ovde_g_{seed}", [hi] * 3, algo="ovde_g", seed=seed,
                  **{"ovd.explore_step": 0.1})
    write_run(grid / "dsac_0", [0.0] * 3)
    write_run(main_study / "dsac_0", [5.0] * 3)
    return grid, main_study


def test_several_sweeps_are_one_study_and_algos_keeps_one_algorithm(tmp_path):
    grid, main_study = _grid_and_main_study(tmp_path)
    # Both hold dsac seed 0 in the same setting: as one study that is a run held twice.
    with pytest.raises(ConfigError, match="have the same setting, algorithm \\(dsac\\)"):
        collect.load_study([grid, main_study])
    study = collect.load_study([grid, main_study], algos=["ovde_g"])
    assert sorted(r.path.name for r in study.runs) == ["g001_0", "g001_1", "ovde_g_0",
                                                        "ovde_g_1"]
    ((_, (line,)),) = figures.sensitivity(study, "ovd.explore_step").items()
    assert line.x == (0.01, 0.1)
    assert line.mean == pytest.approx([15.0, 40.0])  # as test_sensitivity_numbers, one sweep
    # A folder named twice, or inside another named one, is read once.
    again = collect.load_study([grid, grid / "g001_0", main_study], algos=["ovde_g"])
    assert len(again.runs) == 4
    with pytest.raises(ConfigError, match="no run of ovde_q in .*algorithms: dsac, ovde_g"):
        collect.load_study([grid, main_study], algos=["ovde_g", "ovde_q"])
    # --seeds: seed 1 of each; the two dsac runs (seed 0) are not read, so no clash.
    one = collect.load_study([grid, main_study], seeds=[1])
    assert sorted(r.path.name for r in one.runs) == ["g001_1", "ovde_g_1"]


def test_a_filter_or_one_sweep_named_twice_and_the_default_out(tmp_path, capsys, monkeypatch):
    grid, _ = _grid_and_main_study(tmp_path)
    monkeypatch.chdir(tmp_path)
    # A filter writes a subset: not into the default folder, which is the whole sweep's.
    assert main(["plot", str(grid), "--kind", "curves", "--algos", "ovde_g"]) == 2
    _one_error_line(capsys, "--algos / --seeds choose some of the runs", "--out DIR")
    assert main(["table", str(grid), "--seeds", "0"]) == 2
    _one_error_line(capsys, "--algos / --seeds choose some of the runs")
    assert not (tmp_path / "figures").exists() and not (tmp_path / "tables").exists()
    # One sweep named twice is one sweep: its default folder.
    assert main(["plot", str(grid), str(grid) + "/", "--kind", "curves"]) == 0
    assert sorted(p.name for p in (tmp_path / "figures" / "grid").iterdir()) == [
        "curves.pdf", "curves.png"]
    assert "(3 runs)" in capsys.readouterr().out


def test_plot_and_table_of_several_sweeps(tmp_path, capsys):
    grid, main_study = _grid_and_main_study(tmp_path)
    out = tmp_path / "fig"
    assert main(["plot", str(grid), str(main_study), "--algos", "ovde_g", "--kind",
                 "sensitivity", "--key", "ovd.explore_step", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["sensitivity.pdf", "sensitivity.png"]
    assert "(4 runs)" in capsys.readouterr().out
    tab = tmp_path / "tab"
    assert main(["table", str(grid), str(main_study), "--algos", "ovde_g,dsac", "--out",
                 str(tab)]) == 2  # dsac seed 0 twice
    _one_error_line(capsys, "have the same setting, algorithm (dsac)")
    assert main(["table", str(grid), str(main_study), "--algos", " ovde_g ", "--out",
                 str(tab)]) == 0
    rows = list(csv.DictReader((tab / "results.csv").open()))
    assert sorted((r["setting"], r["algorithm"]) for r in rows) == [
        ("ovde/GridChaos-v0 explore_step=0.01", "ovde_g"),
        ("ovde/GridChaos-v0 explore_step=0.1", "ovde_g")]


@pytest.mark.parametrize("command", [["table"], ["plot", "--kind", "curves"]])
@pytest.mark.parametrize("extra,needles", [
    ([], ["2 SWEEP directories are read as one study", "--out DIR"]),
    (["--out", "{out}", "--algos", "ovde_gg"], ["--algos: unknown algorithm(s) ovde_gg",
                                                 "(known: ", "dsac"]),
    (["--out", "{out}", "--algos", ","], ["--algos ',': names no algorithm"]),
    (["--out", "{out}", "--seeds", "0-x"], ["--seeds '0-x': expected a range like 0-4"]),
    (["--out", "{out}", "--algos", "ovde_g", "--seeds", "0,7"],
     ["--seeds: no run of seed 7 in sweep directories", "(its runs' seeds: 0, 1)"]),
])
def test_bad_sweep_lists_and_algos_are_one_line_and_write_nothing(tmp_path, capsys, command,
                                                                  extra, needles):
    grid, main_study = _grid_and_main_study(tmp_path)
    out = tmp_path / "out"
    argv = [command[0], str(grid), str(main_study), *command[1:],
            *[a.replace("{out}", str(out)) for a in extra]]
    assert main(argv) == 2
    _one_error_line(capsys, *needles)
    assert not out.exists()
    assert not Path("tables", "grid").exists() and not Path("figures", "grid").exists()


def test_runtime_ratios(tmp_path):
    root = tmp_path / "s"
    # wall per step: sac 100/1000 = 0.1 and 120/1000 = 0.12 (mean 0.11); dsac 0.165 twice
    # -> 0.165 / 0.11 = 1.5. summary.json wins over the metrics rows (which say 1 s/epoch).
    for seed, wall in enumerate([100.0, 120.0]):
        write_run(root / f"sac{seed}", [0.0] * 10, algo="sac", seed=seed,
                  summary={"wall_s": wall, "env_steps": 1000})
        write_run(root / f"dsac{seed}", [0.0] * 10, seed=seed,
                  summary={"wall_s": 165.0, "env_steps": 1000})
    ((_, (ref, is_sac, rows)),) = figures.runtimes(collect.load_study(root)).items()
    assert (ref, is_sac) == ("sac", True)
    assert [(r.algorithm, r.seeds) for r in rows] == [("sac", 2), ("dsac", 2)]
    assert rows[0].ratio == pytest.approx(1.0)
    assert rows[1].ratio == pytest.approx(1.5)
    # sac seeds 0.1 / 0.11 and 0.12 / 0.11: std |0.02 / 0.11| / sqrt(2)
    assert rows[0].spread == pytest.approx(0.02 / 0.11 / math.sqrt(2))
    # without SAC, relative to the first algorithm; from the metrics rows: dsac 10 s / 1000
    # steps, ovde_g 30 s / 1000 -> 3.0
    root2 = tmp_path / "t"
    write_run(root2 / "a", [0.0] * 10, wall_per_epoch=1.0)
    write_run(root2 / "b", [0.0] * 10, algo="ovde_g", wall_per_epoch=3.0)
    ((_, (ref, is_sac, rows)),) = figures.runtimes(collect.load_study(root2)).items()
    assert (ref, is_sac) == ("dsac", False)
    assert [r.ratio for r in rows] == pytest.approx([1.0, 3.0])


@pytest.mark.parametrize("kind,extra", [("curves", ["--smooth", "3"]),
                                        ("sensitivity", []), ("runtime", [])])
def test_each_plot_kind_writes_png_and_pdf(tmp_path, capsys, kind, extra):
    root = tmp_path / "s"
    for seed in (0, 1):
        for step in (0.01, 0.1):
            write_run(root / f"g{step}_{seed}", ramp(30, seed + 10 * step), algo="ovde_g",
                      seed=seed, **{"ovd.explore_step": step})
        write_run(root / f"sac{seed}", ramp(30, seed), algo="sac", seed=seed,
                  **{"ovd.explore_step": 0.1})
    out = tmp_path / "fig"
    assert main(["plot", str(root), "--kind", kind, "--out", str(out), *extra]) == 0
    assert sorted(p.name for p in out.iterdir()) == [f"{kind}.pdf", f"{kind}.png"]
    png, pdf = (out / f"{kind}.png").read_bytes(), (out / f"{kind}.pdf").read_bytes()
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 5000
    assert pdf.startswith(b"%PDF") and len(pdf) > 1000
    assert f"{kind}.png" in capsys.readouterr().out


# -- bad input --------------------------------------------------------------------------
def _bad_metrics(root: Path, text: str) -> Path:
    d = write_run(root / "r", [1.0, 2.0])
    (d / "metrics.csv").write_text(text)
    return root


@pytest.mark.parametrize("make,args,needles", [
    (lambda r: r / "missing", [], ["does not exist"]),
    (lambda r: (r / "empty" / "sub").mkdir(parents=True) or r / "empty", [],
     ["no run directories"]),
    (lambda r: _bad_metrics(r, "epoch,env_steps,wall_s,eval_return_mean,reached_goal\n"
                               "1,100,1.0,abc,0\n"), [],
     ["metrics.csv line 2", "eval_return_mean='abc' is not a number"]),
    (lambda r: _bad_metrics(r, "epoch,env_steps,eval_return_mean\n1,100,1.0\n"), [],
     ["missing column(s) wall_s, reached_goal"]),
    (lambda r: _bad_metrics(r, "epoch,env_steps,wall_s,eval_return_mean,reached_goal\n"
                               "1,100,1.0,2.0\n"), [], ["line 2: 4 fields, the header has 5"]),
    (lambda r: _bad_metrics(r, "epoch,env_steps,wall_s,eval_return_mean,reached_goal\n"
                               "1,100,1.0,2.0,0\n3,300,3.0,2.0,0\n"), [],
     ["line 3: epoch=3, expected 2"]),
    (lambda r: _bad_metrics(r, ""), [], ["empty (no header row)"]),
])
@pytest.mark.parametrize("command", [["table"], ["plot", "--kind", "curves"]])
def test_bad_sweeps_are_one_line_and_write_nothing(tmp_path, capsys, make, args, needles,
                                                   command):
    root = make(tmp_path)
    out = tmp_path / "out"
    assert main([command[0], str(root), "--out", str(out), *command[1:], *args]) == 2
    _one_error_line(capsys, *needles)
    assert not out.exists()


@pytest.mark.parametrize("args,needles", [
    (["plot", "--kind", "violin"], ["--kind 'violin'", "curves, sensitivity, runtime"]),
    (["plot", "--kind", "sensitivity", "--key", "ovd.betta"],
     ["--key 'ovd.betta'", "not a config key", "ovd.explore_step"]),
    (["plot", "--kind", "curves", "--smooth", "0"], ["--smooth 0"]),
    (["plot", "--kind", "curves", "--spread", "iqr"], ["--spread 'iqr'", "half-std"]),
    (["table", "--format", "md,html"], ["--format 'html'", "md, csv, tex"]),
    (["table", "--metric", "last50"], ["--metric 'last50'", "last100, last8pct"]),
    (["table", "--spread", "var"], ["--spread 'var'"]),
    (["table", "--last", "0"], ["--last 0"]),
    (["table", "--reps", "0"], ["--reps 0"]),
])
def test_bad_options_are_one_line_and_write_nothing(tmp_path, capsys, args, needles):
    root = tmp_path / "s"
    write_run(root / "a", [1.0] * 3, algo="ovde_g", **{"ovd.explore_step": 0.01})
    write_run(root / "b", [1.0] * 3, algo="ovde_g", **{"ovd.explore_step": 0.1})
    out = tmp_path / "out"
    assert main([args[0], str(root), "--out", str(out), *args[1:]]) == 2
    _one_error_line(capsys, *needles)
    assert not out.exists()


def test_sensitivity_needs_one_varying_key(tmp_path, capsys):
    root = tmp_path / "s"
    write_run(root / "a", [1.0], algo="ovde_g")
    assert main(["plot", str(root), "--kind", "sensitivity"]) == 2
    _one_error_line(capsys, "no config key", "--key")
    write_run(root / "b", [1.0], algo="ovde_g", **{"ovd.explore_step": 0.1, "ovd.beta": 1.0})
    assert main(["plot", str(root), "--kind", "sensitivity"]) == 2
    _one_error_line(capsys, "several keys", "ovd.beta, ovd.explore_step")
    assert not (root / "figures").exists()


def test_bad_config_yaml(tmp_path, capsys):
    d = write_run(tmp_path / "s" / "r", [1.0])
    (d / "config.yaml").write_text("algo: [unclosed\n")
    assert main(["table", str(tmp_path / "s")]) == 2
    _one_error_line(capsys, "config.yaml: not valid YAML")
    (d / "config.yaml").write_text("seed: 1\n")
    assert main(["table", str(tmp_path / "s")]) == 2
    _one_error_line(capsys, "config.yaml: no 'algo' setting")


def test_command_modules_import_nothing_heavy():
    heavy = {"torch", "numpy", "matplotlib", "rliable", "pandas", "scipy"}
    for name in ("table", "plot"):
        src = (Path(__file__).parents[1] / "ovde" / "commands" / f"{name}.py").read_text()
        top = []
        for node in ast.parse(src).body:
            if isinstance(node, ast.Import):
                top += [a.name.split(".")[0] for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                top.append((node.module or "").split(".")[0])
        assert top and not heavy & set(top), (name, top)


def test_plot_finished_only_leaves_out_an_unfinished_run(tmp_path, capsys):
    root = tmp_path / "s"
    write_run(root / "done", [1.0] * 3, summary={"wall_s": 3.0, "env_steps": 300})
    write_run(root / "going", [2.0] * 3, seed=1)  # 300 of its 100,000 steps, no summary.json
    assert main(["plot", str(root), "--kind", "curves", "--out", str(tmp_path / "a")]) == 0
    out, err = capsys.readouterr()
    assert "(2 runs)" in out and "going is unfinished" in err
    assert main(["plot", str(root), "--kind", "curves", "--out", str(tmp_path / "b"),
                 "--finished-only"]) == 0
    out, err = capsys.readouterr()
    assert "(1 runs)" in out and "left out (--finished-only)" in err
