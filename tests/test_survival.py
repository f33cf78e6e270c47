"""First success as a censored time-to-event (``ovde.analysis.survival``): the Kaplan-Meier
estimate, its median and 95% interval and the log-rank test against a hand computation on a
small censored sample; ``ovde table`` and ``ovde plot --kind frg`` on a synthetic study of
fake runs with those first-success epochs; the degenerate cases."""

from __future__ import annotations

import csv
import io
import math
import sys

import numpy as np
import pytest
from helpers import one_error_line, write_run

from ovde.analysis import collect, survival
from ovde.cli import main

pytest.importorskip("scipy", minversion="1.11")  # stats.ecdf, stats.logrank

# The sample: 5 runs of A, 5 of B; (time, event), event 0 = never succeeded (censored there).
#   A: 2, 3, 5 succeeded; 8, 8 censored     B: 4 succeeded; 6, 8, 8, 8 censored
A_T, A_E = [2, 3, 5, 8, 8], [1, 1, 1, 0, 0]
B_T, B_E = [4, 6, 8, 8, 8], [1, 0, 0, 0, 0]
Z975 = 1.959963984540054  # the standard normal's 97.5% quantile


def test_kaplan_meier_of_a_hand_computed_sample():
    km = survival.kaplan_meier(A_T, A_E)
    # Kaplan-Meier: S(t) = prod over success epochs t_i <= t of (1 - d_i / n_i), n_i at risk.
    #   t=2: n=5, d=1 -> 4/5 = 0.8;  t=3: n=4 -> 0.8 * 3/4 = 0.6;  t=5: n=3 -> 0.6 * 2/3 = 0.4
    #   t=8: two censored, no success -> 0.4
    assert km.times.tolist() == [2, 3, 5, 8]
    assert km.survival == pytest.approx([0.8, 0.6, 0.4, 0.4], abs=1e-12)
    assert (km.n, km.events, km.censored_times.tolist(), km.followup) == (5, 3, [8, 8], 8)
    assert km.at([0, 1, 2, 4, 5, 100]) == pytest.approx([1, 1, 0.8, 0.6, 0.4, 0.4])
    # The log-log band: Greenwood's G(t) = sum d_i / (n_i (n_i - d_i)),
    #   G(2) = 1/(5*4) = 0.05,  G(3) = 0.05 + 1/(4*3) = 0.133333,  G(5) = G(3) + 1/(3*2) = 0.3;
    #   se = sqrt(G) / |ln S|, k = exp(1.96 se), low = S^k, high = S^(1/k):
    #   t=2: se = 0.223607 / 0.223144 = 1.002076, k = 7.128016 -> 0.8^k = 0.203809,
    #        0.8^(1/k) = 0.969180
    #   t=3: se = 0.365148 / 0.510826 = 0.714820, k = 4.059344 -> 0.125730, 0.881756
    #   t=5: se = 0.547723 / 0.916291 = 0.597761, k = 3.227118 -> 0.051976, 0.752816
    for t, s, g, low, high in ((2, 0.8, 1 / 20, 0.203809, 0.969180),
                               (3, 0.6, 1 / 20 + 1 / 12, 0.125730, 0.881756),
                               (5, 0.4, 1 / 20 + 1 / 12 + 1 / 6, 0.051976, 0.752816)):
        k = math.exp(Z975 * math.sqrt(g) / abs(math.log(s)))
        assert (s ** k, s ** (1 / k)) == pytest.approx((low, high), abs=1e-6)
        i = km.times.tolist().index(t)
        assert (km.low[i], km.high[i]) == pytest.approx((low, high), abs=1e-6)
    # Median: the first epoch with S <= 0.5: S(3) = 0.6, S(5) = 0.4 -> 5.
    # Its interval: the lower bound is 0.204 <= 0.5 already at 2; the upper bound (0.97, 0.88,
    # 0.75, 0.75) never falls to 0.5 -> not reached (inf, "8+").
    assert (km.median, km.median_low, km.median_high) == (5.0, 2.0, math.inf)
    assert (survival.median_text(km), survival.interval_text(km)) == ("5", "[2, 8+]")


def test_median_not_reached_and_exactly_one_half():
    km = survival.kaplan_meier(B_T, B_E)
    # B: S(4) = 4/5 = 0.8, then only censorings: never <= 0.5 -> not reached in 8 epochs.
    # The lower bound at 4 is A's at 2 (same n = 5, d = 1): 0.204 -> the interval's low end 4.
    assert km.survival == pytest.approx([0.8, 0.8, 0.8])
    assert (km.median, km.median_low, km.median_high) == (math.inf, 4.0, math.inf)
    assert (survival.median_text(km), survival.interval_text(km)) == ("8+", "[4, 8+]")
    # S exactly 0.5: 4 runs, successes at 1 and 2 -> S(2) = 3/4 * 2/3 = 0.5 -> median 2 (the
    # first epoch with S <= 0.5, lifelines' convention), up to rounding of 3/4 * 2/3.
    assert survival.kaplan_meier([1, 2, 9, 9], [1, 1, 0, 0]).median == 2.0


def test_logrank_equals_a_hand_computation():
    # At each success epoch t: n = n_A + n_B at risk, d successes; E_A = d n_A / n,
    # V = d (n_A / n)(n_B / n)(n - d) / (n - 1)  (d = 1 everywhere here, so V = n_A n_B / n^2):
    #   t=2 (A): n_A=5, n_B=5: E = 5/10 = 0.5,      V = 25/100 = 0.25
    #   t=3 (A): n_A=4, n_B=5: E = 4/9 = 0.444444,  V = 20/81 = 0.246914
    #   t=4 (B): n_A=3, n_B=5: E = 3/8 = 0.375,     V = 15/64 = 0.234375
    #   t=5 (A): n_A=3, n_B=4: E = 3/7 = 0.428571,  V = 12/49 = 0.244898
    # O_A = 3, E_A = 1.748016, V = 0.976187; z = (3 - 1.748016) / sqrt(0.976187) = 1.267163;
    # two-sided p = 2 (1 - Phi(1.267163)) = 0.205097.
    e = 5 / 10 + 4 / 9 + 3 / 8 + 3 / 7
    v = 25 / 100 + 20 / 81 + 15 / 64 + 12 / 49
    assert (e, v) == pytest.approx((1.748016, 0.976187), abs=1e-6)
    assert (3 - e) / math.sqrt(v) == pytest.approx(1.267163, abs=1e-6)
    res = survival.logrank(A_T, A_E, B_T, B_E)
    assert (res.statistic, res.pvalue, res.reason) == (pytest.approx(1.267163, abs=1e-6),
                                                       pytest.approx(0.205097, abs=1e-6), "")
    swapped = survival.logrank(B_T, B_E, A_T, A_E)   # the sign follows X
    assert (swapped.statistic, swapped.pvalue) == (pytest.approx(-1.267163, abs=1e-6),
                                                   pytest.approx(0.205097, abs=1e-6))


def test_degenerate_cases():
    # All censored: S flat at 1, nothing reached; the log-rank test is undefined, not p = 1.
    km = survival.kaplan_meier([8, 8, 6], [0, 0, 0])
    assert km.survival.tolist() == [1.0, 1.0]
    assert (km.median, km.median_low, km.median_high) == (math.inf,) * 3
    assert (survival.median_text(km), survival.interval_text(km)) == ("8+", "[8+, 8+]")
    res = survival.logrank([8, 8], [0, 0], [8, 6], [0, 0])
    assert math.isnan(res.statistic) and math.isnan(res.pvalue)
    assert res.reason == "no run of either succeeded"
    # A single run that succeeded: S falls to 0 at its epoch; the log-log band is undefined at
    # S = 0 (nan from scipy), kept at its last defined upper value 1 -> [4, 4+].
    one = survival.kaplan_meier([4], [1])
    assert (one.median, one.median_low, one.median_high) == (4.0, 4.0, math.inf)
    assert one.low.tolist() == [0.0] and one.high.tolist() == [1.0]
    # One run each: t=4: n=2, E_x = 1/2, V = 1/4; t=6: only y at risk, V = 0.
    # z = (1 - 0.5) / 0.5 = 1, p = 2 (1 - Phi(1)) = 0.317311.
    res = survival.logrank([4], [1], [6], [1])
    assert (res.statistic, res.pvalue) == (pytest.approx(1.0), pytest.approx(0.317311, abs=1e-6))
    # Both at the same epoch: n = d = 2, V = (n - d) / (n - 1) ... = 0: undefined.
    res = survival.logrank([4], [1], [4], [1])
    assert math.isnan(res.pvalue) and "variance is 0" in res.reason
    assert survival.logrank([], [], [4], [1]).reason == "a sample is empty"
    with pytest.raises(ValueError, match="at least one"):
        survival.kaplan_meier([], [])
    # A success and a censoring at the same epoch: the censored run is at risk there.
    # t=3: n=3, d=1 -> 2/3; t=5: n=1, d=1 -> 0.
    assert survival.kaplan_meier([3, 3, 5], [1, 0, 1]).survival == pytest.approx([2 / 3, 0])


def _study(root, with_summary=True):
    """GridChaos noise S: dsac with A's evaluation first successes, ovde_g with B's; each
    succeeding run has 8 epochs, a censored run as many as its censoring time. Training
    (summary.json's frg_train_epoch): dsac seeds first succeed at 1, 2, 3, 4, 5, ovde_g never.
    Pendulum-v1 (no goal): 2 dsac runs."""
    for algo, ts, es, train in (("dsac", A_T, A_E, [1, 2, 3, 4, 5]),
                                ("ovde_g", B_T, B_E, [None] * 5)):
        for seed, (t, e, tr) in enumerate(zip(ts, es, train, strict=True)):
            epochs = 8 if e else t
            reached = [0.0] * epochs
            if e:
                reached[t - 1] = 0.2    # one of 5 evaluation episodes at epoch t
                reached[-1] = 0.4       # and later again: only the first counts
            summary = ({"algo": algo, "seed": seed, "epochs": epochs, "frg_epoch": t if e
                        else None, "frg_train_epoch": tr} if with_summary else None)
            write_run(root / f"{algo}_s{seed}", [0.0] * epochs, algo=algo, seed=seed,
                      env_kwargs={"noise": "S"}, reached=reached, summary=summary)
    for seed in (0, 1):
        write_run(root / f"pend_s{seed}", [1.0] * 5, seed=seed, env_id="Pendulum-v1",
                  summary={"epochs": 5, "frg_epoch": None, "frg_train_epoch": None})
    return root


def test_table_survival_and_logrank_equal_the_hand_computation(tmp_path, capsys):
    pytest.importorskip("rliable")
    root = _study(tmp_path / "study")
    out = tmp_path / "out"
    assert main(["table", str(root), "--out", str(out), "--reps", "20"]) == 0
    cap = capsys.readouterr()
    assert {"survival.md", "survival.csv", "logrank.md", "logrank.csv"} <= {
        p.name for p in out.iterdir()}
    md = (out / "survival.md").read_text()
    assert md in cap.out and (out / "logrank.md").read_text() in cap.out
    s = "ovde/GridChaos-v0 noise=S"
    # FRG: the minimum over seeds (A: 2; B: 4); KM median and interval as hand-computed above;
    # the default config's warm-up: learning_starts 1000 / 100 steps per epoch = 10 epochs.
    assert f"| {s} | dsac | evaluation | 5 | 3/5 (60%) | 2 | 5 | [2, 8+] | 0 |" in md
    assert f"| {s} | ovde_g | evaluation | 5 | 1/5 (20%) | 4 | 8+ | [4, 8+] | 0 |" in md
    # Training: dsac 1, 2, 3, 4, 5 -> S = 0.8, 0.6, 0.4, 0.2, 0 -> median 3. The band's low
    # end is 0.204 <= 0.5 at 1 (n=5, d=1 as A's at 2); its high end is 0.97, 0.88, 0.75, 0.58
    # at 1-4 and undefined at 5 (S = 0, kept at 0.58): never <= 0.5 -> "5+" (the last
    # observed epoch). ovde_g never: "8+" (its longest run: 8 epochs).
    assert f"| {s} | dsac | training | 5 | 5/5 (100%) | 1 | 3 | [1, 5+] | 0 |" in md
    assert f"| {s} | ovde_g | training | 5 | 0/5 (0%) | 8+ | 8+ | [8+, 8+] | 0 |" in md
    assert "minus 10" in md and "Pendulum" not in md
    rows = list(csv.DictReader(io.StringIO((out / "survival.csv").read_text())))
    assert [(r["algorithm"], r["kind"]) for r in rows] == [
        ("dsac", "evaluation"), ("dsac", "training"), ("ovde_g", "evaluation"),
        ("ovde_g", "training")]
    d = rows[0]
    assert (d["times"], d["events"], d["succeeded"], d["frg_epoch"], d["km_median"],
            d["km_median_low"], d["km_median_high"], d["warmup_epochs"]) == (
        "2;3;5;8;8", "1;1;1;0;0", "3", "2", "5.0", "2.0", "inf", "10")
    assert float(d["share"]) == pytest.approx(0.6)
    lr = {(r["kind"], r["x"], r["y"]): r for r in
          csv.DictReader(io.StringIO((out / "logrank.csv").read_text()))}
    assert set(lr) == {("evaluation", "dsac", "ovde_g"), ("training", "dsac", "ovde_g")}
    ev = lr["evaluation", "dsac", "ovde_g"]
    assert float(ev["statistic"]) == pytest.approx(1.267163, abs=1e-6)
    assert float(ev["pvalue"]) == pytest.approx(0.205097, abs=1e-6)
    # Training, dsac 1..5 against ovde_g censored at 8, 6, 8, 8, 8 (all at risk at 1..5):
    #   E = 5/10 + 4/9 + 3/8 + 2/7 + 1/6 = 1.771825, V = 25/100 + 20/81 + 15/64 + 10/49 + 5/36
    #   = 1.074259; z = (5 - 1.771825) / sqrt(1.074259) = 3.114602, p = 0.001842
    tr = lr["training", "dsac", "ovde_g"]
    assert float(tr["statistic"]) == pytest.approx(3.114602, abs=1e-5)
    assert float(tr["pvalue"]) == pytest.approx(0.001842, abs=1e-6)
    assert f"| {s} | evaluation | dsac | ovde_g | 5 / 5 | 3 / 1 | 1.267 | 0.2051 |" in (
        out / "logrank.md").read_text()
    # The results table is unchanged by it: FRG still the first epoch any seed reached it.
    assert f"| {s} | dsac | last 100 | 8 |" in (out / "results.md").read_text()


def test_a_run_is_censored_at_its_own_epochs_not_the_study_budget(tmp_path):
    # dsac: s0 stopped after 3 epochs without success (censored at 3), s1 first succeeds at 6
    # of 8; ovde_g: s0 at 5 of 8, s1 never in 8. The early censoring comes before the other
    # arm's successes, so censoring it at the budget (8) instead would change every number.
    root = tmp_path / "study"
    for algo, seed, epochs, first in (("dsac", 0, 3, None), ("dsac", 1, 8, 6),
                                      ("ovde_g", 0, 8, 5), ("ovde_g", 1, 8, None)):
        reached = [0.0] * epochs
        if first:
            reached[first - 1] = 0.2
        write_run(root / f"{algo}_s{seed}", [0.0] * epochs, algo=algo, seed=seed,
                  env_kwargs={"noise": "S"}, reached=reached,
                  summary={"epochs": epochs, "frg_epoch": first, "frg_train_epoch": first})
    rows = survival.survival(collect.load_study(root))
    for kind in ("evaluation", "training"):
        d = next(r for r in rows if (r.algorithm, r.kind) == ("dsac", kind))
        assert (d.times.tolist(), d.events.tolist()) == ([3, 6], [False, True])
        # KM: t=3 censored (n 2 -> 1); t=6: n=1, d=1 -> S = 0 (at the budget: n=2, S = 0.5)
        assert d.km.survival.tolist() == [1.0, 0.0] and d.km.median == 6
    # Log-rank, dsac (X) against ovde_g: t=5: at risk X 1, Y 2, one success of Y:
    #   E_x = 1/3, V = 1*2*1*2 / (9*2) = 2/9;  t=6: X 1, Y 1, one success of X: E_x = 1/2,
    #   V = 1/4.  z = (1 - 5/6) / sqrt(17/36) = 0.242536 (censored at 8 it would be -0.242536)
    for pair in survival.logrank_pairs(rows):
        assert pair.test.statistic == pytest.approx(0.242536, abs=1e-6)


def test_training_needs_summary_json_and_envs_without_goal_write_no_survival(tmp_path, capsys):
    root = _study(tmp_path / "study", with_summary=False)
    rows = survival.survival(collect.load_study(root))
    # no summary.json: no training record; evaluation from metrics.csv as before
    assert [(r.algorithm, r.kind) for r in rows] == [("dsac", "evaluation"),
                                                     ("ovde_g", "evaluation")]
    pend = tmp_path / "pend"
    for seed in (0, 1):
        write_run(pend / f"p{seed}", [1.0] * 5, seed=seed, env_id="Pendulum-v1")
    assert survival.survival(collect.load_study(pend)) == []
    out = tmp_path / "out"
    assert main(["table", str(pend), "--out", str(out), "--reps", "20"]) == 0
    assert not {"survival.md", "logrank.md"} & {p.name for p in out.iterdir()}
    assert "Kaplan-Meier" not in capsys.readouterr().out
    # One algorithm with a goal: survival tables, but no pair for a log-rank test
    one = tmp_path / "one"
    write_run(one / "s0", [0.0] * 4, env_kwargs={"noise": "S"}, reached=[0.0, 0.2, 0.0, 0.0])
    assert main(["table", str(one), "--out", str(tmp_path / "out1"), "--reps", "20"]) == 0
    names = {p.name for p in (tmp_path / "out1").iterdir()}
    assert {"survival.md", "survival.csv"} <= names and not {"logrank.md", "logrank.csv"} & names
    assert "Log-rank" not in capsys.readouterr().out
    # ... and into a folder where an earlier study's pairwise tables lie: they go, with a note
    two = tmp_path / "out2"
    assert main(["table", str(_study(tmp_path / "two")), "--out", str(two), "--reps", "20"]) == 0
    assert (two / "logrank.md").is_file()
    capsys.readouterr()
    assert main(["table", str(one), "--out", str(two), "--reps", "20"]) == 0
    assert not (two / "logrank.md").exists() and not (two / "logrank.csv").exists()
    err = capsys.readouterr().err  # two algorithms there, one here: no separation either
    assert "removed separation.md, separation.csv, logrank.md, logrank.csv" in err
    assert (two / "results.md").is_file() and (two / "survival.md").is_file()


def test_plot_frg_writes_png_and_pdf(tmp_path, capsys):
    root = _study(tmp_path / "study")
    out = tmp_path / "fig"
    assert main(["plot", str(root), "--kind", "frg", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["frg.pdf", "frg.png"]
    png = (out / "frg.png").read_bytes()
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 5000
    assert "frg.png" in capsys.readouterr().out
    # the curve drawn is the step function of the estimate
    (row, *_) = survival.survival(collect.load_study(root))
    assert row.km.at(np.array([1, 2, 4, 5])) == pytest.approx([1, 0.8, 0.6, 0.4])


def test_plot_frg_without_a_goal_is_one_error_line(tmp_path, capsys):
    root = tmp_path / "pend"
    write_run(root / "p0", [1.0] * 5, env_id="Pendulum-v1")
    out = tmp_path / "fig"
    assert main(["plot", str(root), "--kind", "frg", "--out", str(out)]) == 2
    cap = capsys.readouterr()
    one_error_line(cap.err, "--kind frg", "reached_goal")
    assert not out.exists()


def test_table_without_scipy_writes_the_rest_and_names_the_extra(tmp_path, capsys,
                                                                 monkeypatch):
    root = _study(tmp_path / "study")
    monkeypatch.setitem(sys.modules, "scipy.stats", None)  # its import raises ImportError
    out = tmp_path / "out"
    assert main(["table", str(root), "--out", str(out), "--reps", "20"]) == 0
    cap = capsys.readouterr()
    assert "survival tables left out: they need scipy >= 1.11" in cap.err
    assert "pip install 'ovde[analysis]'" in cap.err
    assert not {"survival.md", "logrank.md"} & {p.name for p in out.iterdir()}
    assert "results.md" in {p.name for p in out.iterdir()}


def _long_label_study(root):
    """GridChaos S as row S's sweeps: dsac, doac, ovde_g and ovde_g_full, the last two at
    settings that differ in three values, so that their labels carry them ("ovde_g_full
    [explore_step=25, var_eps=1e-12, var_floor=relative]", about 60 characters); two seeds
    each, one succeeding."""
    settings = {"dsac": [{}], "doac": [{}],
                "ovde_g": [{"ovd.explore_step": 0.05, "ovd.var_eps": 1e-6,
                            "ovd.var_floor": "absolute"}],
                "ovde_g_full": [{"ovd.explore_step": 25.0, "ovd.var_eps": 1e-12,
                                 "ovd.var_floor": "relative"}]}
    for algo, variants in settings.items():
        for v, over in enumerate(variants):
            for seed in (0, 1):
                reached = [0.0] * 8
                reached[3 + seed] = 0.2 if seed == 0 else 0.0
                write_run(root / f"{algo}{v}_s{seed}", [0.0] * 8, algo=algo, seed=seed,
                          env_kwargs={"noise": "S"}, reached=reached, **over,
                          summary={"epochs": 8, "frg_epoch": 4 if seed == 0 else None,
                                   "frg_train_epoch": None})
    return root


@pytest.mark.parametrize("kind", ["frg", "curves", "sensitivity"])
def test_legends_stay_inside_their_panels_with_long_algorithm_labels(tmp_path, monkeypatch,
                                                                     kind):
    """Labels that carry a setting and the survival counts are wrapped, so that a legend
    stays inside its panel instead of running into the next (two frg panels side by side)."""
    import matplotlib

    from ovde.analysis import figures

    study = collect.load_study(_long_label_study(tmp_path / "study"))
    drawn = []
    monkeypatch.setattr(figures, "save_figure",
                        lambda fig, out, **kw: drawn.append(fig) or [out.with_suffix(".png")])
    with matplotlib.rc_context(matplotlib.rcParamsDefault):
        if kind == "frg":
            figures.plot_frg(study, tmp_path / kind)
        elif kind == "curves":
            figures.plot_curves(study, tmp_path / kind)
        else:
            figures.plot_sensitivity(study, tmp_path / kind, key="ovd.explore_step")
        (fig,) = drawn
        fig.tight_layout()
        fig.canvas.draw()
        axes = [ax for ax in fig.axes if ax.get_legend() is not None]
        assert axes
        labels = [t.get_text() for ax in axes for t in ax.get_legend().get_texts()]
        assert any("\n" in t for t in labels), labels  # a long one was wrapped
        for ax in axes:
            box, leg = ax.get_window_extent(), ax.get_legend().get_window_extent()
            assert box.x0 - 1 <= leg.x0 and leg.x1 <= box.x1 + 1, (kind, box, leg)
            assert box.y0 - 1 <= leg.y0 and leg.y1 <= box.y1 + 1, (kind, box, leg)
