"""The Ray backend: each run a Ray task with its CPUs and GPUs; Ray schedules and retries
(a retried task resumes its run). ray is imported only when this backend is chosen.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ovde.config import ConfigError
from ovde.errors import one_line
from ovde.sweep.worker import run_task

if TYPE_CHECKING:
    from ovde.sweep.state import SweepState

def import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise ConfigError("--backend ray needs the ray package: pip install 'ovde[ray]'"
                          ) from None
    return ray


def run_ray(ray: Any, sweep: SweepState, tasks: list[dict[str, Any]], address: str | None,
             max_retries: int, gpus_per_run: float) -> None:
    started = False
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {"log_to_driver": False}
        if address is None:
            kwargs["include_dashboard"] = False
        ray.init(address=address, **kwargs)
        started = True
    try:
        sweep.index["ray"] = {"address": address, "cluster_cpus":
                              ray.cluster_resources().get("CPU")}
        remote = ray.remote(run_task)
        refs = {}
        for t in tasks:
            cfg = sweep.plans[t["run_id"]].config
            gpus = gpus_per_run if cfg.device.startswith("cuda") else 0
            ref = remote.options(num_cpus=max(1, cfg.torch_threads), num_gpus=gpus,
                                 max_retries=max_retries, retry_exceptions=False).remote(t)
            refs[ref] = t["run_id"]
        pending = list(refs)
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1, timeout=0.5)
                for ref in done:
                    try:
                        sweep.finish(ray.get(ref))
                    except ray.exceptions.RayError as exc:  # died max_retries + 1 times
                        sweep.fail(refs[ref], one_line(exc)[:500])
                sweep.poll_running(refs[r] for r in pending)
        except KeyboardInterrupt:  # cancelled tasks are not retried
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
    finally:
        if started:
            ray.shutdown()
