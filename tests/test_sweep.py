"""``ovde sweep``: the spec's expansion, the shipped suites, bad input, and end-to-end sweeps on
the local pool and on a real local Ray cluster, with workers SIGKILLed before and after their
first checkpoint. Every end-to-end run is compared row by row (all columns but wall_s) with an
uninterrupted run of the same seed: GridChaos runs resume exactly (docs/runs.md)."""

from __future__ import annotations

import ast
import csv
import importlib
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import sweep_faults
from helpers import one_error_line

from ovde import sweep as lib
from ovde.checkpoint import latest_checkpoint
from ovde.cli import main

TINY = {"hidden_sizes": [16, 16], "n_quantiles": 4, "batch_size": 16, "learning_starts": 50,
        "steps_per_epoch": 100, "eval_episodes": 1, "checkpoint_every": 1}
TINY_SPEC = {"algos": ["dsac", "ovde_g"], "envs": ["ovde/GridChaos-v0"], "seeds": [0, 1],
             "set": TINY, "budget": 300}
RUN_IDS = ["dsac__GridChaos-v0__s0", "ovde_g__GridChaos-v0__s0",
           "dsac__GridChaos-v0__s1", "ovde_g__GridChaos-v0__s1"]


def _spec() -> lib.SweepSpec:
    return lib.spec_from_dict(json.loads(json.dumps(TINY_SPEC)))


def _metrics(run_dir: Path) -> list[dict[str, str]]:
    """metrics.csv as written (repr of each float), without the wall_s column."""
    with (run_dir / "metrics.csv").open() as fh:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(fh)]


def _assert_same_as_reference(sweep_dir: Path, reference: Path) -> None:
    for run_id in RUN_IDS:
        rows = _metrics(sweep_dir / "runs" / run_id)
        # 300 steps / 100 per epoch = 3 epochs: each exactly once, in order.
        assert [(r["epoch"], r["env_steps"]) for r in rows] == [
            ("1", "100"), ("2", "200"), ("3", "300")], run_id
        assert rows == _metrics(reference / "runs" / run_id), run_id
        assert (sweep_dir / "runs" / run_id / "summary.json").exists()


def _snapshot(folder: Path) -> dict[str, tuple[bytes, int]]:
    return {str(p.relative_to(folder)): (p.read_bytes(), p.stat().st_mtime_ns)
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _one_error_line(capsys, *needles: str) -> str:
    return one_error_line(capsys.readouterr().err, *needles)


# -- the spec ------------------------------------------------------------------------------------
def test_expand_gives_readable_ids_in_order_and_applies_settings_in_order():
    spec = lib.spec_from_dict({
        "preset": "paper-gridchaos", "algos": "ovde_g,dsac", "seeds": "3-4",
        "envs": ["ovde/GridChaos-v0"],
        "grid": {"ovd.explore_step": [0.01, 0.1], "env_kwargs.noise": ["S", "F"]},
        "set": {"ovd": {"beta": 2.4}, "batch_size": 64}, "budget": 15000})
    plans = lib.expand(spec)
    # 2 algos x 1 env x (2 x 2) grid x 2 seeds = 16 runs; seed outermost, algo innermost.
    assert len(plans) == 16
    assert [p.run_id for p in plans[:3]] == [
        "ovde_g__GridChaos-v0__explore_step=0.01__noise=S__s3",
        "dsac__GridChaos-v0__explore_step=0.01__noise=S__s3",
        "ovde_g__GridChaos-v0__explore_step=0.01__noise=F__s3"]
    assert plans[-1].run_id == "dsac__GridChaos-v0__explore_step=0.1__noise=F__s4"
    cfg = plans[2].config
    assert (cfg.algo, cfg.seed, cfg.env_id) == ("ovde_g", 3, "ovde/GridChaos-v0")
    assert cfg.ovd.explore_step == 0.01
    assert cfg.env_kwargs == {"noise": "F", "noise_model": "mapped"}  # the grid over the preset
    assert cfg.ovd.beta == 2.4 and cfg.batch_size == 64
    assert cfg.total_steps == 15000             # budget over the preset's 135000
    assert cfg.steps_per_epoch == 100 and cfg.buffer_size == 100_000   # the preset
    assert cfg.torch_threads == 1               # the sweep's default (DEFAULT_TORCH_THREADS)
    assert plans[2].grid == {"ovd.explore_step": 0.01, "env_kwargs.noise": "F"}
    # --set torch_threads wins over the sweep's default.
    two = lib.spec_from_dict({"algos": ["sac"], "seeds": [0], "set": {"torch_threads": 2}})
    assert lib.expand(two)[0].config.torch_threads == 2


def test_grid_keys_sharing_a_last_component_keep_their_full_names():
    spec = lib.spec_from_dict({"algos": ["dsac_rnd"], "seeds": [0], "grid": {
        "lr": [0.001], "rnd.lr": [0.01]}})
    assert lib.expand(spec)[0].run_id == "dsac_rnd__GridChaos-v0__lr=0.001__rnd.lr=0.01__s0"


@pytest.mark.parametrize("text,seeds", [
    ("0-4", (0, 1, 2, 3, 4)), ("0,2,5", (0, 2, 5)), ("7", (7,)), (3, (3,)), ([1, 0], (1, 0)),
    (" 2 - 3 ", (2, 3))])
def test_parse_seeds(text, seeds):
    assert lib.parse_seeds(text) == seeds


@pytest.mark.parametrize("text", ["4-0", "a", "1,,2", "-1", [], [1, 1], True, "0-2,5"])
def test_parse_seeds_rejects(text):
    with pytest.raises(lib.ConfigError, match="seeds="):
        lib.parse_seeds(text)


def test_flags_over_a_suite():
    spec = lib.spec_with_flags(lib.load_suite("table5"), seeds="0-1", budget=20000,
                               grid=["env_kwargs.noise=S,A"], sets=["ovd.beta=1.5"],
                               algos="dsac,ovde_g")
    plans = lib.expand(spec)
    assert len(plans) == 2 * 2 * 2              # seeds x noise rows x algos
    assert plans[0].run_id == "dsac__GridChaos-v0__noise=S__s0"
    assert {p.config.total_steps for p in plans} == {20000}
    assert {p.config.ovd.beta for p in plans} == {1.5}


def test_suites_match_the_papers_studies():
    assert lib.suite_names() == ["fig4c", "fig6", "table3", "table5", "table6"]
    t5 = lib.expand(lib.spec_from_dict(lib.load_suite("table5")))
    assert len(t5) == 6 * 4 * 5                 # rows S, A-E x 4 algorithms x 5 seeds
    assert {p.config.env_kwargs["noise"] for p in t5} == set("SABCDE")
    assert {p.algo for p in t5} == {"dsac", "ovde_g", "ovde_q", "doac"}
    # 10,000 warm-up steps, then 1250 training epochs x 100 steps (docs/decisions.md)
    assert {p.config.total_steps for p in t5} == {135_000}
    assert {(p.config.total_steps - p.config.learning_starts) // p.config.steps_per_epoch
            for p in t5} == {1250}
    t6 = lib.expand(lib.spec_from_dict(lib.load_suite("table6")))
    assert len(t6) == 5 * 6 * 5                 # rows F-J x 6 algorithms x 5 seeds
    assert {p.config.env_kwargs["noise"] for p in t6} == set("FGHIJ")
    assert {"ovde_g_mean", "ovde_q_mean"} <= {p.algo for p in t6}
    pytest.importorskip("mujoco")
    t3 = lib.expand(lib.spec_from_dict(lib.load_suite("table3")))
    assert len(t3) == 5 * 5 * 5                 # 5 noisy tasks x 5 algorithms x 5 seeds
    epochs = {p.env: (p.config.total_steps - p.config.learning_starts) // p.config.steps_per_epoch
              for p in t3}
    # Table 3's training epochs of 100 steps (horizon 100) after the 10,000-step warm-up.
    assert epochs == {"NoisyAnt-v1": 2500, "NoisyHalfCheetah-v1": 1250, "NoisyHopper-v1": 1250,
                      "NoisyPusher-v1": 1250, "NoisyInvertedDoublePendulum-v1": 300}
    assert {p.config.learning_starts for p in t3} == {10_000}
    assert {p.config.env_kwargs["horizon"] for p in t3} == {100}
    f4 = lib.expand(lib.spec_from_dict(lib.load_suite("fig4c")))
    assert sorted({p.config.ovd.explore_step for p in f4}) == [
        0.0005, 0.01, 0.025, 0.05, 0.075, 0.1, 0.25, 0.4, 0.8]    # Fig. 4's caption
    assert len(f4) == 9 * 5 and {p.config.env_id for p in f4} == {"ovde/NoisyAnt-v1"}
    f6 = lib.expand(lib.spec_from_dict(lib.load_suite("fig6")))
    assert [p.algo for p in f6] == ["sac", "dsac", "doac", "ovde_g", "ovde_q"]
    assert {p.seed for p in f6} == {0}          # "1 trial of each algorithm" (App. E.1)
    assert {p.config.total_steps for p in f6} == {10_000 + 2500 * 100}   # Table 3's Noisy Ant
    assert {p.config.total_steps for p in f4} == {10_000 + 1250 * 100}   # "total 1250 epoch"


def test_index_is_always_readable_while_it_is_rewritten(tmp_path):
    path = tmp_path / "sweep.json"
    lib.write_index(path, {"n": 0, "pad": "x" * 50_000})
    errors, reads, stop = [], [0], threading.Event()

    def reader():
        while not stop.is_set():
            try:
                json.loads(path.read_text())
                reads[0] += 1
            except ValueError as exc:
                errors.append(exc)

    t = threading.Thread(target=reader)
    t.start()
    for i in range(200):
        lib.write_index(path, {"n": i, "pad": "x" * (50_000 + i)})
    stop.set()
    t.join()
    assert errors == [] and reads[0] > 0
    assert json.loads(path.read_text())["n"] == 199
    assert [p.name for p in tmp_path.iterdir()] == ["sweep.json"]    # no temporary left


def test_last_epoch_reads_the_last_complete_row(tmp_path):
    from ovde.sweep.report import last_epoch

    m = tmp_path / "metrics.csv"
    assert last_epoch(m) is None  # no file yet
    m.write_text("epoch,env_steps,wall_s\n")
    assert last_epoch(m) is None  # the header only
    m.write_text("epoch,env_steps,wall_s\n1,100,0.5\n2,200,1.0\n3,30")  # row 3 half written
    assert last_epoch(m) == 2
    m.write_text("epoch,env_steps\n" + "".join(f"{e},{100 * e}\n" for e in range(1, 20001)))
    assert last_epoch(m) == 20000  # read from the tail of a file larger than it


def test_a_sweep_without_a_terminal_prints_its_running_runs_every_heartbeat(tmp_path, capsys):
    from ovde.sweep.state import SweepState

    spec = _spec()
    state = SweepState(tmp_path, spec, lib.expand(spec), None, "local", quiet=False,
                           source=None)
    assert not state.reporter.beat_due()  # stderr is captured, not a tty; the interval not up
    state.reporter.heartbeat_s = 0.0
    run_a, run_b, run_c = RUN_IDS[:3]
    for run_id in (run_a, run_b):
        state.index["runs"][run_id]["status"] = "running"
    (tmp_path / "runs" / run_a).mkdir(parents=True)
    (tmp_path / "runs" / run_a / "metrics.csv").write_text("epoch,env_steps\n1,100\n2,200\n")
    state.poll_running([])
    err = capsys.readouterr().err.splitlines()
    # budget 300 at 100 steps an epoch: 3 epochs; run_b has written nothing yet; run_c pending
    assert err == [f"[ovde sweep] running {run_a}: epoch 2/3 (67%)",
                   f"[ovde sweep] running {run_b}: starting"]
    assert run_c not in "".join(err)
    quiet = SweepState(tmp_path, spec, lib.expand(spec), None, "local", quiet=True,
                           source=None)
    quiet.reporter.heartbeat_s = 0.0
    assert not quiet.reporter.beat_due()


def test_eta_counts_the_epochs_done_in_this_invocation_not_the_runs(tmp_path, capsys):
    # Four runs of 3 epochs; run_a resumes at epoch 1 of 3. When it finishes after 100 s, this
    # invocation has done 2 epochs and 9 are left (the other three): ETA 100 * 9 / 2 = 450 s.
    # (Per finished run it would be 100 * 3 = 300 s, and far less had run_a resumed at 2.)
    import time

    from ovde.sweep.state import SweepState

    spec = _spec()
    run_a = RUN_IDS[0]
    (tmp_path / "runs" / run_a).mkdir(parents=True)
    (tmp_path / "runs" / run_a / "metrics.csv").write_text("epoch,env_steps\n1,100\n")
    state = SweepState(tmp_path, spec, lib.expand(spec), None, "local", quiet=False,
                       source=None)
    assert state.eta_s() is None  # nothing done yet in this invocation
    state.reporter.t0 = time.monotonic() - 100.0
    state.finish({"run_id": run_a, "status": "done", "wall_s": 150.0, "end": "now"})
    assert state.eta_s() == pytest.approx(450.0, rel=1e-3)
    err = capsys.readouterr().err
    assert "| ETA 0:07:30" in err or "| ETA 0:07:31" in err, err
    # A run that goes back (resumed from an earlier checkpoint, or restarted) counts from there:
    # run_b was at 2 when the sweep started, restarts and reaches 1; run_c fails after 1
    # (its work counts as done, none of it as left). Done: 2 (run_a) + 1 + 1 = 4 epochs in
    # 100 s; left: run_b 2 + run_d 3 = 5 epochs: ETA 125 s.
    run_b, run_c, run_d = RUN_IDS[1:]
    for rid in (run_b, run_c):
        (tmp_path / "runs" / rid).mkdir(parents=True)
    (tmp_path / "runs" / run_b / "metrics.csv").write_text("epoch,env_steps\n1,100\n2,200\n")
    state = SweepState(tmp_path, spec, lib.expand(spec), None, "local", quiet=False,
                       source=None)
    state.reporter.t0 = time.monotonic() - 100.0
    (tmp_path / "runs" / run_b / "metrics.csv").write_text("epoch,env_steps\n")
    assert state.eta_s() is None  # run_b went back to 0: nothing done since
    (tmp_path / "runs" / run_b / "metrics.csv").write_text("epoch,env_steps\n1,100\n")
    (tmp_path / "runs" / run_c / "metrics.csv").write_text("epoch,env_steps\n1,100\n")
    state.index["runs"][run_a]["status"] = "done"
    state.index["runs"][run_c]["status"] = "failed"
    assert state.eta_s() == pytest.approx(125.0, rel=1e-3)


def test_the_bar_shows_the_sweeps_eta_not_tqdms(monkeypatch, capsys):
    # On a terminal, tqdm's own "remaining" would divide by runs finished since the start;
    # the bar drops it and carries the sweep's estimate in its postfix.
    import sys

    from ovde.sweep.report import Reporter

    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    rep = Reporter(total=4, initial=1, quiet=False)
    assert rep.bar is not None
    counts = {"done": 2, "running": 1, "failed": 0, "pending": 1}
    rep.finished("done    run_a  final eval return 0.00  wall 1.0 s", counts, 450.0)
    rep.bar.refresh()
    rep.close()
    cap = capsys.readouterr()
    assert "done    run_a" in cap.out
    last = cap.err.replace("\r", "\n").strip().splitlines()[-1]
    assert "2/4" in last and "ETA 0:07:30" in last and "<" not in last, last


def test_the_cli_module_imports_nothing_heavy_at_module_level():
    tree = ast.parse(Path(importlib.import_module("ovde.commands.sweep").__file__).read_text())
    names = set()
    for node in tree.body:
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            names.add(node.module or "")
    assert names == {"__future__", "argparse", "signal", "sys", "ovde.sweep.spec"}


def test_the_spec_module_and_the_sweep_command_import_no_torch():
    """``ovde.sweep.spec`` (and so ``ovde sweep --help``'s list of suites) loads no torch; the
    rest of ``ovde.sweep`` loads on first use of its names."""
    code = ("import sys, ovde.sweep.spec, ovde.sweep, ovde.commands.sweep; "
            "assert 'torch' not in sys.modules, 'torch imported'; "
            "assert ovde.sweep.suite_names() == ovde.sweep.spec.suite_names(); "
            "assert 'torch' not in sys.modules; "
            "ovde.sweep.run_sweep; assert 'torch' in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


# -- bad input -----------------------------------------------------------------------------------
TINY_FLAGS = ["--set", "hidden_sizes=[16,16]", "--set", "learning_starts=50", "--budget", "300"]


@pytest.mark.parametrize("args,needles", [
    (["--suite", "table99"], ["--suite 'table99'", "unknown suite", "table5"]),
    (["--algos", "dsac,ppo"], ["algo='ppo'", "unknown algorithm"]),
    (["--algos", "dsac", "--set", "ovd.betta=1"], ["unknown setting 'ovd.betta'"]),
    (["--algos", "dsac", "--grid", "nope=1,2"], ["unknown setting 'nope'"]),
    (["--algos", "dsac", "--grid", "ovd.explore_step="], ["--grid", "non-empty"]),
    (["--algos", "dsac", "--envs", "ovde/NoSuch-v0"], ["env_id='ovde/NoSuch-v0'"]),
    (["--algos", "dsac", "--seeds", "5-1"], ["seeds='5-1'"]),
    # A budget below the warm-up: the config's own check of the two settings together.
    (["--algos", "dsac", "--budget", "40", "--set", "learning_starts=50", "--set",
      "batch_size=16"],
     ["learning_starts=50 with total_steps=40", "no update would ever happen"]),
    ([], ["--algos is required"]),
    (["--suite", "table5", "--spec", "x.yaml"], None),   # argparse: mutually exclusive
])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys, args, needles):
    sweep_dir = tmp_path / "sweep"
    if needles is None:
        with pytest.raises(SystemExit) as exc:
            main(["sweep", str(sweep_dir), *args])
        assert exc.value.code == 2
    else:
        assert main(["sweep", str(sweep_dir), *TINY_FLAGS, *args]) == 2
        _one_error_line(capsys, *needles)
    assert not sweep_dir.exists()


@pytest.mark.parametrize("text,needles", [
    ("algos: [dsac\n", ["not valid YAML"]),
    ("algos: [dsac]\nseed: [0]\n", ["unknown key 'seed'", "seeds"]),
    ("envs: [ovde/GridChaos-v0]\n", ["'algos' is required"]),
    ("algos: [dsac]\ngrid: {ovd.beta: 1.0}\n", ["grid ovd.beta=1.0", "list"]),
    ("- dsac\n", ["expected a mapping"]),
    ("algos: [dsac]\nenvs: [{env_id: ovde/GridChaos-v0, sett: {}}]\n", ["unknown key 'sett'"]),
])
def test_malformed_spec_file(tmp_path, capsys, text, needles):
    spec = tmp_path / "spec.yaml"
    spec.write_text(text)
    sweep_dir = tmp_path / "sweep"
    assert main(["sweep", str(sweep_dir), "--spec", str(spec)]) == 2
    _one_error_line(capsys, *needles)
    assert not sweep_dir.exists()


def test_missing_ray_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)     # `import ray` raises ImportError
    assert main(["sweep", str(tmp_path / "s"), "--algos", "dsac", "--backend", "ray",
                 *TINY_FLAGS]) == 2
    _one_error_line(capsys, "pip install 'ovde[ray]'")
    assert not (tmp_path / "s").exists()


def test_a_non_empty_directory_without_an_index_is_refused_and_untouched(tmp_path, capsys):
    sweep_dir = tmp_path / "sweep"
    sweep_dir.mkdir()
    (sweep_dir / "notes.txt").write_text("precious\n")
    before = _snapshot(sweep_dir)
    assert main(["sweep", str(sweep_dir), "--algos", "dsac", *TINY_FLAGS]) == 2
    _one_error_line(capsys, "has no sweep.json")
    assert _snapshot(sweep_dir) == before


# -- end to end ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> dict:
    """The tiny sweep, uninterrupted, on the local pool (2 workers), while a thread reads the
    index every few milliseconds."""
    sweep_dir = tmp_path_factory.mktemp("reference") / "sweep"
    seen, errors, stop = set(), [], threading.Event()

    def reader():
        while not stop.is_set():
            try:
                index = json.loads((sweep_dir / "sweep.json").read_text())
            except FileNotFoundError:
                continue
            except ValueError as exc:
                errors.append(exc)
                continue
            seen.update(r["status"] for r in index["runs"].values())
            time.sleep(0.005)   # leave the CPU to the workers

    t = threading.Thread(target=reader)
    t.start()
    try:
        result = lib.run_sweep(sweep_dir, _spec(), workers=2, quiet=True)
    finally:
        stop.set()
        t.join()
    return {"dir": sweep_dir, "result": result, "seen": seen, "errors": errors}


@pytest.mark.slow
@pytest.mark.xdist_group("sweep_end_to_end")
def test_local_sweep_writes_ordinary_run_dirs_and_an_index(reference, capsys):
    sweep_dir, result = reference["dir"], reference["result"]
    assert result.ok and result.counts == {"pending": 0, "running": 0, "done": 4, "failed": 0}
    index = lib.read_index(sweep_dir)
    assert list(index["runs"]) == RUN_IDS
    assert index["spec"] == json.loads(json.dumps(_spec().to_dict()))
    for run_id, r in index["runs"].items():
        assert r["status"] == "done" and r["error"] is None and r["attempts"] == 1
        assert r["host"] and r["start"] <= r["end"]
        files = {p.name for p in (sweep_dir / "runs" / run_id).iterdir()}
        assert {"config.yaml", "metrics.csv", "summary.json", "checkpoints"} <= files
        summary = json.loads((sweep_dir / "runs" / run_id / "summary.json").read_text())
        assert r["final_eval_return"] == summary["final_eval_return"]
        assert summary["env_steps"] == 300
    _assert_same_as_reference(sweep_dir, sweep_dir)       # 3 rows each, in order
    # The index was read while the sweep ran: always valid JSON, seen before and after.
    assert reference["errors"] == [] and {"pending", "done"} <= reference["seen"]

    # Rerunning the same command skips every finished run and changes none of its files.
    runs_before = _snapshot(sweep_dir / "runs")
    capsys.readouterr()
    assert main(["sweep", str(sweep_dir), "--spec", str(_write_spec(sweep_dir.parent))]) == 0
    out = capsys.readouterr().out
    assert "4 runs, 4 done (4 already finished), 0 failed" in out
    assert _snapshot(sweep_dir / "runs") == runs_before


def _write_spec(folder: Path, **changes) -> Path:
    import yaml

    path = folder / "spec.yaml"
    path.write_text(yaml.safe_dump({**TINY_SPEC, **changes}))
    return path


@pytest.mark.slow
@pytest.mark.xdist_group("sweep_end_to_end")
def test_a_directory_of_another_spec_is_refused_and_untouched(reference, tmp_path, capsys):
    sweep_dir = tmp_path / "sweep"
    shutil.copytree(reference["dir"], sweep_dir)
    before = _snapshot(sweep_dir)
    assert main(["sweep", str(sweep_dir), "--spec", str(_write_spec(tmp_path, seeds=[0, 1, 2]))
                 ]) == 2
    _one_error_line(capsys, "different spec", "differs in: seeds")
    assert main(["sweep", str(sweep_dir), "--algos", "dsac", "--seeds", "0-1"]) == 2
    _one_error_line(capsys, "different spec")
    assert _snapshot(sweep_dir) == before


@pytest.mark.slow
@pytest.mark.xdist_group("sweep_end_to_end")
def test_local_sweep_with_a_killed_worker_resumes_to_identical_metrics(reference, tmp_path,
                                                                       monkeypatch):
    """One worker, so the order is fixed: dsac s0, ovde_g s0, dsac s1, ovde_g s1."""
    kills = tmp_path / "kills"
    kills.mkdir()
    for key, value in sweep_faults.environment(kills).items():
        monkeypatch.setenv(key, value)
    sweep_dir = tmp_path / "sweep"
    runs = sweep_dir / "runs"

    # 1: ovde_g s0 is SIGKILLed at the end of epoch 2, after epoch 1's checkpoint.
    (kills / "ovde_g__GridChaos-v0__s0@2").touch()
    first = lib.run_sweep(sweep_dir, _spec(), workers=1, quiet=True)
    assert not first.ok and list(kills.iterdir()) == []        # the kill happened
    killed = first.index["runs"]["ovde_g__GridChaos-v0__s0"]
    assert killed["status"] == "failed" and "worker process" in killed["error"]
    assert first.index["runs"]["dsac__GridChaos-v0__s0"]["status"] == "done"
    assert latest_checkpoint(runs / "ovde_g__GridChaos-v0__s0" / "checkpoints")[1][
        "env_steps"] == 100
    assert len(_metrics(runs / "ovde_g__GridChaos-v0__s0")) == 2   # a row past the checkpoint

    # 2: rerun; ovde_g s0 resumes from step 100; dsac s1 is killed at the end of epoch 1,
    # before its first checkpoint (metrics.csv has a row, checkpoints/ no manifest).
    (kills / "dsac__GridChaos-v0__s1@1").touch()
    second = lib.run_sweep(sweep_dir, _spec(), workers=1, quiet=True)
    assert not second.ok and list(kills.iterdir()) == []
    assert second.skipped == ["dsac__GridChaos-v0__s0"]
    assert second.index["runs"]["ovde_g__GridChaos-v0__s0"]["status"] == "done"
    assert second.index["runs"]["ovde_g__GridChaos-v0__s0"]["resumed_from"] == 100
    assert second.index["runs"]["dsac__GridChaos-v0__s1"]["status"] == "failed"
    assert latest_checkpoint(runs / "dsac__GridChaos-v0__s1" / "checkpoints") is None
    assert len(_metrics(runs / "dsac__GridChaos-v0__s1")) == 1

    # 3: rerun; dsac s1 is cleared and starts fresh; everything completes.
    third = lib.run_sweep(sweep_dir, _spec(), workers=1, quiet=True)
    assert third.ok
    assert third.index["runs"]["dsac__GridChaos-v0__s1"]["resumed_from"] is None
    assert third.index["runs"]["dsac__GridChaos-v0__s1"]["attempts"] == 3
    _assert_same_as_reference(sweep_dir, reference["dir"])


@pytest.fixture(scope="module")
def ray_cluster(tmp_path_factory):
    """A real local Ray cluster (raylet, GCS and worker processes; not local mode) with two
    CPUs. Its workers inherit the environment, so the kill folder is set before it starts."""
    ray = pytest.importorskip("ray")
    kills = tmp_path_factory.mktemp("ray_kills")
    armed = sweep_faults.environment(kills)
    old = {key: os.environ.get(key) for key in armed}
    os.environ.update(armed)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             object_store_memory=100 * 1024**2)
    try:
        yield kills
    finally:
        ray.shutdown()
        for key, value in old.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


@pytest.mark.slow
@pytest.mark.xdist_group("sweep_end_to_end")
def test_ray_sweep_gives_the_same_metrics_as_the_local_pool(reference, ray_cluster, tmp_path):
    sweep_dir = tmp_path / "sweep"
    result = lib.run_sweep(sweep_dir, _spec(), backend="ray", quiet=True)
    assert result.ok and result.index["backend"] == "ray"
    assert result.index["ray"]["cluster_cpus"] == 2
    _assert_same_as_reference(sweep_dir, reference["dir"])


@pytest.mark.slow
@pytest.mark.xdist_group("sweep_end_to_end")
def test_ray_retries_a_killed_worker_and_the_task_resumes(reference, ray_cluster, tmp_path):
    kills = ray_cluster
    # ovde_g s0 dies after its first checkpoint (end of epoch 2), dsac s1 before it (epoch 1).
    (kills / "ovde_g__GridChaos-v0__s0@2").touch()
    (kills / "dsac__GridChaos-v0__s1@1").touch()
    sweep_dir = tmp_path / "sweep"
    result = lib.run_sweep(sweep_dir, _spec(), backend="ray", quiet=True)
    assert list(kills.iterdir()) == []                 # both workers killed themselves
    assert result.ok                                  # Ray retried both tasks: one call
    runs = result.index["runs"]
    assert all(r["attempts"] == 1 for r in runs.values())   # no retry loop of ours
    assert runs["ovde_g__GridChaos-v0__s0"]["resumed_from"] == 100
    assert runs["dsac__GridChaos-v0__s1"]["resumed_from"] is None
    _assert_same_as_reference(sweep_dir, reference["dir"])


@pytest.mark.slow
@pytest.mark.xdist_group("sweep_end_to_end")
def test_a_failed_run_is_one_line_in_the_index_and_the_sweep_goes_on(ray_cluster, tmp_path,
                                                                     capsys):
    torch = pytest.importorskip("torch")
    if torch.cuda.is_available():
        pytest.skip("needs a machine without a GPU (the failing run asks for cuda)")
    sweep_dir = tmp_path / "sweep"
    code = main(["sweep", str(sweep_dir), "--algos", "dsac", "--seeds", "0",
                 "--grid", "device=cpu,cuda", "--backend", "ray", "--gpus-per-run", "0",
                 *TINY_FLAGS, "--set", "steps_per_epoch=100", "--set", "eval_episodes=1"])
    assert code == 1                               # a run failed: non-zero, not bad input
    out = capsys.readouterr().out
    bad, good = "dsac__GridChaos-v0__device=cuda__s0", "dsac__GridChaos-v0__device=cpu__s0"
    assert f"failed  {bad}  device='cuda': no CUDA device" in out
    assert f"done    {good}" in out
    assert "1 done, 1 failed" in out.splitlines()[-1]
    runs = lib.read_index(sweep_dir)["runs"]
    assert runs[good]["status"] == "done"
    assert runs[bad]["status"] == "failed" and "\n" not in runs[bad]["error"]
    assert runs[bad]["error"].startswith("device='cuda': no CUDA device")
    assert "Traceback" in (sweep_dir / "errors" / f"{bad}.txt").read_text()


def _children(pid: int) -> set[int]:
    """The direct children of ``pid`` (Linux /proc)."""
    out: set[int] = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        out.update(int(c) for c in (task / "children").read_text().split())
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"


@pytest.mark.slow
@pytest.mark.xdist_group("sweep_end_to_end")
@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP],
                         ids=["SIGTERM", "SIGINT", "SIGHUP"])
def test_a_signal_to_the_sweep_alone_stops_its_runs_with_a_checkpoint(tmp_path, signum):
    """``kill <sweep pid>`` (the parent only, as a scheduler or ``kill`` sends it): the parent
    forwards SIGTERM to its workers, each run finishes its step and writes a checkpoint, and
    the sweep exits 128 + signum at once, not when the runs would end (their budget is hours
    here), leaving no worker behind. Four runs on two workers, so the pool has queued tasks
    when the signal comes (they must not start). Periodic checkpoints are off, so the
    checkpoints found are the signal's."""
    import yaml

    spec = {**TINY_SPEC, "seeds": [0, 1], "budget": 10_000_000,
            "set": {**TINY, "checkpoint_every": 10**6, "checkpoint_every_s": 10**6}}
    (tmp_path / "spec.yaml").write_text(yaml.safe_dump(spec))
    sweep_dir = tmp_path / "sweep"
    proc = subprocess.Popen([sys.executable, "-m", "ovde.cli", "sweep", str(sweep_dir),
                             "--spec", str(tmp_path / "spec.yaml"), "--workers", "2",
                             "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    runs = [sweep_dir / "runs" / r for r in ("dsac__GridChaos-v0__s0",
                                             "ovde_g__GridChaos-v0__s0")]
    workers: set[int] = set()
    try:
        deadline = time.monotonic() + 120
        while not all(len(_metrics(r)) >= 2 if (r / "metrics.csv").exists() else False
                      for r in runs):                     # both runs past their first epoch
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.2)
        workers = _children(proc.pid)
        assert len(workers) >= 2
        assert all(latest_checkpoint(r / "checkpoints") is None for r in runs)
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=60)
        deadline = time.monotonic() + 10
        while any(_alive(w) for w in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        survivors = {w for w in workers if _alive(w)}   # before the clean-up below
    finally:  # a failing test leaves no process behind (runs of 10^7 steps)
        for pid in ({proc.pid} if proc.poll() is None else set()) | workers:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
    assert proc.returncode == 128 + signum, err
    assert f"interrupted by {signal.Signals(signum).name}" in err and "Traceback" not in err
    for r in runs:
        found = latest_checkpoint(r / "checkpoints")
        assert found is not None, r.name                   # written on the signal
        rows = _metrics(r)
        assert float(rows[-1]["env_steps"]) <= found[1]["env_steps"] < 10_000_000
    index = lib.read_index(sweep_dir)["runs"]
    assert list(index) == RUN_IDS
    for r in index.values():
        assert r["status"] == "failed" and r["error"].startswith("interrupted ("), r
    assert not survivors, "a worker outlived the sweep"


# -- Reliability II (issue 26): a second sweep, a killed parent ---------------------------------
LONG_SPEC = {"algos": ["dsac"], "envs": ["ovde/GridChaos-v0"], "seeds": [0],
             "set": {**TINY, "hidden_sizes": [8, 8]}, "budget": 10_000_000}
LONG_RUN = "dsac__GridChaos-v0__s0"


def _start_long_sweep(tmp_path: Path) -> tuple[subprocess.Popen[str], list[str], Path]:
    import yaml

    (tmp_path / "s.yaml").write_text(yaml.safe_dump(LONG_SPEC))
    sweep_dir = tmp_path / "sw"
    cmd = [sys.executable, "-m", "ovde.cli", "sweep", str(sweep_dir), "--spec",
           str(tmp_path / "s.yaml"), "--workers", "1", "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    return proc, cmd, sweep_dir


def _wait_for(cond, proc: subprocess.Popen[str], timeout: float = 120) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.1)


def _kill_group(proc: subprocess.Popen[str], *pids: int) -> None:
    """Leave nothing behind: the sweep's session and the given pids, SIGKILLed."""
    for target in (lambda: os.killpg(proc.pid, signal.SIGKILL),
                   *[(lambda p=p: os.kill(p, signal.SIGKILL)) for p in pids]):
        try:
            target()
        except (ProcessLookupError, PermissionError):
            pass
    if proc.poll() is None:
        proc.wait(timeout=10)


@pytest.mark.slow
@pytest.mark.xdist_group("sweep_end_to_end")
@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_a_second_sweep_on_the_same_directory_is_refused_and_deletes_nothing(tmp_path):
    """Issue 26, case 2, with two real processes: while the first sweep writes its run, the
    same command again is refused in one line naming the holder (the sweep directory's lock),
    and the first's run directory loses nothing (on d403bc1 the second's worker deleted it)."""
    proc, cmd, sweep_dir = _start_long_sweep(tmp_path)
    run = sweep_dir / "runs" / LONG_RUN
    workers: set[int] = set()
    try:
        _wait_for(lambda: (run / "metrics.csv").exists() and len(_metrics(run)) >= 2, proc)
        workers = _children(proc.pid)
        before = {p.name for p in run.iterdir()}
        rows = len(_metrics(run))
        second = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        assert second.returncode == 2, second.stderr
        one_error_line(second.stderr, str(sweep_dir), "in use by another ovde process",
                       f"pid {proc.pid}")
        assert {p.name for p in run.iterdir()} >= before >= {"config.yaml", "metrics.csv"}
        assert (run / "config.yaml").exists() and len(_metrics(run)) >= rows
        assert proc.poll() is None                             # the first goes on
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        _kill_group(proc, *workers)
    assert proc.returncode == 128 + signal.SIGTERM, err
    found = latest_checkpoint(run / "checkpoints")
    assert found is not None
    epochs = [float(r["epoch"]) for r in _metrics(run)]
    assert epochs == [float(e) for e in range(1, len(epochs) + 1)]   # never restarted
    assert not (sweep_dir / ".lock").exists() and not (run / ".lock").exists()


def test_a_run_directory_held_by_another_process_is_never_cleared(tmp_path):
    """A run directory with no checkpoint is cleared for a fresh start only by a process that
    holds its lock: held by another process, the task fails with the holder named and every
    file stays (on d403bc1 ``run_task`` deleted it before taking any lock)."""
    run_dir = tmp_path / "runs" / "r"
    run_dir.mkdir(parents=True)
    (run_dir / "config.yaml").write_text("algo: dsac\n")
    (run_dir / "metrics.csv").write_text("epoch\n1\n")
    code = ("import sys, time; from ovde.runlock import RunLock; "
            f"RunLock({str(run_dir)!r}).acquire(); print('held', flush=True); time.sleep(60)")
    holder = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        cfg = lib.expand(lib.spec_from_dict({**LONG_SPEC, "budget": 300}))[0].config
        out = lib.run_task({"run_id": "r", "run_dir": str(run_dir), "config": cfg.to_dict()})
    finally:
        holder.kill()
        holder.wait(timeout=10)
    assert out["status"] == "failed" and "in use by another ovde process" in out["error"]
    assert f"pid {holder.pid}" in out["error"]
    assert (run_dir / "config.yaml").read_text() == "algo: dsac\n"
    assert (run_dir / "metrics.csv").exists()


@pytest.mark.slow
@pytest.mark.xdist_group("sweep_end_to_end")
@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_workers_stop_with_a_checkpoint_when_the_sweep_is_sigkilled(tmp_path):
    """Issue 26, case 3, with a real SIGKILL of the sweep's parent: its worker notices
    (within a second or two), stops its run at the next step with a checkpoint, releases the
    run's lock and exits; the rerun resumes from that checkpoint. On d403bc1 the worker
    trained on and then blocked for good on the pool's pipe."""
    proc, cmd, sweep_dir = _start_long_sweep(tmp_path)
    run = sweep_dir / "runs" / LONG_RUN
    workers: set[int] = set()
    try:
        _wait_for(lambda: (run / "metrics.csv").exists() and len(_metrics(run)) >= 2, proc)
        workers = _children(proc.pid)
        assert workers
        worker_pids = {w for w in workers
                       if "multiprocessing" in Path(f"/proc/{w}/cmdline").read_text()}
        assert worker_pids, workers
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        deadline = time.monotonic() + 30
        while any(_alive(w) for w in worker_pids) and time.monotonic() < deadline:
            time.sleep(0.1)
        survivors = {w for w in worker_pids if _alive(w)}
    finally:
        _kill_group(proc, *workers)
    assert not survivors, "a worker outlived its killed parent"
    found = latest_checkpoint(run / "checkpoints")
    assert found is not None
    assert found[1]["env_steps"] >= float(_metrics(run)[-1]["env_steps"])  # the stop's
    assert not (run / ".lock").exists()
    index = lib.read_index(sweep_dir)
    assert index["runs"][LONG_RUN]["status"] in ("pending", "running")  # the dead parent's


# -- Reliability II, case 6: a damaged summary.json, a lost sweep.json ---------------------------
REPAIR_SPEC = {"algos": ["dsac"], "envs": ["ovde/GridChaos-v0"], "seeds": [0, 1],
               "set": {**TINY, "hidden_sizes": [8, 8]}, "budget": 200}
REPAIR_RUNS = ["dsac__GridChaos-v0__s0", "dsac__GridChaos-v0__s1"]


def test_a_damaged_summary_and_a_lost_index_are_repaired(tmp_path, capsys):
    """Issue 26, case 6. A finished run whose summary.json is damaged: the sweep's rerun
    rewrites it from the run's last checkpoint (on d403bc1 the run failed on every rerun),
    ``ovde table`` leaves that run out with a note instead of refusing the study, and
    ``ovde sweep ... --repair`` rewrites it with no training. A lost sweep.json: the rerun
    says to use --repair, which rebuilds it from the intact run directories."""
    import yaml

    (tmp_path / "s.yaml").write_text(yaml.safe_dump(REPAIR_SPEC))
    sw = tmp_path / "sw"
    cmd = ["sweep", str(sw), "--spec", str(tmp_path / "s.yaml"), "--workers", "1", "--quiet"]
    assert main(cmd) == 0
    summary = sw / "runs" / REPAIR_RUNS[0] / "summary.json"
    good = json.loads(summary.read_text())
    summary.write_text('{"algo": "ds')                       # damaged
    assert main(cmd) == 0                                     # the rerun repairs it
    assert json.loads(summary.read_text())["env_steps"] == good["env_steps"] == 200
    capsys.readouterr()

    summary.write_text("[]")                                  # damaged again
    assert main(["table", str(sw), "--out", str(tmp_path / "tab")]) == 0
    err = capsys.readouterr().err
    assert f"{summary}: expected a JSON object; left out" in err and "--repair" in err
    assert "(1 runs)" in err

    (sw / "sweep.json").unlink()                              # lost
    rows = {r: _metrics(sw / "runs" / r) for r in REPAIR_RUNS}
    assert main(cmd) == 2
    _one_error_line(capsys, "has no sweep.json", "--repair")
    assert main([*cmd, "--repair"]) == 0
    index = lib.read_index(sw)
    assert list(index["runs"]) == REPAIR_RUNS
    assert all(r["status"] == "done" for r in index["runs"].values())
    assert json.loads(summary.read_text())["env_steps"] == 200
    assert {r: _metrics(sw / "runs" / r) for r in REPAIR_RUNS} == rows  # nothing retrained
    assert main(cmd) == 0                                     # the sweep goes on as before
    assert "2 done (2 already finished)" in capsys.readouterr().out


def test_repair_refuses_a_run_directory_of_another_spec(tmp_path, capsys):
    import yaml

    (tmp_path / "s.yaml").write_text(yaml.safe_dump(REPAIR_SPEC))
    sw = tmp_path / "sw"
    cmd = ["sweep", str(sw), "--spec", str(tmp_path / "s.yaml"), "--workers", "1", "--quiet"]
    assert main(cmd) == 0
    (sw / "sweep.json").unlink()
    assert main([*cmd, "--budget", "300", "--repair"]) == 2
    _one_error_line(capsys, "config.yaml: not the config of run", "own spec")
    (sw / "runs" / "stray").mkdir()
    assert main([*cmd, "--repair"]) == 2
    _one_error_line(capsys, "stray: no run of this spec has that id")
    assert not (sw / "sweep.json").exists()


def test_a_run_marked_running_soon_after_another_reaches_the_index_on_disk(tmp_path):
    # Two workers start their runs 20 ms apart: the second mark falls inside the index's
    # 2-s write throttle. It must still reach sweep.json at a later poll (it once stayed
    # "pending" on disk for the whole of the second run's 45 minutes).
    from ovde.sweep.state import SweepState

    spec = _spec()
    state = SweepState(tmp_path, spec, lib.expand(spec), None, "local", quiet=True,
                       source=None)
    run_a, run_b = RUN_IDS[:2]
    for run_id in (run_a, run_b):
        (tmp_path / "runs" / run_id).mkdir(parents=True)
    state.write()
    state._last_write = time.monotonic() - 10.0  # the last write long ago
    (tmp_path / "runs" / run_a / "config.yaml").write_text("{}\n")
    state.poll_running([run_a, run_b])
    (tmp_path / "runs" / run_b / "config.yaml").write_text("{}\n")
    state._last_write = time.monotonic()  # run_a's mark wrote just now (however slow this is)
    state.poll_running([run_a, run_b])  # within 2 s of that write

    def on_disk() -> dict[str, str]:
        runs = json.loads((tmp_path / "sweep.json").read_text())["runs"]
        return {k: runs[k]["status"] for k in (run_a, run_b)}

    assert on_disk() == {run_a: "running", run_b: "pending"}  # throttled, owed
    state._last_write -= 2.0  # the 2 s are up; nothing new happens
    state.poll_running([run_a, run_b])
    assert on_disk() == {run_a: "running", run_b: "running"}
    assert json.loads((tmp_path / "sweep.json").read_text())["counts"]["running"] == 2
