"""Checkpoint files: a crafted pickle never runs, truncation and corruption are reported in
one line, atomic replacement keeps a complete checkpoint named at every moment."""

import hashlib
import json
import pickle
import shutil
from pathlib import Path

import pytest
import torch

from ovde.checkpoint import (
    FORMAT,
    CheckpointError,
    latest_checkpoint,
    load_checkpoint,
    save_checkpoint,
)
from ovde.cli import main

TINY = ["--env", "ovde/GridChaos-v0", "--total-steps", "300", "--quiet",
        "--set", "steps_per_epoch=100", "--set", "learning_starts=100", "--set", "batch_size=32",
        "--set", "hidden_sizes=[32,32]", "--set", "n_quantiles=8", "--set", "eval_episodes=1",
        "--set", "checkpoint_every=1", "--set", "torch_threads=1"]


class _Payload:
    """Unpickling this calls exec(...), which creates the marker file."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (exec, (f"open({str(self.marker)!r}, 'w').close()",))


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    run_dir = tmp_path_factory.mktemp("ck") / "run"
    assert main(["train", "--algo", "dsac", "--run-dir", str(run_dir), *TINY]) == 0
    return run_dir


def _stopped_run(tmp_path: Path, finished: Path) -> Path:
    """A copy of a run dir stopped before its summary was written (as after a crash)."""
    run_dir = tmp_path / "run"
    shutil.copytree(finished, run_dir)
    (run_dir / "summary.json").unlink()
    return run_dir


def _snapshot(run_dir: Path) -> dict[str, bytes]:
    return {str(p.relative_to(run_dir)): p.read_bytes() for p in run_dir.rglob("*")
            if p.is_file()}


def _with_manifest(folder: Path, name: str, data: bytes) -> None:
    """Install ``data`` as a checkpoint with a manifest that vouches for it."""
    (folder / name).write_bytes(data)
    (folder / "latest.json").write_text(json.dumps(
        {"format": FORMAT, "file": name, "env_steps": 100, "size": len(data),
         "sha256": hashlib.sha256(data).hexdigest()}))


@pytest.mark.parametrize("container", ["torch.save", "raw pickle"])
def test_crafted_checkpoint_is_refused_and_its_code_never_runs(tmp_path, capsys, container):
    marker = tmp_path / "marker"
    payload = {"format": FORMAT, "meta": _Payload(marker)}
    if container == "torch.save":
        path = tmp_path / "evil.pt"
        torch.save(payload, path)
    else:
        path = tmp_path / "evil.pt"
        path.write_bytes(pickle.dumps(payload))
    # The payload is live: plain unpickling would run it (shown on a copy, another marker).
    live = tmp_path / "live_marker"
    pickle.loads(pickle.dumps({"x": _Payload(live)}))
    assert live.exists()

    with pytest.raises(CheckpointError, match="refused"):
        load_checkpoint(path)
    assert not marker.exists()

    # Through the CLI, with a manifest that vouches for the file (an attacker can write both).
    run_dir = tmp_path / "run"
    (run_dir / "checkpoints").mkdir(parents=True)
    (run_dir / "config.yaml").write_text("algo: dsac\n")
    _with_manifest(run_dir / "checkpoints", "step_000000100.pt", path.read_bytes())
    assert main(["train", "--resume", str(run_dir)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ovde: error:") and "refused" in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not marker.exists()


@pytest.mark.parametrize("damage", ["truncate", "flip", "flip_and_fix_manifest", "manifest"])
def test_damaged_checkpoint_is_one_clear_line_and_nothing_is_overwritten(tmp_path, capsys,
                                                                          damage, finished_run):
    run_dir = _stopped_run(tmp_path, finished_run)
    folder = run_dir / "checkpoints"
    path, manifest = latest_checkpoint(folder)
    data = path.read_bytes()
    if damage == "truncate":
        path.write_bytes(data[: len(data) // 2])
        expect = "truncated or corrupted"
    elif damage == "flip":
        mid = len(data) // 2
        path.write_bytes(data[:mid] + bytes([data[mid] ^ 0xFF]) + data[mid + 1:])
        expect = "corrupted (SHA-256"
    elif damage == "flip_and_fix_manifest":  # the checksum passes; the parser must still fail
        _with_manifest(folder, path.name, data[:100] + b"\x00" * 64 + data[164:])
        expect = "truncated or corrupted"
    else:
        (folder / "latest.json").write_text("{not json")
        expect = "corrupted checkpoint manifest"
    before = _snapshot(run_dir)
    capsys.readouterr()
    assert main(["train", "--resume", str(run_dir), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ovde: error:") and expect in err, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert _snapshot(run_dir) == before


def test_save_keeps_the_previous_checkpoint_until_the_new_one_is_named(tmp_path, monkeypatch):
    folder = tmp_path / "ck"
    save_checkpoint(folder, {"x": torch.arange(3)}, 100)
    # A crash while writing the manifest: the new file exists but the manifest still names
    # the old one, which is still there and loads.
    import ovde.checkpoint as ck

    real = ck._atomic_write_bytes

    def crash_on_manifest(path, data):
        if path.name == "latest.json":
            raise KeyboardInterrupt
        real(path, data)

    monkeypatch.setattr(ck, "_atomic_write_bytes", crash_on_manifest)
    with pytest.raises(KeyboardInterrupt):
        save_checkpoint(folder, {"x": torch.arange(5)}, 200)
    monkeypatch.setattr(ck, "_atomic_write_bytes", real)
    path, manifest = latest_checkpoint(folder)
    assert path.name == "step_000000100.pt" and manifest["env_steps"] == 100
    assert torch.equal(load_checkpoint(path, manifest)["x"], torch.arange(3))
    save_checkpoint(folder, {"x": torch.arange(5)}, 200)
    assert sorted(p.name for p in folder.iterdir()) == ["latest.json", "step_000000200.pt"]


def test_not_an_ovde_checkpoint(tmp_path):
    path = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(2)}, path)
    with pytest.raises(CheckpointError, match="not an ovde checkpoint"):
        load_checkpoint(path)
