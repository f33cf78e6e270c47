"""Probes of levers for the update that were measured and not adopted (issue 5).

    .venv/bin/python benchmarks/update_probes.py compile-losses   # torch.compile of the losses
    .venv/bin/python benchmarks/update_probes.py bf16             # bf16 matmuls (AMX / AVX512)
    .venv/bin/python benchmarks/update_probes.py fixed-cost       # what is not matmul
    .venv/bin/python benchmarks/update_probes.py compiled-update --threads 1  # issue 25

Each prints its numbers and writes them to benchmarks/results/update_probes.json (one key per
probe). Hopper sizes (obs 11, act 3), 256x256, batch 256, 2 threads, one fixed batch;
before/after are interleaved in one process and the ratio is the median of per-round ratios.

* compile-losses: the critic step (target under no_grad + fused loss) and the actor +
  temperature step as two functions through ``torch.compile`` (inductor, static shapes,
  forward and AOT-autograd backward); the optimisers and the Polyak step stay eager.
  ``--reference-loss`` compiles the autograd reference loss instead of the fused one (inductor
  then fuses it itself); ``--cpp-wrapper`` sets ``torch._inductor.config.cpp_wrapper``.
* bf16: ``torch.set_float32_matmul_precision("medium")`` (oneDNN runs float32 matmuls in
  bfloat16 on CPUs with AVX512-BF16 / AMX) against "highest", whole DSAC and SAC updates.
* fixed-cost: a DSAC update against the same forward computations under ``no_grad``, at
  8x8 / batch 8 (only the per-op cost left) and at 256x256 / batch 256.
* compiled-update: ``Config.update_path`` "eager" against "compiled" (the whole update as one
  compiled function, ``ovde.learners.compiled``), DSAC and SAC, each temperature order
  ("after_actor", "first"), interleaved; the first compiled call's time (the compile); and a
  torch.profiler split of the compiled DSAC update (matmuls against the rest). ``--threads``
  (default 2 for the other probes).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import torch

from ovde import Config, losses
from ovde.learners import DSAC, SAC
from ovde.learners.base import step_together
from ovde.nets import tanh_gaussian_sample
from ovde.replay import Batch

RESULTS = Path(__file__).resolve().parent / "results" / "update_probes.json"


def _batch(b: int, seed: int = 0) -> Batch:
    g = torch.Generator().manual_seed(seed)
    return Batch(torch.randn(b, 11, generator=g), torch.rand(b, 3, generator=g) * 2 - 1,
                 torch.randn(b, generator=g), torch.randn(b, 11, generator=g), torch.zeros(b))


def _interleaved(fns: dict[str, Any], rounds: int, calls: int,
                 before: dict[str, Any] | None = None) -> dict[str, Any]:
    """Median ms per call of each fn and the median per-round ratio first / other."""
    times: dict[str, list[float]] = {k: [] for k in fns}
    names = list(fns)
    for r in range(rounds):
        for k in (names if r % 2 == 0 else names[::-1]):
            if before is not None and k in before:
                before[k]()
            t = time.perf_counter()
            for _ in range(calls):
                fns[k]()
            times[k].append((time.perf_counter() - t) / calls * 1e3)
    base = names[0]
    return {"ms": {k: statistics.median(v) for k, v in times.items()},
            "ratio_vs_" + base: {k: statistics.median([a / b for a, b in
                                                       zip(times[base], v, strict=True)])
                                 for k, v in times.items() if k != base}}


def compile_losses(reference_loss: bool, cpp_wrapper: bool) -> dict[str, Any]:
    import torch._inductor.config as inductor_config

    inductor_config.cpp_wrapper = cpp_wrapper
    batch = _batch(256)
    eager = DSAC(Config(algo="dsac"), 11, 3, torch.Generator().manual_seed(0))
    lrn = DSAC(Config(algo="dsac"), 11, 3, torch.Generator().manual_seed(0))

    def critic_part(obs, action, reward, next_obs, term, noise, alpha):  # type: ignore[no-untyped-def]
        with torch.no_grad():
            next_mean, next_std = lrn.target_actor(next_obs)
            next_action, next_log_prob = tanh_gaussian_sample(next_mean, next_std, noise)
            next_q = lrn.target_critics(next_obs, next_action)
            target = losses.soft_quantile_target(next_q, next_log_prob, reward, term,
                                                 lrn.config.gamma, alpha)
        q = lrn.critics(obs, action)
        if reference_loss:
            return losses.quantile_huber_loss(q, target, lrn.taus, 1.0)
        return lrn.critic_loss(q, target)

    def actor_part(obs, noise, alpha):  # type: ignore[no-untyped-def]
        mean, std = lrn.actor(obs)
        action, log_prob = tanh_gaussian_sample(mean, std, noise)
        q_pi = lrn.critics(obs, action, detached=True)
        return (losses.actor_loss(q_pi, log_prob, alpha)
                + losses.temperature_loss(lrn.log_entropy_coef, log_prob, lrn.target_entropy))

    cc = torch.compile(critic_part, dynamic=False)
    ac = torch.compile(actor_part, dynamic=False)

    def compiled_update() -> None:
        alpha = lrn.entropy_coef
        noise = torch.randn(256, 3, generator=lrn.generator)
        loss = cc(batch.obs, batch.action, batch.reward, batch.next_obs, batch.terminated,
                  noise, alpha)
        lrn.critic_opt.zero_grad(set_to_none=True)
        loss.backward()
        lrn.critic_opt.step()
        noise = torch.randn(256, 3, generator=lrn.generator)
        total = ac(batch.obs, noise, alpha)
        lrn.actor_opt.zero_grad(set_to_none=True)
        lrn.entropy_opt.zero_grad(set_to_none=True)
        total.backward()
        step_together(lrn.actor_opt, lrn.entropy_opt)
        with torch.no_grad():
            torch._foreach_lerp_(lrn._target, lrn._online, lrn.config.tau)

    t = time.perf_counter()
    for _ in range(3):
        compiled_update()
    compile_s = time.perf_counter() - t
    for _ in range(3):
        eager.update(batch)
    res = _interleaved({"eager": lambda: eager.update(batch), "compiled": compiled_update},
                       rounds=8, calls=25)
    return {"reference_loss": reference_loss, "cpp_wrapper": cpp_wrapper,
            "compile_plus_3_updates_s": compile_s, **res}


def bf16() -> dict[str, Any]:
    out: dict[str, Any] = {}
    batch = _batch(256)
    for cls, algo in ((DSAC, "dsac"), (SAC, "sac")):
        lrn = {m: cls(Config(algo=algo), 11, 3, torch.Generator().manual_seed(0))
               for m in ("highest", "medium")}
        fns = {m: (lambda m=m, lrn=lrn: lrn[m].update(batch)) for m in lrn}
        sets = {m: (lambda m=m: torch.set_float32_matmul_precision(m)) for m in lrn}
        try:
            out[algo] = _interleaved(fns, rounds=14, calls=25, before=sets)
        finally:
            torch.set_float32_matmul_precision("highest")
    return out


def fixed_cost() -> dict[str, Any]:
    from torch.utils._python_dispatch import TorchDispatchMode

    out: dict[str, Any] = {}
    for hidden, b in ((8, 8), (256, 256)):
        batch = _batch(b)
        lrn = DSAC(Config(algo="dsac", hidden_sizes=(hidden, hidden)), 11, 3,
                   torch.Generator().manual_seed(0))

        def forward_only(lrn: DSAC = lrn, batch: Batch = batch) -> None:
            alpha = lrn.entropy_coef
            with torch.no_grad():
                assert lrn.target_actor is not None
                nm, ns = lrn.target_actor(batch.next_obs)
                na, nlp = tanh_gaussian_sample(nm, ns, torch.randn(nm.shape,
                                                                   generator=lrn.generator))
                target = losses.soft_quantile_target(lrn.target_critics(batch.next_obs, na),
                                                     nlp, batch.reward, batch.terminated,
                                                     0.99, alpha)
                lrn.critic_loss(lrn.critics(batch.obs, batch.action), target)
                m, s = lrn.actor(batch.obs)
                a, lp = tanh_gaussian_sample(m, s, torch.randn(m.shape, generator=lrn.generator))
                losses.actor_loss(lrn.critics(batch.obs, a, detached=True), lp, alpha)
                losses.temperature_loss(lrn.log_entropy_coef, lp, lrn.target_entropy)

        class _Count(TorchDispatchMode):
            n = 0

            def __torch_dispatch__(self, func, types, args=(), kwargs=None):  # type: ignore[no-untyped-def]
                _Count.n += 1
                return func(*args, **(kwargs or {}))

        with torch.no_grad(), _Count():
            forward_only()
        res = _interleaved({"update": lambda lrn=lrn, batch=batch: lrn.update(batch),
                            "forward_no_grad": forward_only}, rounds=15, calls=30)
        out[f"{hidden}x{hidden}_batch{b}"] = {"forward_ops": _Count.n, **res}
    return out


def compiled_update() -> dict[str, Any]:
    from torch.profiler import profile

    out: dict[str, Any] = {}
    batch = _batch(256)
    for cls, algo, temp in ((DSAC, "dsac", "after_actor"), (DSAC, "dsac", "first"),
                            (SAC, "sac", "after_actor")):
        lrn = {p: cls(Config(algo=algo, temperature_update=temp, update_path=p), 11, 3,
                      torch.Generator().manual_seed(0)) for p in ("eager", "compiled")}
        t = time.perf_counter()
        lrn["compiled"].update(batch)
        first_call_s = time.perf_counter() - t
        for _ in range(5):
            lrn["eager"].update(batch)
            lrn["compiled"].update(batch)
        res = _interleaved({p: (lambda p=p, lrn=lrn: lrn[p].update(batch)) for p in lrn},
                           rounds=12, calls=20)
        entry: dict[str, Any] = {"first_compiled_call_s": first_call_s, **res}
        if algo == "dsac" and temp == "after_actor":
            with profile() as prof:
                for _ in range(20):
                    lrn["compiled"].update(batch)
            self_us = {e.key: e.self_cpu_time_total for e in prof.key_averages()}
            total = sum(self_us.values())
            matmul = sum(v for k, v in self_us.items() if k in ("aten::bmm", "aten::baddbmm",
                                                                 "aten::mm", "aten::addmm"))
            entry["profile_compiled_ms_per_update"] = {"total": total / 20 / 1e3,
                                                       "matmuls": matmul / 20 / 1e3}
        out[f"{algo}_{temp}"] = entry
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("probe", choices=["compile-losses", "bf16", "fixed-cost", "compiled-update"])
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--reference-loss", action="store_true")
    p.add_argument("--cpp-wrapper", action="store_true")
    p.add_argument("--out", type=Path, default=RESULTS)
    args = p.parse_args(argv)
    warnings.filterwarnings("ignore")
    torch.set_num_threads(args.threads)
    if args.probe == "compiled-update":
        res, key = compiled_update(), f"compiled-update-{args.threads}t"
    elif args.probe == "compile-losses":
        res = compile_losses(args.reference_loss, args.cpp_wrapper)
        key = "compile-losses" + ("-reference" if args.reference_loss else "") + \
              ("-cpp-wrapper" if args.cpp_wrapper else "")
    elif args.probe == "bf16":
        res, key = bf16(), "bf16"
    else:
        res, key = fixed_cost(), "fixed-cost"
    print(json.dumps({key: res}, indent=1))
    data = json.loads(args.out.read_text()) if args.out.exists() else {}
    data[key] = {"time": time.strftime("%Y-%m-%d %H:%M"), "torch": torch.__version__,
                 "threads": args.threads, **res}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(data, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
