"""``ovde sweep ... --repair``: the index rebuilt from the spec and the intact run directories."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from ovde import train as train_run
from ovde.checkpoint import latest_checkpoint
from ovde.config import ConfigError
from ovde.runlock import RunLock
from ovde.sweep.index import RUNS, comparable, finished_summary, now, read_index
from ovde.sweep.plan import expand
from ovde.sweep.spec import SweepSpec
from ovde.sweep.state import SweepResult, SweepState


def repair_sweep(sweep_dir: str | Path, spec: SweepSpec, *, source: str | None = None,
                 quiet: bool = False) -> SweepResult:
    """Rebuild ``SWEEP_DIR/sweep.json`` from the spec and the intact run directories, and
    rewrite the damaged ``summary.json`` of every finished run; no run trains.

    For ``ovde sweep SWEEP_DIR <the spec's flags> --repair`` (docs/experiments.md): the index
    is lost, damaged or stale (its parent was SIGKILLed), or a finished run's summary.json
    is damaged. Each run directory of the spec is checked: its config.yaml must be the
    plan's (else ConfigError: the directory belongs to another spec); a run whose last
    checkpoint reached ``total_steps`` is done, its summary.json rewritten from that
    checkpoint if it is damaged or missing; any other run is pending (the next sweep resumes
    it). A directory under ``runs/`` that no run of the spec has is a ConfigError. Holds the
    sweep directory's lock; a run directory in use is a RunError naming its holder.
    """
    from ovde.config import load_config_yaml
    from ovde.runlock import holder, in_use_error

    plans = expand(spec)
    path = Path(sweep_dir).expanduser().resolve()
    runs_dir = path / RUNS
    if not runs_dir.is_dir():
        raise ConfigError(f"sweep dir {path}: has no {RUNS}/ folder; nothing to repair")
    by_id = {p.run_id: p for p in plans}
    strays = sorted(d.name for d in runs_dir.iterdir() if d.name not in by_id)
    if strays:
        raise ConfigError(f"{runs_dir / strays[0]}: no run of this spec has that id "
                          f"({len(strays)} such); repair with the sweep's own spec")
    with RunLock(path):
        old: dict[str, Any] | None = None
        try:
            old = read_index(path)
        except ConfigError:
            pass  # lost or damaged: rebuilt below
        for plan in plans:
            run_dir = runs_dir / plan.run_id
            if not (run_dir / "config.yaml").is_file():
                continue
            if (busy := holder(run_dir)) is not None:
                raise in_use_error(run_dir, busy)
            if load_config_yaml(run_dir / "config.yaml") != plan.config.resolved():
                raise ConfigError(f"{run_dir / 'config.yaml'}: not the config of run "
                                  f"{plan.run_id} in this spec; repair with the sweep's own "
                                  "spec")
            found = latest_checkpoint(run_dir / "checkpoints")
            if (found is not None and found[1]["env_steps"] >= plan.config.total_steps
                    and finished_summary(run_dir) is None):
                from ovde.errors import RunFinished

                if not quiet:
                    print(f"[ovde sweep] {plan.run_id}: rewriting its summary.json from "
                          f"{found[0].name}", file=sys.stderr)
                try:  # resumes at its end: writes the summary and figures, trains nothing
                    train_run(None, run_dir, resume=True, progress="none")
                except RunFinished:
                    pass
        new = json.loads(json.dumps(spec.to_dict(), default=str))
        keep = old if old is not None and comparable(old.get("spec") or {}) == \
            comparable(new) else None
        sweep = SweepState(path, spec, plans, keep, (keep or {}).get("backend", "local"), True,
                       source)
        sweep.index["repaired"] = now()
        return sweep.close()
