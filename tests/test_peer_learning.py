"""studies/peer_learning.py: its window metric by hand, and one-line errors for bad input."""

from __future__ import annotations

import pytest
from helpers import study_script


def test_window_mean_by_hand():
    mod = study_script("peer_learning")
    rows = [{"env_steps": s, "eval_return_mean": r}
            for s, r in [(1000, -50.0), (2000, -40.0), (3000, -30.0), (4000, -20.0)]]
    # Window 2000 of 4000 steps: the evaluations at steps > 2000, i.e. 3000 and 4000.
    assert mod.window_mean(rows, 4000, 2000) == pytest.approx(-25.0)
    assert mod.window_mean(rows, 4000, 4000) == pytest.approx(-35.0)
    with pytest.raises(ValueError, match="no evaluation"):
        mod.window_mean(rows, 10_000, 1000)


@pytest.mark.parametrize("argv, message", [
    (["--steps", "0"], "--steps must be > 0"),
    (["--eval-every", "-1"], "--eval-every must be > 0"),
    (["--window", "0"], "--window must be > 0"),
    (["--steps", "1000", "--learning-starts", "100", "--eval-every", "300", "--window", "50"],
     "no evaluation would fall in the last --window"),
    (["--learning-starts", "200000"], "--learning-starts must be in"),
    (["--env-kwargs", "{bad"], "--env-kwargs is not JSON"),
    (["--env-kwargs", "[1]"], "--env-kwargs must be a JSON object"),
])
def test_bad_input_is_a_usage_error(tmp_path, capsys, argv, message):
    mod = study_script("peer_learning")
    with pytest.raises(SystemExit) as e:
        mod.parse_args(["--env", "ovde/NoisyPusher-v1", "--out", str(tmp_path / "o"), *argv])
    assert e.value.code == 2
    assert message in capsys.readouterr().err.strip().splitlines()[-1]


def test_a_finished_run_is_not_overwritten(tmp_path, capsys):
    mod = study_script("peer_learning")
    (tmp_path / "summary.json").write_text("{}")
    with pytest.raises(SystemExit) as e:
        mod.parse_args(["--env", "ovde/NoisyPusher-v1", "--out", str(tmp_path)])
    assert e.value.code == 2
    assert "this run is done" in capsys.readouterr().err


def test_a_short_run_evaluates_on_schedule_and_summarizes_its_window(tmp_path):
    import csv
    import json

    mod = study_script("peer_learning")
    out = tmp_path / "run"
    assert mod.main(["--env", "ovde/NoisyPusher-v1", "--env-kwargs", '{"noise_prob": 0.0}',
                     "--steps", "400", "--learning-starts", "200", "--eval-every", "100",
                     "--eval-episodes", "1", "--window", "200", "--out", str(out)]) == 0
    rows = list(csv.DictReader(open(out / "metrics.csv")))
    assert [int(r["env_steps"]) for r in rows] == [100, 200, 300, 400]
    summary = json.loads((out / "summary.json").read_text())
    # The window of 200 steps of 400 holds the evaluations at 300 and 400.
    want = (float(rows[2]["eval_return_mean"]) + float(rows[3]["eval_return_mean"])) / 2
    assert summary["last_window_eval_return"] == pytest.approx(want)
    assert summary["steps"] == 400 and summary["env_kwargs"] == {"noise_prob": 0.0}


def test_an_env_that_cannot_be_made_is_one_line(tmp_path, capsys):
    mod = study_script("peer_learning")
    assert mod.main(["--env", "ovde/NoisyPusher-v1", "--env-kwargs", '{"horizon": 0}',
                     "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("peer_learning: cannot make")


def test_a_saved_peer_is_played_by_reward_terms(tmp_path, capsys):
    mod = study_script("peer_learning")
    out = tmp_path / "peer"
    assert mod.main(["--env", "ovde/NoisyPusher-v1", "--env-kwargs", '{"noise_prob": 0.0}',
                     "--steps", "300", "--learning-starts", "100", "--eval-every", "100",
                     "--eval-episodes", "1", "--window", "100", "--save-model",
                     "--out", str(out)]) == 0
    assert (out / "model.zip").is_file()
    capsys.readouterr()
    terms = study_script("reward_terms")
    assert terms.main([str(out), "--episodes", "1"]) == 0
    row = capsys.readouterr().out.strip().splitlines()[-1].split("|")
    # The row's return is the sum of its three terms (the residual column is ~0).
    ret, ctrl, dist, near = (float(c) for c in row[3:7])
    assert ret == pytest.approx(ctrl + dist + near, abs=0.02)
