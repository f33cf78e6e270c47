"""Checkpoint files: atomic writes, a manifest with a checksum, loading that runs no code.

A run's ``checkpoints/`` folder holds ``step_<env_steps>.pt`` files and ``latest.json``, the
manifest naming the newest complete one with its size and SHA-256. Writing (docs/runs.md):

1. the state is written to ``step_N.pt.tmp``, flushed and fsynced, then renamed to
   ``step_N.pt`` (a rename within one folder is atomic on POSIX);
2. ``latest.json`` is replaced the same way (temporary name, fsync, rename, fsync the folder);
3. only then are older ``step_*.pt`` files deleted: until the new checkpoint is complete and
   named by the manifest, the previous one is still there and still named.

A checkpoint saved with ``keep=True`` (``Config.keep_checkpoints``) is also entered, with its
size and SHA-256, in a second manifest ``kept.json``, replaced the same way between steps 1
and 2; step 3 never deletes a file that ``kept.json`` names. ``find_checkpoint`` finds the
newest or a kept one by its env step.

A crash at any point leaves a manifest naming a complete file. Loading checks the size and the
checksum before reading, then reads with ``torch.load(weights_only=True)``: the restricted
unpickler builds only tensors, containers and numbers, and refuses anything that would import
or call code (a crafted file's payload never runs; tests/test_checkpoint.py shows it).
"""

from __future__ import annotations

import hashlib
import json
import re
import warnings
from pathlib import Path
from typing import Any

import torch

from ovde.errors import CheckpointError
from ovde.fileio import atomic_write

FORMAT = "ovde-checkpoint/1"
"""Written into every checkpoint; loading refuses other values."""
MANIFEST = "latest.json"
KEPT = "kept.json"
"""The manifest of the checkpoints kept for good (``save_checkpoint(..., keep=True)``)."""


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    atomic_write(path, data)  # a name of its own: the crash tests patch it


def save_checkpoint(folder: Path, state: dict[str, Any], env_steps: int,
                    keep: bool = False) -> Path:
    """Write ``state`` as ``folder/step_<env_steps>.pt``, point the manifest at it, then delete
    older checkpoints except the kept ones. ``keep``: enter it in ``kept.json`` first, so it
    is never deleted. Returns the new file's path."""
    import io

    path = folder / f"step_{env_steps:09d}.pt"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        buf = io.BytesIO()
        torch.save({"format": FORMAT, **state}, buf)
        data = buf.getvalue()
        _atomic_write_bytes(path, data)
        manifest = {"format": FORMAT, "file": path.name, "env_steps": int(env_steps),
                    "size": len(data), "sha256": hashlib.sha256(data).hexdigest()}
        kept = kept_checkpoints(folder)
        if keep:
            kept = [m for m in kept if m["file"] != path.name] + [manifest]
            kept.sort(key=lambda m: int(m["env_steps"]))
            _atomic_write_bytes(folder / KEPT, (json.dumps(
                {"format": FORMAT, "checkpoints": kept}, indent=1) + "\n").encode())
        _atomic_write_bytes(folder / MANIFEST,
                            (json.dumps(manifest, indent=1) + "\n").encode())
    except OSError as exc:  # disk full, read-only, permissions: the previous one stays named
        raise CheckpointError(f"{path}: checkpoint could not be written "
                              f"({exc.strerror or exc}){_discard_partial(folder, path)}"
                              ) from None
    keep_names = {path.name, *(m["file"] for m in kept)}
    for old in folder.glob("step_*.pt"):
        if old.name not in keep_names:
            old.unlink(missing_ok=True)
    return path


def _check_entry(mpath: Path, entry: Any) -> dict[str, Any]:
    """A manifest entry with a plain ``step_*`` file name, or CheckpointError."""
    try:
        name = entry["file"]
        if not isinstance(name, str) or "/" in name or not name.startswith("step_"):
            raise ValueError(f"bad file name {name!r}")
        int(entry["env_steps"])
    except (ValueError, KeyError, TypeError) as exc:
        raise CheckpointError(f"{mpath}: corrupted checkpoint manifest ({exc})") from None
    return dict(entry)


def kept_checkpoints(folder: Path) -> list[dict[str, Any]]:
    """The manifests (file, env_steps, size, sha256) of the kept checkpoints, oldest first;
    [] when none was kept."""
    mpath = folder / KEPT
    if not mpath.exists():
        return []
    try:
        entries = json.loads(mpath.read_text())["checkpoints"]
        if not isinstance(entries, list):
            raise TypeError("'checkpoints' is not a list")
    except (ValueError, KeyError, TypeError) as exc:
        raise CheckpointError(f"{mpath}: corrupted checkpoint manifest ({exc})") from None
    return [_check_entry(mpath, e) for e in entries]


def find_checkpoint(folder: Path, env_steps: int | None = None
                    ) -> tuple[Path, dict[str, Any]]:
    """(path, manifest) of the newest checkpoint (``env_steps`` None) or of the newest or a
    kept one written at ``env_steps``; CheckpointError naming the steps there are otherwise."""
    latest = latest_checkpoint(folder)
    candidates = {int(m["env_steps"]): (folder / m["file"], m) for m in kept_checkpoints(folder)}
    if latest is not None:
        candidates[int(latest[1]["env_steps"])] = latest
    if env_steps is None:
        if latest is None:
            raise CheckpointError(f"{folder}: no checkpoint (the run has not written one yet)")
        return latest
    if env_steps not in candidates:
        have = ", ".join(str(s) for s in sorted(candidates)) or "none"
        raise CheckpointError(f"--checkpoint {env_steps}: no checkpoint at env step "
                              f"{env_steps} in {folder} (there are: {have}; keep more with "
                              "--set keep_checkpoints=[...])")
    return candidates[env_steps]


def _discard_partial(folder: Path, path: Path) -> str:
    """Remove what a failed ``save_checkpoint`` left: the temporary files, and ``path`` if the
    manifest does not name it. Returns the end of the error message (what is kept)."""
    for p in (path.with_name(path.name + ".tmp"), folder / (MANIFEST + ".tmp")):
        try:
            p.unlink(missing_ok=True)
        except OSError:  # e.g. a read-only folder: a stray .tmp is never read
            pass
    try:
        found = latest_checkpoint(folder)
    except CheckpointError:
        found = None
    if found is None or found[0] != path:
        try:
            path.unlink(missing_ok=True)
        except OSError:
            pass
    return (f"; the last good checkpoint {found[0]} is kept" if found is not None
            else "; there is no earlier checkpoint")


def latest_checkpoint(folder: Path) -> tuple[Path, dict[str, Any]] | None:
    """(path, manifest) of the newest complete checkpoint, or None when there is none."""
    mpath = folder / MANIFEST
    if not mpath.exists():
        return None
    try:
        manifest = json.loads(mpath.read_text())
    except ValueError as exc:
        raise CheckpointError(f"{mpath}: corrupted checkpoint manifest ({exc})") from None
    manifest = _check_entry(mpath, manifest)
    return folder / manifest["file"], manifest


def load_checkpoint(path: Path, manifest: dict[str, Any] | None = None) -> dict[str, Any]:
    """Read a checkpoint without executing code from it; CheckpointError if it is bad.

    With ``manifest`` the file's size and SHA-256 are checked first, so a truncated or
    corrupted file is reported as such before anything is parsed.
    """
    if not path.exists():
        raise CheckpointError(f"{path}: checkpoint file is missing")
    data = path.read_bytes()
    if manifest is not None:
        if len(data) != manifest.get("size"):
            raise CheckpointError(f"{path}: checkpoint is truncated or corrupted ({len(data)} "
                                  f"bytes; the manifest says {manifest.get('size')})")
        if hashlib.sha256(data).hexdigest() != manifest.get("sha256"):
            raise CheckpointError(f"{path}: checkpoint is corrupted (SHA-256 differs from the "
                                  "manifest's)")
    import io

    return parse_checkpoint(path, io.BytesIO(data))


def parse_checkpoint(path: Path, source: Any, *, mmap: bool = False) -> dict[str, Any]:
    """``torch.load(source, weights_only=True)`` (no code from the file runs; ``mmap``: the
    tensors stay on disk until read) and the format check; CheckpointError naming ``path``
    for a file that does not parse or is not an ovde checkpoint of this format."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # e.g. "Detected pickle protocol 4"
            kwargs = {"mmap": True} if mmap else {}
            state = torch.load(source, map_location="cpu", weights_only=True, **kwargs)
    except Exception as exc:  # noqa: BLE001 - any failure to parse means a bad file
        raise CheckpointError(f"{path}: {_explain(exc)}") from None
    if not isinstance(state, dict) or "format" not in state:
        raise CheckpointError(f"{path}: not an ovde checkpoint (expected format {FORMAT!r})")
    if state["format"] != FORMAT:
        raise CheckpointError(f"{path}: checkpoint format {state['format']!r}; this ovde reads "
                              f"{FORMAT!r} only (resume it with the ovde version that wrote it)")
    return state


def find_run_checkpoint(run_dir: str | Path, env_steps: int | None = None
                        ) -> tuple[Path, dict[str, Any]]:
    """``find_checkpoint`` in a run directory's checkpoints/ folder; ConfigError (one line)
    for a path that is not a directory or not a run directory."""
    from ovde.config import ConfigError

    path = Path(run_dir)
    if not path.is_dir():
        raise ConfigError(f"{path}: no such run directory")
    if not (path / "checkpoints").is_dir():
        raise ConfigError(f"{path}: not a run directory (no checkpoints/ folder)")
    return find_checkpoint(path / "checkpoints", env_steps)


def _explain(exc: Exception) -> str:
    """One line for a failed ``torch.load``: code refused, or a damaged file."""
    text = str(exc)
    glob = re.search(r"Unsupported global: (GLOBAL \S+)", text)
    if glob:
        return (f"refused: the file asks to import and call {glob.group(1)} when loaded, "
                "which an ovde checkpoint never does; nothing from it was run")
    detail = text.split("WeightsUnpickler error:", 1)[-1] if "WeightsUnpickler" in text else text
    detail = " ".join(detail.split("Check the documentation")[0].split())
    if "Weights only load failed" in text:
        return (f"checkpoint is truncated or corrupted, or holds more than plain data: refused "
                f"({detail or type(exc).__name__})")
    return (f"checkpoint is truncated or corrupted "
            f"({' '.join(detail.split('. ')[0].split())[:200] or type(exc).__name__})")
