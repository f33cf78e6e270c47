"""Checkpoint files: atomic writes, a manifest with a checksum, loading that runs no code.

A run's ``checkpoints/`` folder holds ``step_<env_steps>.pt`` files and ``latest.json``, the
manifest naming the newest complete one with its size and SHA-256. Writing (docs/runs.md):

1. the state is written to ``step_N.pt.tmp``, flushed and fsynced, then renamed to
   ``step_N.pt`` (a rename within one folder is atomic on POSIX);
2. ``latest.json`` is replaced the same way (temporary name, fsync, rename, fsync the folder);
3. only then are older ``step_*.pt`` files deleted: until the new checkpoint is complete and
   named by the manifest, the previous one is still there and still named.

A crash at any point leaves a manifest naming a complete file. Loading checks the size and the
checksum before reading, then reads with ``torch.load(weights_only=True)``: the restricted
unpickler builds only tensors, containers and numbers, and refuses anything that would import
or call code (a crafted file's payload never runs; tests/test_checkpoint.py shows it).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import warnings
from pathlib import Path
from typing import Any

import torch

from ovde.errors import CheckpointError

FORMAT = "ovde-checkpoint/1"
"""Written into every checkpoint; loading refuses other values."""
MANIFEST = "latest.json"


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    tmp.replace(path)
    _fsync_dir(path.parent)


def save_checkpoint(folder: Path, state: dict[str, Any], env_steps: int) -> Path:
    """Write ``state`` as ``folder/step_<env_steps>.pt``, point the manifest at it, then delete
    older checkpoints. Returns the new file's path."""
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
        _atomic_write_bytes(folder / MANIFEST,
                            (json.dumps(manifest, indent=1) + "\n").encode())
    except OSError as exc:  # disk full, read-only, permissions: the previous one stays named
        raise CheckpointError(f"{path}: checkpoint could not be written "
                              f"({exc.strerror or exc}){_discard_partial(folder, path)}"
                              ) from None
    for old in folder.glob("step_*.pt"):
        if old.name != path.name:
            old.unlink(missing_ok=True)
    return path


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
        name = manifest["file"]
        if not isinstance(name, str) or "/" in name or not name.startswith("step_"):
            raise ValueError(f"bad file name {name!r}")
    except (ValueError, KeyError, TypeError) as exc:
        raise CheckpointError(f"{mpath}: corrupted checkpoint manifest ({exc})") from None
    return folder / name, manifest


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

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # e.g. "Detected pickle protocol 4"
            state = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any failure to parse means a bad file
        raise CheckpointError(f"{path}: {_explain(exc)}") from None
    if not isinstance(state, dict) or "format" not in state:
        raise CheckpointError(f"{path}: not an ovde checkpoint (expected format {FORMAT!r})")
    if state["format"] != FORMAT:
        raise CheckpointError(f"{path}: checkpoint format {state['format']!r}; this ovde reads "
                              f"{FORMAT!r} only (resume it with the ovde version that wrote it)")
    return state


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
