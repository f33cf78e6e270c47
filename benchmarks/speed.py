"""Training-phase speed of ovde against Stable-Baselines3, side by side (issue 5).

    .venv/bin/python benchmarks/speed.py --steps 400 --repeats 7       # the full benchmark
    .venv/bin/python benchmarks/speed.py --tiny                        # CI smoke mode

What is timed: training-phase steps, each one env step plus one gradient update (256x256
networks, batch 256, lr 3e-4, 2 torch threads), after a warm-up that fills the replay past
``learning_starts`` and runs some untimed updates.

* ovde ``sac``, ``dsac``, ``doac``, ``ovde_g``, ``ovde_q``: the real loop, ``Trainer.run_steps``
  (exactly ``--steps`` act / env.step / store / update iterations, no evaluation).
  ``ovde_g+compile`` and ``ovde_q+compile`` are the same with ``OVDConfig.compile`` (compiled
  during the untimed warm-up).
* SB3 ``SAC`` and sb3-contrib ``TQC(n_quantiles=20, n_critics=2,
  top_quantiles_to_drop_per_net=0)``: ``model.learn(--steps, reset_num_timesteps=False)`` with
  ``learning_starts`` already passed, ``train_freq=1, gradient_steps=1``: their own collection
  (policy forward, env step through Monitor + DummyVecEnv, replay add) plus one ``train``.

Every configuration lives in its own spawned worker process (so its peak RSS is its own);
the parent sends "run one segment" to the workers in turn, A B C ... A B C ..., so that drift
on a shared machine hits every configuration alike. Ratios are medians of per-round ratios.
The parent also times a 256x256 float32 matmul at 2 threads, and the FLOP ceiling of an
update is that rate divided by the update's matmul FLOPs, counted analytically
(``update_flops``). Results go to benchmarks/results/speed.json and the generated section
of docs/benchmarks.md (``--no-docs`` skips the latter).
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import platform
import resource
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "speed.json"
DOCS = ROOT / "docs" / "benchmarks.md"
BEGIN, END = "<!-- BEGIN GENERATED: benchmarks/speed.py -->", "<!-- END GENERATED -->"

OVDE_ALGOS = ("sac", "dsac", "doac", "ovde_g", "ovde_q")
OVD_ALGOS = ("ovde_g", "ovde_q")
COMPILED = ("ovde_g+compile", "ovde_q+compile")
"""ovde_g / ovde_q with ``OVDConfig.compile`` (the per-step explorer math through torch.compile;
compiled during the untimed warm-up)."""
UPDATE_COMPILED_SUFFIX = "+compiled"
"""``<algo>+compiled``: ``Config.update_path = "compiled"`` (the whole update as one compiled
function, ``ovde.learners.compiled``), and for the OVD explorers ``OVDConfig.compile`` too;
compiled during the untimed warm-up. Used by benchmarks/peers.py."""
SB3_ALGOS = ("sb3_sac", "sb3_tqc")
SBX_ALGOS = ("sbx_sac", "sbx_tqc")
"""Stable-Baselines-Jax (JAX/XLA) SAC and TQC, the benchmark peers of benchmarks/peers.py
(installed by the ``peers`` extra only)."""
ENVS = ("Hopper-v5", "ovde/GridChaos-v0")
HIDDEN = (256, 256)
BATCH = 256
LR = 3e-4
N_QUANTILES = 20
THREADS = 2
BUFFER = {"Hopper-v5": 1_000_000, "ovde/GridChaos-v0": 100_000}
"""Replay capacity per task (Table 4: 1e6 MuJoCo, 1e5 the other tasks), the same for SB3."""
GRIDCHAOS_RUN = {"total_steps": 125_000, "steps_per_epoch": 100, "eval_episodes": 5,
                 "learning_starts": 1000}
"""The paper's GridChaos run (1250 epochs of 100 steps) for the full-run estimate."""


# -- analytic FLOPs ---------------------------------------------------------------------------
def _mlp_flops(sizes: list[int], batch: int, members: int) -> tuple[int, int]:
    """(forward FLOPs, FLOPs of one input-gradient or weight-gradient pass) of an MLP: each
    linear layer in -> out costs 2 B in out multiply-adds per member in each pass."""
    f = sum(2 * batch * i * o for i, o in zip(sizes[:-1], sizes[1:], strict=True)) * members
    return f, f


def update_flops(algo: str, obs_dim: int, act_dim: int, hidden: tuple[int, ...] = HIDDEN,
                 batch: int = BATCH, n_quantiles: int = N_QUANTILES, n_critics: int = 2) -> int:
    """Matmul FLOPs of one ovde update (``ActorCriticLearner.update``), counted layer by layer.

    Per linear layer and pass: 2 * B * in * out (times E for the critic ensemble). Passes:
    target actor (DSAC) or actor (SAC) forward at s'; target critics forward; critic forward,
    weight gradients of every layer, input gradients of every layer but the first; actor
    forward, critic forward at a ~ pi with input gradients of every layer (detached weights:
    no critic weight gradients), actor weight gradients of every layer and input gradients
    of every layer but the first. Elementwise work, Adam and Polyak are not counted.
    """
    n = 1 if algo == "sac" else n_quantiles
    actor = [obs_dim, *hidden, 2 * act_dim]
    critic = [obs_dim + act_dim, *hidden, n]

    def layers(sizes: list[int], members: int, skip_first: bool = False) -> int:
        pairs = list(zip(sizes[:-1], sizes[1:], strict=True))
        if skip_first:
            pairs = pairs[1:]
        return sum(2 * batch * i * o for i, o in pairs) * members

    total = layers(actor, 1) + layers(critic, n_critics)  # target
    total += layers(critic, n_critics) * 2 + layers(critic, n_critics, skip_first=True)  # critic
    total += layers(actor, 1) * 2 + layers(actor, 1, skip_first=True)  # actor fwd + grads
    total += layers(critic, n_critics) * 2  # critics at a ~ pi: forward + input gradients
    return total


def matmul_gflops(threads: int = THREADS, seconds: float = 1.0) -> float:
    """GFLOP/s of a [256, 256] @ [256, 256] float32 matmul at ``threads`` threads (best of 5)."""
    import torch

    torch.set_num_threads(threads)
    a, b = torch.randn(256, 256), torch.randn(256, 256)
    out = torch.empty(256, 256)
    for _ in range(50):
        torch.mm(a, b, out=out)
    best = 0.0
    for _ in range(5):
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds / 5:
            for _ in range(20):
                torch.mm(a, b, out=out)
            n += 20
        best = max(best, n * 2 * 256**3 / (time.perf_counter() - t0) / 1e9)
    return best


# -- workers ----------------------------------------------------------------------------------
def _base(algo: str) -> str:
    """The ovde algorithm name of a row ("ovde_g+compile", "dsac+compiled" -> the algo)."""
    return algo.removesuffix(UPDATE_COMPILED_SUFFIX).removesuffix("+compile")


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


class _OvdeRunner:
    def __init__(self, algo: str, env_id: str, learning_starts: int,
                 hidden: tuple[int, ...], batch: int, threads: int = THREADS) -> None:
        import ovde  # noqa: F401
        from ovde.config import Config, OVDConfig
        from ovde.trainer import Trainer

        compiled = algo.endswith(UPDATE_COMPILED_SUFFIX)
        extra: dict[str, Any] = ({"ovd": OVDConfig(compile=True)}
                                 if algo in COMPILED or (compiled and _base(algo) in OVD_ALGOS)
                                 else {})
        if compiled:
            extra["update_path"] = "compiled"
        self.config = Config(algo=_base(algo), env_id=env_id, seed=0, total_steps=10**8,
                             steps_per_epoch=learning_starts, learning_starts=learning_starts,
                             buffer_size=BUFFER[env_id], batch_size=batch, lr=LR,
                             hidden_sizes=hidden, n_quantiles=N_QUANTILES, eval_episodes=0,
                             torch_threads=threads, **extra)
        self.trainer = Trainer(self.config)
        self.trainer.run_epoch()  # the uniform-random warm-up steps, no updates

    def run(self, steps: int) -> float:
        t0 = time.perf_counter()
        self.trainer.run_steps(steps)  # exactly `steps` env steps, whatever the epoch count
        return time.perf_counter() - t0

    def eval_seconds(self, episodes: int) -> float:
        t = self.trainer
        t.config = replace(t.config, eval_episodes=episodes)
        t0 = time.perf_counter()
        t.evaluate()
        t.config = replace(t.config, eval_episodes=0)
        return time.perf_counter() - t0

    def replay(self) -> dict[str, float]:
        b = self.trainer.buffer
        raw = b.capacity * (2 * b.obs_dim + b.act_dim + 2) * 4
        return {"bytes": b.nbytes, "raw_bytes": raw, "capacity": b.capacity}


class _SB3Runner:
    """SB3 SAC / sb3-contrib TQC, or (``sbx_*``) their Stable-Baselines-Jax ports, which take
    the same arguments: ``learn`` past ``learning_starts`` at construction."""

    def __init__(self, algo: str, env_id: str, learning_starts: int, hidden: tuple[int, ...],
                 batch: int, threads: int = THREADS) -> None:
        if algo in SBX_ALGOS:  # XLA's CPU threads, before jax is imported
            os.environ["XLA_FLAGS"] = (f"--xla_cpu_multi_thread_eigen={str(threads > 1).lower()}"
                                       f" intra_op_parallelism_threads={threads}")
        import gymnasium as gym
        import torch

        import ovde  # noqa: F401  (registers ovde/GridChaos-v0)

        torch.set_num_threads(threads)
        env = gym.make(env_id)
        kw: dict[str, Any] = dict(learning_rate=LR, buffer_size=BUFFER[env_id], batch_size=batch,
                                  learning_starts=learning_starts, train_freq=1, gradient_steps=1,
                                  policy_kwargs={"net_arch": list(hidden)}, seed=0, verbose=0)
        quantiles = {"n_quantiles": N_QUANTILES, "n_critics": 2}
        if algo == "sb3_sac":
            from stable_baselines3 import SAC

            self.model = SAC("MlpPolicy", env, device="cpu", **kw)
        elif algo == "sb3_tqc":
            from sb3_contrib import TQC

            kw["policy_kwargs"] = {**kw["policy_kwargs"], **quantiles}
            self.model = TQC("MlpPolicy", env, top_quantiles_to_drop_per_net=0, device="cpu",
                             **kw)
        elif algo == "sbx_sac":
            from sbx import SAC as SBXSAC

            self.model = SBXSAC("MlpPolicy", env, **kw)
        else:
            from sbx import TQC as SBXTQC

            kw["policy_kwargs"] = {**kw["policy_kwargs"], **quantiles}
            self.model = SBXTQC("MlpPolicy", env, top_quantiles_to_drop_per_net=0, **kw)
        self.model.learn(learning_starts, log_interval=10**9)

    def run(self, steps: int) -> float:
        t0 = time.perf_counter()
        self.model.learn(steps, reset_num_timesteps=False, log_interval=10**9)
        return time.perf_counter() - t0

    def replay(self) -> dict[str, float]:
        rb = self.model.replay_buffer
        arrays = [rb.observations, rb.actions, rb.rewards, rb.dones, rb.timeouts]
        if getattr(rb, "next_observations", None) is not None:
            arrays.append(rb.next_observations)
        obs_dim = int(rb.obs_shape[0])
        act_dim = int(rb.action_dim)
        raw = rb.buffer_size * (2 * obs_dim + act_dim + 2) * 4
        return {"bytes": sum(a.nbytes for a in arrays), "raw_bytes": raw,
                "capacity": rb.buffer_size}


def _worker(conn: Any, algo: str, env_id: str, learning_starts: int,
            hidden: tuple[int, ...], batch: int, threads: int = THREADS) -> None:
    try:
        if algo in SB3_ALGOS or algo in SBX_ALGOS:
            runner: Any = _SB3Runner(algo, env_id, learning_starts, hidden, batch, threads)
        else:
            runner = _OvdeRunner(algo, env_id, learning_starts, hidden, batch, threads)
        conn.send(("ready", None))
        while True:
            cmd, arg = conn.recv()
            if cmd == "run":
                conn.send(("ok", runner.run(arg)))
            elif cmd == "eval":
                conn.send(("ok", runner.eval_seconds(arg)))
            elif cmd == "stats":
                conn.send(("ok", {"peak_rss_mb": _peak_rss_mb(), "replay": runner.replay()}))
            else:
                conn.send(("ok", None))
                return
    except Exception as exc:  # report, do not hang the parent
        import traceback

        conn.send(("error", f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}"))


class Worker:
    def __init__(self, ctx: Any, algo: str, env_id: str, learning_starts: int,
                 hidden: tuple[int, ...] = HIDDEN, batch: int = BATCH,
                 threads: int = THREADS) -> None:
        self.algo, self.env_id = algo, env_id
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker, args=(child, algo, env_id, learning_starts,
                                                      hidden, batch, threads), daemon=True)
        self.proc.start()
        self.error: str | None = None

    def wait_ready(self) -> None:
        self._recv()

    def _recv(self) -> Any:
        status, value = self.conn.recv()
        if status == "error":
            self.error = value
            raise RuntimeError(f"{self.algo} on {self.env_id}: {value}")
        return value

    def call(self, cmd: str, arg: Any = None) -> Any:
        self.conn.send((cmd, arg))
        return self._recv()

    def close(self) -> None:
        try:
            self.call("quit")
        except (RuntimeError, EOFError, BrokenPipeError):
            pass
        self.proc.join(timeout=10)


def sb3_available() -> bool:
    try:
        import sb3_contrib  # noqa: F401
        import stable_baselines3  # noqa: F401
    except ImportError:
        return False
    return True


def mujoco_available() -> bool:
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return False
    return True


# -- the benchmark ----------------------------------------------------------------------------
def run_env(env_id: str, algos: list[str], steps: int, repeats: int, warmup_steps: int,
            learning_starts: int, log: Any, hidden: tuple[int, ...] = HIDDEN,
            batch: int = BATCH, threads: int = THREADS) -> dict[str, Any]:
    ctx = mp.get_context("spawn")
    workers: dict[str, Worker] = {}
    try:
        for algo in algos:
            log(f"  starting {algo} on {env_id}")
            workers[algo] = Worker(ctx, algo, env_id, learning_starts, hidden, batch, threads)
        for w in workers.values():  # started in parallel; wait for each to be built
            w.wait_ready()
        for algo, w in workers.items():  # untimed updates: allocator, caches, Adam state, JIT
            t0 = time.perf_counter()
            w.call("run", warmup_steps)
            log(f"  warm-up of {algo}: {warmup_steps} steps in {time.perf_counter() - t0:.1f} s")
        times: dict[str, list[float]] = {a: [] for a in algos}
        for r in range(repeats):
            order = algos if r % 2 == 0 else algos[::-1]  # A B C, C B A, ...
            for algo in order:
                times[algo].append(workers[algo].call("run", steps))
            log(f"  round {r + 1}/{repeats}: " + ", ".join(
                f"{a} {steps / times[a][-1]:.1f}/s" for a in algos))
        out: dict[str, Any] = {}
        for algo, w in workers.items():
            stats = w.call("stats")
            entry = {"seconds": times[algo], "steps_per_s": [steps / t for t in times[algo]],
                     **stats}
            if env_id == "ovde/GridChaos-v0" and _base(algo) in OVDE_ALGOS:
                entry["eval_seconds_5_episodes"] = w.call("eval", 5)
            out[algo] = entry
        return out
    finally:
        for w in workers.values():
            w.close()


def _median(xs: list[float]) -> float:
    return statistics.median(xs) if xs else math.nan


def summarise(raw: dict[str, dict[str, Any]], gflops: float, hidden: tuple[int, ...] = HIDDEN,
              batch: int = BATCH) -> dict[str, Any]:
    """Medians, per-round ratios, FLOP-ceiling fractions and target verdicts."""
    dims = {"Hopper-v5": (11, 3), "ovde/GridChaos-v0": (2, 2)}
    rows: list[dict[str, Any]] = []
    targets: list[dict[str, Any]] = []
    estimates: list[dict[str, Any]] = []
    for env_id, res in raw.items():
        obs_dim, act_dim = dims[env_id]

        def ratio(a: str, b: str, res: dict[str, Any] = res) -> float:
            if a not in res or b not in res:
                return math.nan
            return _median([x / y for x, y in zip(res[a]["steps_per_s"], res[b]["steps_per_s"],
                                                  strict=True)])

        def wall_ratio(a: str, b: str, res: dict[str, Any] = res) -> float:
            if a not in res or b not in res:
                return math.nan
            return _median([x / y for x, y in zip(res[a]["seconds"], res[b]["seconds"],
                                                  strict=True)])

        for algo, e in res.items():
            sps = e["steps_per_s"]
            row = {"env": env_id, "algo": algo, "median": _median(sps), "min": min(sps),
                   "max": max(sps), "ms_per_step": 1e3 / _median(sps),
                   "vs_sb3_sac": ratio(algo, "sb3_sac"), "peak_rss_mb": e["peak_rss_mb"],
                   "replay_mb": e["replay"]["bytes"] / 2**20,
                   "replay_raw_mb": e["replay"]["raw_bytes"] / 2**20}
            if _base(algo) in OVDE_ALGOS:
                flops = update_flops(_base(algo), obs_dim, act_dim, hidden, batch)
                row["update_mflop"] = flops / 1e6
                row["ceiling_steps_per_s"] = gflops * 1e9 / flops
                row["ceiling_fraction"] = row["median"] / row["ceiling_steps_per_s"]
            else:
                row["update_mflop"] = row["ceiling_steps_per_s"] = row["ceiling_fraction"] = \
                    math.nan
            row["vs_tqc"] = ratio(algo, "sb3_tqc") if _base(algo) in ("dsac", "doac", "ovde_g",
                                                                      "ovde_q") else math.nan
            rows.append(row)
            if "eval_seconds_5_episodes" in e:
                g = GRIDCHAOS_RUN
                train_s = (g["total_steps"] - g["learning_starts"]) / _median(sps)
                eval_s = g["total_steps"] / g["steps_per_epoch"] * e["eval_seconds_5_episodes"]
                estimates.append({"algo": algo, "train_s": train_s, "eval_s": eval_s,
                                  "total_min": (train_s + eval_s) / 60.0})

        def target(name: str, value: float, goal: float, higher: bool, env_id: str = env_id
                   ) -> None:
            met = value >= goal if higher else value <= goal
            gap = value / goal
            targets.append({"target": name, "env": env_id, "value": value, "goal": goal,
                            "met": bool(met) if math.isfinite(value) else None,
                            "shortfall": None if met or not math.isfinite(value) else
                            (f"{(1 - gap) * 100:.0f}% short" if higher else
                             f"{(gap - 1) * 100:.0f}% over")})

        target("dsac steps/s >= 3x TQC(20)", ratio("dsac", "sb3_tqc"), 3.0, True)
        target("sac steps/s >= 2x SB3 SAC", ratio("sac", "sb3_sac"), 2.0, True)
        target("ovde_g wall/step <= 1.10x dsac", wall_ratio("ovde_g", "dsac"), 1.10, False)
        target("ovde_q wall/step <= 1.10x dsac", wall_ratio("ovde_q", "dsac"), 1.10, False)
        for algo in COMPILED:
            if algo in res:
                target(f"{algo} wall/step <= 1.10x dsac", wall_ratio(algo, "dsac"), 1.10, False)
        for algo, e in res.items():
            if algo in OVDE_ALGOS:
                rp = e["replay"]
                target(f"{algo} replay bytes <= 1.5x raw", rp["bytes"] / rp["raw_bytes"], 1.5,
                       False)
                break
    for est in estimates:
        targets.append({"target": f"full GridChaos run ({est['algo']}) <= 10 min",
                        "env": "ovde/GridChaos-v0", "value": est["total_min"], "goal": 10.0,
                        "met": est["total_min"] <= 10.0,
                        "shortfall": None if est["total_min"] <= 10.0 else
                        f"{(est['total_min'] / 10.0 - 1) * 100:.0f}% over"})
    return {"rows": rows, "targets": targets, "gridchaos_run_estimates": estimates}


def _fmt(x: float, spec: str = ".2f") -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def markdown(result: dict[str, Any]) -> str:
    s = result["summary"]
    meta = result["meta"]
    lines = [
        f"Command: `{meta['command']}`  ",
        f"Machine: {meta['machine']}, torch {meta['torch']}, {THREADS} threads, "
        f"networks {tuple(meta['hidden'])}, batch {meta['batch']}; "
        f"{meta['steps']} timed steps x {meta['repeats']} interleaved rounds per configuration "
        f"after {meta['warmup_steps']} untimed training steps; "
        f"256x256 float32 matmul: {meta['matmul_gflops']:.0f} GFLOP/s.",
        "",
        "| env | algo | steps/s median | min-max | ms/step | vs SB3 SAC | vs TQC(20) "
        "| update MFLOP | FLOP-ceiling steps/s | % of ceiling | peak RSS MB | replay MB / raw MB |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in s["rows"]:
        lines.append(
            f"| {r['env']} | {r['algo']} | {r['median']:.1f} | {r['min']:.1f}-{r['max']:.1f} "
            f"| {r['ms_per_step']:.2f} | {_fmt(r['vs_sb3_sac'])} | {_fmt(r['vs_tqc'])} "
            f"| {_fmt(r['update_mflop'], '.0f')} | {_fmt(r['ceiling_steps_per_s'], '.0f')} "
            f"| {_fmt(100 * r['ceiling_fraction'], '.0f')} | {r['peak_rss_mb']:.0f} "
            f"| {r['replay_mb']:.1f} / {r['replay_raw_mb']:.1f} |")
    lines += ["", "| target | env | measured | goal | met | by how much |",
              "|---|---|---:|---:|---|---|"]
    for t in s["targets"]:
        met = {True: "yes", False: "**no**", None: "-"}[t["met"]]
        lines.append(f"| {t['target']} | {t['env']} | {_fmt(t['value'])} | {t['goal']:g} "
                     f"| {met} | {t['shortfall'] or ''} |")
    if s["gridchaos_run_estimates"]:
        g = GRIDCHAOS_RUN
        lines += ["", f"Full GridChaos run estimate ({g['total_steps']:,} steps, "
                  f"{g['total_steps'] // g['steps_per_epoch']} evaluations of "
                  f"{g['eval_episodes']} episodes), extrapolated from the timed segments above "
                  "plus one timed evaluation:", "",
                  "| algo | training min | evaluation min | total min |", "|---|---:|---:|---:|"]
        for e in s["gridchaos_run_estimates"]:
            lines.append(f"| {e['algo']} | {e['train_s'] / 60:.1f} | {e['eval_s'] / 60:.1f} "
                         f"| {e['total_min']:.1f} |")
    return "\n".join(lines) + "\n"


def write_docs(md: str, path: Path = DOCS) -> None:
    text = path.read_text() if path.exists() else f"# Benchmarks\n\n{BEGIN}\n{END}\n"
    if BEGIN not in text or END not in text:
        text += f"\n{BEGIN}\n{END}\n"
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    path.write_text(f"{head}{BEGIN}\n{md}{END}{tail}")


def main(argv: list[str] | None = None) -> dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--steps", type=int, default=400, help="timed steps per segment")
    p.add_argument("--repeats", type=int, default=7, help="interleaved rounds")
    p.add_argument("--warmup-steps", type=int, default=200, help="untimed training steps")
    p.add_argument("--learning-starts", type=int, default=1000)
    p.add_argument("--envs", nargs="+", default=list(ENVS))
    p.add_argument("--algos", nargs="+", default=[*OVDE_ALGOS, *COMPILED, *SB3_ALGOS])
    p.add_argument("--hidden", type=int, nargs="+", default=list(HIDDEN))
    p.add_argument("--batch", type=int, default=BATCH)
    p.add_argument("--tiny", action="store_true",
                   help="smoke mode: a few hundred steps, small warm-up, no docs update")
    p.add_argument("--out", type=Path, default=None,
                   help=f"JSON path (default {RESULTS.relative_to(ROOT)}; --tiny: none)")
    p.add_argument("--no-docs", action="store_true")
    args = p.parse_args(argv)
    if args.tiny:  # no compile rows: a compile takes longer than the whole smoke run
        args.algos = [a for a in args.algos if a not in COMPILED]
        args.steps, args.repeats, args.warmup_steps, args.learning_starts = 60, 2, 10, 100
        args.hidden, args.batch, args.envs, args.no_docs = [32, 32], 32, ["ovde/GridChaos-v0"], True
    algos = list(args.algos)
    known = (*OVDE_ALGOS, *COMPILED, *SB3_ALGOS)
    bad = [a for a in algos if a not in known]
    if bad:
        p.error(f"--algos {' '.join(bad)}: unknown; choose from {', '.join(known)}")
    bad_envs = [e for e in args.envs if e not in ENVS]
    if bad_envs:
        p.error(f"--envs {' '.join(bad_envs)}: unknown; choose from {', '.join(ENVS)}")
    if not sb3_available():
        print("stable-baselines3 / sb3-contrib not installed: skipping the SB3 rows")
        algos = [a for a in algos if a not in SB3_ALGOS]
    envs = list(args.envs)
    if "Hopper-v5" in envs and not mujoco_available():
        print("mujoco not installed: skipping Hopper-v5")
        envs.remove("Hopper-v5")

    def log(msg: str) -> None:
        print(msg, flush=True)

    import torch

    gflops = matmul_gflops()
    log(f"256x256 matmul at {THREADS} threads: {gflops:.0f} GFLOP/s")
    raw = {}
    for env_id in envs:
        raw[env_id] = run_env(env_id, algos, args.steps, args.repeats, args.warmup_steps,
                              args.learning_starts, log, tuple(args.hidden),
                              args.batch)
    gflops = max(gflops, matmul_gflops())
    cmd = "python benchmarks/speed.py " + " ".join(argv if argv is not None else sys.argv[1:])
    result = {
        "meta": {"command": cmd.strip(), "steps": args.steps, "repeats": args.repeats,
                 "warmup_steps": args.warmup_steps, "learning_starts": args.learning_starts,
                 "threads": THREADS, "hidden": list(args.hidden), "batch": args.batch, "lr": LR,
                 "matmul_gflops": gflops, "torch": torch.__version__,
                 "machine": f"{platform.processor() or platform.machine()}, "
                            f"{os.cpu_count()} cores", "time": time.strftime("%Y-%m-%d %H:%M")},
        "raw": raw,
    }
    result["summary"] = summarise(raw, gflops, tuple(args.hidden), args.batch)
    md = markdown(result)
    print()
    print(md)
    out = args.out if args.out is not None else (None if args.tiny else RESULTS)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(result, indent=1))
    if not args.no_docs:
        write_docs(md)
    return result


if __name__ == "__main__":
    main()
