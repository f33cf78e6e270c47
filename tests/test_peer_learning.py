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
    (["--learning-starts", "200000"], "--learning-starts must be in"),
    (["--env-kwargs", "{bad"], "--env-kwargs is not JSON"),
    (["--env-kwargs", "[1]"], "--env-kwargs must be a JSON object"),
])
def test_bad_input_is_one_line(tmp_path, capsys, argv, message):
    mod = study_script("peer_learning")
    with pytest.raises(SystemExit) as e:
        mod.parse_args(["--env", "ovde/NoisyPusher-v1", "--out", str(tmp_path / "o"), *argv])
    assert e.value.code == 2
    assert message in capsys.readouterr().err


def test_a_finished_run_is_not_overwritten(tmp_path, capsys):
    mod = study_script("peer_learning")
    (tmp_path / "summary.json").write_text("{}")
    with pytest.raises(SystemExit):
        mod.parse_args(["--env", "ovde/NoisyPusher-v1", "--out", str(tmp_path)])
    assert "this run is done" in capsys.readouterr().err
