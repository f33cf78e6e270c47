"""Assertions and fake run directories shared by the test modules (imported as ``helpers``:
pytest puts tests/ on the path)."""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path

GC = "ovde/GridChaos-v0"


def study_script(name: str):  # type: ignore[no-untyped-def]
    """A script of ``studies/`` (not a package), loaded from its file as a module."""
    import importlib.util

    path = Path(__file__).resolve().parent.parent / "studies" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod  # as an import would: dataclasses and pickling look it up there
    spec.loader.exec_module(mod)
    return mod


def one_error_line(err: str, *needles: str) -> str:
    """``err`` is exactly one line ``ovde: error: ...`` holding every needle, no traceback."""
    assert err.startswith("ovde: error:"), err
    assert err.count("\n") == 1, err
    assert "Traceback" not in err, err
    for n in needles:
        assert n in err, (n, err)
    return err


HEADER = ["epoch", "env_steps", "wall_s", "eval_return_mean", "eval_return_std",
          "train_return", "reached_goal", "critic_loss", "a_future_column"]


def write_run(path: Path, returns, *, algo="dsac", seed=0, env_id=GC, env_kwargs=None,
              reached=None, wall_per_epoch=1.0, steps_per_epoch=100, summary=None,
              **overrides) -> Path:
    """A run directory as ``ovde train`` writes it: config.yaml (the algorithm's defining OVD
    settings applied) and metrics.csv with ``returns`` as eval_return_mean per epoch
    (``reached``: reached_goal per epoch, default 0 on GridChaos, else nan); summary.json
    if ``summary`` is given."""
    import yaml

    from ovde import ALGORITHMS, Config

    cfg = Config(algo=algo, env_id=env_id, env_kwargs=dict(env_kwargs or {}), seed=seed,
                 steps_per_epoch=steps_per_epoch)
    defining = dict(ALGORITHMS[algo].overrides)
    cfg = cfg.with_overrides({**defining, **overrides})
    path.mkdir(parents=True)
    (path / "config.yaml").write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False))
    if reached is None:
        reached = [0.0 if "GridChaos" in env_id else math.nan] * len(returns)
    with (path / "metrics.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(HEADER)
        for e, (r, g) in enumerate(zip(returns, reached, strict=True), start=1):
            w.writerow([e, e * steps_per_epoch, e * wall_per_epoch, repr(float(r)), 0.5,
                        "nan", repr(float(g)), 0.1, 7])
    if summary is not None:
        (path / "summary.json").write_text(json.dumps(summary))
    return path


def write_csv(path: Path, rows: list[dict[str, str]]) -> None:
    """``rows`` as a CSV file with their keys as the header (a table ``ovde table`` writes)."""
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
