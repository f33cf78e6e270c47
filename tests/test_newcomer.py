"""The newcomer's traps of issue 23, each pinned: a misspelt algorithm fails when the Config is
built, metrics.csv's counters are integers, the progress bar shows on a terminal without a
size, ``ovde table`` works without rliable, the preset help lines are whole sentences,
``ovde sweep --dry-run`` prints the cost, analysis output stays out of run directories."""

from __future__ import annotations

import os
import re
import select
import sys

import pytest
from helpers import one_error_line

import ovde
from ovde.cli import build_parser, main
from ovde.config import ConfigError
from ovde.estimate import Rates, busy_note, estimate_seconds, format_duration, measure

TINY = dict(env_id="ovde/GridChaos-v0", total_steps=200, steps_per_epoch=100,
            learning_starts=50, batch_size=16, buffer_size=500, hidden_sizes=(8, 8),
            n_quantiles=4, eval_episodes=1, torch_threads=1, env_kwargs={"max_steps": 20})


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    root = tmp_path_factory.mktemp("newcomer") / "study"
    for algo in ("dsac", "ovde_g"):
        ovde.train(ovde.Config(algo=algo, **TINY), root / algo)  # type: ignore[arg-type]
    return root


def test_a_misspelt_algorithm_fails_when_the_config_is_built():
    with pytest.raises(ConfigError, match=r"algo='ovde_gg': unknown algorithm; choose one of "
                                          r"doac, dsac, dsac_rnd, ovde_g, "):
        ovde.Config(algo="ovde_gg")


def test_metrics_csv_writes_epochs_and_steps_as_integers(study):
    lines = (study / "dsac" / "metrics.csv").read_text().splitlines()
    assert lines[0].startswith("epoch,env_steps,wall_s,")
    assert lines[1].startswith("1,100,") and lines[2].startswith("2,200,")


def test_the_bar_shows_on_a_terminal_that_reports_no_size():
    from ovde.progress import Progress

    master, slave = os.openpty()  # a fresh pty reports 0 rows x 0 columns
    try:
        assert os.get_terminal_size(slave).columns == 0
        stream = os.fdopen(slave, "w", buffering=1, closefd=False)
        p = Progress(total=1000, mode="auto", stream=stream)
        assert p.mode == "bar"
        p.update(500, 5, 1.25)
        p.close()
        stream.flush()
        # The kernel hands the slave's writes to the master asynchronously: one read can come
        # before the later writes have arrived (seen on a loaded machine). Read until the text
        # is there or nothing more comes within 5 s.
        out = ""
        while "500/1000" not in out and select.select([master], [], [], 5.0)[0]:
            out += os.read(master, 65536).decode(errors="replace")
    finally:
        os.close(master)
        os.close(slave)
    assert "500/1000" in out and "50%" in out


def test_table_without_rliable_prints_the_results_and_names_the_extra(study, tmp_path,
                                                                       monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setitem(sys.modules, "rliable", None)  # import rliable raises ImportError
    assert main(["table", str(study), "--reps", "20"]) == 0
    cap = capsys.readouterr()
    assert "| ovde/GridChaos-v0 max_steps=20 | dsac | last 100 | 2 | 0.00 |" in cap.out
    assert "| ovde_g |" in cap.out and "IQM" not in cap.out
    assert "IQM and PI left out: they need rliable" in cap.err
    assert "pip install 'ovde[analysis]'" in cap.err
    written = sorted(p.name for p in (tmp_path / "tables" / "study").iterdir())
    # the separation tables need numpy only, the survival tables (GridChaos reports the
    # goal) scipy only
    assert written == ["logrank.csv", "logrank.md", "results.csv", "results.md", "results.tex",
                       "separation.csv", "separation.md", "survival.csv", "survival.md"]
    assert not (study / "tables").exists()  # the default: never into the study's directory


def test_inspect_writes_outside_the_run_directory(study, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["inspect", str(study / "ovde_g"), "--figure", "actions"]) == 0
    assert sorted(p.suffix for p in (tmp_path / "inspect" / "ovde_g").iterdir()) == \
        [".csv", ".pdf", ".png"]
    assert not (study / "ovde_g" / "inspect").exists()


def test_preset_help_lines_are_whole_sentences():
    from ovde.presets import describe, preset_names

    for name in preset_names():
        assert describe(name).endswith("."), (name, describe(name))


def test_plot_help_says_curves_are_against_epochs():
    text = " ".join(build_parser()._subparsers._group_actions[0].choices["plot"]  # type: ignore[union-attr]
                    .format_help().split())
    assert "against the epoch" in text and "against env steps" not in text


def test_estimate_arithmetic():
    cfg = ovde.Config(algo="dsac", total_steps=1000, learning_starts=200, steps_per_epoch=100,
                      eval_episodes=2)
    # 200 warm-up steps at 1 ms + 800 learning steps at 10 ms + 10 epochs x 2 episodes x 0.5 s
    assert estimate_seconds(cfg, Rates(0.001, 0.01, 0.5)) == pytest.approx(0.2 + 8.0 + 10.0)
    assert [format_duration(s) for s in (42, 1000, 3 * 3600, 5 * 86400)] == \
        ["42 s", "17 min", "3.0 h", "5.0 days"]


def test_busy_note_scales_the_estimate_to_a_core_per_run():
    idle = [Rates(0.001, 0.01, 0.5, cpu_share=0.9), Rates(0.001, 0.01, 0.5, cpu_share=1.7)]
    assert busy_note(idle, [100.0, 200.0], workers=2) is None  # every probe had its core
    starved = [Rates(0.001, 0.01, 0.5, cpu_share=0.1), Rates(0.001, 0.01, 0.5, cpu_share=0.3)]
    # 100 s x 0.1 + 200 s x 0.3 = 70 s one run at a time, 35 s over 2 workers
    note = busy_note(starved, [100.0, 200.0], workers=2, load=3.5, cores=2)
    assert note == ("note: the timing probes had as little as 10% of a core: this machine is "
                    "busy (load 3.5 on 2 cores), so the times above are too long; with a core "
                    "per run they come to ~70 s one run at a time, ~35 s over 2 workers")
    # a share above 1 (several threads) never scales a run's time up
    assert "~55 s one run" in busy_note(
        [Rates(0, 0, 0, cpu_share=0.1), Rates(0, 0, 0, cpu_share=3.0)], [50.0, 50.0])


def test_the_probe_measures_its_share_of_a_core():
    cfg = ovde.Config(algo="dsac", hidden_sizes=(8, 8), batch_size=16, eval_episodes=1,
                      torch_threads=1)
    rates = measure(cfg)
    assert 0.0 < rates.cpu_share < 1.5  # one thread: at most about one core's CPU time
    assert rates.learn_step_s > rates.warm_step_s > 0.0


def test_sweep_dry_run_prints_runs_steps_and_time(tmp_path, capsys):
    assert main(["sweep", str(tmp_path / "sw"), "--algos", "sac,dsac", "--seeds", "0-1",
                 "--preset", "quickstart", "--budget", "300", "--set", "hidden_sizes=[8,8]",
                 "--set", "learning_starts=100", "--dry-run"]) == 0
    cap = capsys.readouterr()
    lines = cap.out.splitlines()
    assert len([x for x in lines if re.fullmatch(r"\S+__s\d  \(300 steps, ~\d+ s\)", x)]) == 4
    assert "4 runs in" in cap.out and "nothing written" in cap.out
    assert re.search(r"^1,200 env steps; ~\d+ s of run time at the rates just measured here",
                     cap.out, flags=re.M)
    assert "timing 2 configuration(s)" in cap.err  # sac and dsac: one probe each
    assert not (tmp_path / "sw").exists()


def test_onnx_without_its_packages_names_the_extra(study, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "onnxscript", None)
    assert main(["export", str(study / "dsac"), "--format", "onnx", "--out",
                 str(tmp_path / "p.onnx")]) == 2
    one_error_line(capsys.readouterr().err, "--format onnx needs onnx and onnxscript",
                   "pip install 'ovde[export]'")
    assert not (tmp_path / "p.onnx").exists()


def test_eval_progress_goes_to_stderr_only(study, capsys):
    assert main(["eval", str(study / "dsac"), "--episodes", "2"]) == 0
    cap = capsys.readouterr()
    assert cap.out.count("\n") == 4 and "| 2 |" in cap.out
    assert "Traceback" not in cap.err
