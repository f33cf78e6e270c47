"""docs/reproduction.md's tables are what ``ovde table`` makes of the committed run files."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from ovde.cli import main

STUDIES = Path(__file__).resolve().parent.parent / "studies"
COMMITTED = sorted(p.parent.parent for p in STUDIES.glob("**/tables/results.csv"))


@pytest.mark.parametrize("study", COMMITTED, ids=[str(p.relative_to(STUDIES)) for p in COMMITTED])
def test_committed_tables_equal_ovde_table_on_the_committed_runs(study, tmp_path, capsys):
    pytest.importorskip("rliable")
    # The finished runs only (summary.json), as committed; a study still running locally has
    # unfinished run directories beside them. A study may be a folder of sweeps
    # (studies/report.sh reports their runs together).
    runs = tmp_path / "study" / "runs"
    runs.mkdir(parents=True)
    for summary in sorted([*study.glob("runs/*/summary.json"),
                           *study.glob("*/runs/*/summary.json")]):
        src = summary.parent
        dst = runs / src.name
        dst.mkdir()
        for name in ("config.yaml", "metrics.csv", "summary.json"):
            shutil.copy(src / name, dst / name)
    assert main(["table", str(tmp_path / "study"), "--out", str(tmp_path / "tables")]) == 0
    capsys.readouterr()
    committed = sorted(p.name for p in (study / "tables").iterdir())
    assert committed == sorted(p.name for p in (tmp_path / "tables").iterdir())
    for name in committed:
        assert (tmp_path / "tables" / name).read_text() == \
            (study / "tables" / name).read_text(), name


def test_there_is_a_committed_study():
    assert COMMITTED, "no study under studies/ has committed tables"


def test_a_studys_run_files_are_not_ignored_and_its_checkpoints_are():
    """The repository ignores run directories (``runs/``), but a study's finished runs must be
    committable with a plain ``git add``: one that git ignored was once left out of a commit
    whose tables counted it (this test's sibling above caught it only in CI)."""
    import subprocess

    root = STUDIES.parent
    if shutil.which("git") is None or not (root / ".git").exists():
        pytest.skip("not a git checkout")

    def ignored(rel: str) -> bool:
        done = subprocess.run(["git", "-C", str(root), "check-ignore", "-q", "--no-index", rel],
                              capture_output=True, check=False)
        assert done.returncode in (0, 1), done.stderr
        return done.returncode == 0

    for run in ("studies/x/runs/dsac__Env__s0", "studies/x/sweep/runs/dsac__Env__s0"):
        for name in ("config.yaml", "metrics.csv", "summary.json", "state_visits.npy"):
            assert not ignored(f"{run}/{name}"), f"{run}/{name}"
        for name in ("checkpoints/latest.json", "learning_curve.png", "tb/events", "run.lock"):
            assert ignored(f"{run}/{name}"), f"{run}/{name}"
    assert ignored("runs/quickstart/summary.json")  # a user's own runs stay ignored
