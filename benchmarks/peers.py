"""ovde against its peers, side by side: SB3 SAC, sb3-contrib TQC, sbx (JAX) SAC and TQC.

    pip install -e ".[peers]"     # sbx-rl and jax: the benchmark's own extra, not the library's
    .venv/bin/python benchmarks/peers.py                              # both tasks, 1 and 2 threads
    .venv/bin/python benchmarks/peers.py --envs Hopper-v5 --threads 1  # the goal's row

What is timed is ``benchmarks/speed.py``'s segment (its docstring says exactly what): one
spawned worker per configuration, each warmed up (``learning_starts`` uniform-random steps,
then ``--warmup-steps`` untimed training steps, in which torch.compile and XLA's JIT
compile), then ``--repeats`` interleaved rounds of ``--steps`` training steps (one env step and
one gradient update each), A B C ... then ... C B A, one worker at a time. A segment's rate
is steps / its wall time, so start-up, warm-up and compilation are outside it, as they are in
a difference of two run lengths. Networks 256x256, batch 256, 20 quantiles x 2 critics for the
distributional learners (TQC with no quantiles dropped, the same FLOPs as DSAC), lr 3e-4.

Threads: torch's ``set_num_threads``; sbx gets ``XLA_FLAGS=--xla_cpu_multi_thread_eigen=false
intra_op_parallelism_threads=1`` at one thread (``...=true ...=2`` at two), set in its worker
before jax is imported.

Rows: ``dsac``, ``sac``, ``ovde_g`` on the eager update (``ovde_g`` with its compiled explorer
step, ``OVDConfig.compile``), the same with ``+compiled`` (``Config.update_path =
"compiled"``), and the four peers. Results: benchmarks/results/peers.json and the generated
section of docs/benchmarks.md (``--no-docs`` skips it). The ratios are medians of per-round
ratios, so they need not equal the ratios of the median rates.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))  # benchmarks/ is not a package

import speed  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "peers.json"
DOCS = ROOT / "docs" / "benchmarks.md"
BEGIN, END = "<!-- BEGIN GENERATED: benchmarks/peers.py -->", "<!-- END GENERATED: peers -->"
ALGOS = ("dsac", "dsac+compiled", "sac", "sac+compiled", "doac", "doac+compiled",
         "ovde_g+compile", "ovde_g+compiled", "sb3_sac", "sb3_tqc", "sbx_sac", "sbx_tqc")


def sbx_available() -> bool:
    try:
        import sbx  # noqa: F401
    except ImportError:
        return False
    return True


def _ratio(times: dict[str, list[float]], a: str, b: str) -> float:
    """Median over rounds of rate(a) / rate(b) = time(b) / time(a)."""
    if a not in times or b not in times:
        return float("nan")
    return statistics.median(tb / ta for ta, tb in zip(times[a], times[b], strict=True))


def _dsac_same_path(algo: str) -> str:
    """The DSAC row on the update path of an explorer's row (OVDE_G, DOAC)."""
    return "dsac+compiled" if algo.endswith(speed.UPDATE_COMPILED_SUFFIX) else "dsac"


def summarise(raw: dict[str, Any], steps: int) -> list[dict[str, Any]]:
    rows = []
    for res in raw.values():
        env_id, threads = res["env_id"], res["threads"]
        times = {a: r["seconds"] for a, r in res["algos"].items()}
        for algo, secs in times.items():
            rates = [steps / t for t in secs]
            rows.append({
                "env": env_id, "threads": threads, "algo": algo,
                "steps_per_s": statistics.median(rates), "min": min(rates), "max": max(rates),
                "vs_sbx_tqc": _ratio(times, algo, "sbx_tqc"),
                "vs_sb3_tqc": _ratio(times, algo, "sb3_tqc"),
                "vs_dsac_same_path": (_ratio(times, _dsac_same_path(algo), algo)
                                      if algo.startswith(("ovde_g", "doac"))
                                      else float("nan")),
            })
    return rows


def _fmt(x: float, spec: str = ".2f") -> str:
    return "-" if x != x else format(x, spec)


def markdown(result: dict[str, Any]) -> str:
    meta = result["meta"]
    lines = [f"Command: `{meta['command']}`  ",
             f"Machine: {meta['machine']}, torch {meta['torch']}, jax {meta['jax']}; "
             f"{meta['steps']} timed steps x {meta['repeats']} interleaved rounds per "
             f"configuration after {meta['warmup_steps']} untimed training steps "
             f"(the compiles); {meta['time']}.", "",
             "| env | threads | algo | steps/s median | min-max | vs sbx TQC | vs SB3 TQC | "
             "wall / DSAC wall, same path (explorers) |",
             "|---|---:|---|---:|---:|---:|---:|---:|"]
    for r in result["summary"]:
        lines.append(f"| {r['env']} | {r['threads']} | {r['algo']} | {r['steps_per_s']:.1f} | "
                     f"{r['min']:.1f}-{r['max']:.1f} | {_fmt(r['vs_sbx_tqc'])} | "
                     f"{_fmt(r['vs_sb3_tqc'])} | {_fmt(r['vs_dsac_same_path'])} |")
    evals = [(key, a, r["eval_seconds_5_episodes"]) for key, res in result["raw"].items()
             for a, r in res["algos"].items() if "eval_seconds_5_episodes" in r]
    if evals:
        lines += ["", "Evaluation (5 deterministic GridChaos episodes, the actor's mean at each "
                  "step), seconds:", "", "| env@threads | algo | seconds |", "|---|---|---:|"]
        lines += [f"| {key} | {a} | {sec:.2f} |" for key, a, sec in evals]
    if result.get("compile_s"):
        lines += ["", "Warm-up segments (the first training steps: torch.compile / XLA JIT "
                  "included), seconds:", "",
                  "| env | threads | " + " | ".join(ALGOS) + " |",
                  "|---|---:|" + "---:|" * len(ALGOS)]
        for key, warm in result["compile_s"].items():
            env_id, threads = key.rsplit("@", 1)
            lines.append(f"| {env_id} | {threads} | "
                         + " | ".join(_fmt(warm.get(a, float("nan")), ".1f") for a in ALGOS)
                         + " |")
    return "\n".join(lines) + "\n"


def write_docs(md: str, path: Path = DOCS) -> None:
    text = path.read_text()
    block = f"{BEGIN}\n{md}{END}"
    if BEGIN in text:
        head, rest = text.split(BEGIN, 1)
        text = head + block + rest.split(END, 1)[1]
    else:
        text = text.rstrip("\n") + "\n\n## Against the peers (generated)\n\n" + block + "\n"
    path.write_text(text)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--envs", nargs="+", default=list(speed.ENVS), choices=list(speed.ENVS))
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    p.add_argument("--algos", nargs="+", default=list(ALGOS), choices=list(ALGOS))
    p.add_argument("--steps", type=int, default=400, help="timed steps per segment")
    p.add_argument("--repeats", type=int, default=5, help="interleaved rounds")
    p.add_argument("--warmup-steps", type=int, default=300, help="untimed training steps")
    p.add_argument("--learning-starts", type=int, default=1000)
    p.add_argument("--out", type=Path, default=RESULTS)
    p.add_argument("--no-docs", action="store_true")
    args = p.parse_args(argv)
    if any(t < 1 for t in args.threads):
        p.error("--threads: each must be >= 1")
    algos = list(args.algos)
    if not sbx_available():
        print("sbx not installed (pip install -e '.[peers]'): skipping the sbx rows")
        algos = [a for a in algos if a not in speed.SBX_ALGOS]
    if not speed.sb3_available():
        print("stable-baselines3 / sb3-contrib not installed: skipping the SB3 rows")
        algos = [a for a in algos if a not in speed.SB3_ALGOS]
    envs = [e for e in args.envs if e != "Hopper-v5" or speed.mujoco_available()]

    def log(msg: str) -> None:
        print(msg, flush=True)

    raw: dict[str, Any] = {}
    compile_s: dict[str, dict[str, float]] = {}
    for env_id in envs:
        for threads in args.threads:
            log(f"{env_id}, {threads} thread(s)")
            warm: dict[str, float] = {}

            def log_warm(msg: str, warm: dict[str, float] = warm) -> None:
                log(msg)
                if msg.startswith("  warm-up of "):
                    name, rest = msg.removeprefix("  warm-up of ").split(":", 1)
                    warm[name] = float(rest.split(" in ")[1].split(" s")[0])

            res = speed.run_env(env_id, algos, args.steps, args.repeats, args.warmup_steps,
                                args.learning_starts, log_warm, speed.HIDDEN, speed.BATCH,
                                threads)
            key = f"{env_id}@{threads}"
            raw[key] = {"env_id": env_id, "threads": threads,
                        "algos": {a: {k: r[k] for k in ("seconds", "peak_rss_mb",
                                                        "eval_seconds_5_episodes") if k in r}
                                  for a, r in res.items()}}
            compile_s[key] = warm
    import torch

    try:
        import jax
        jax_version = jax.__version__
    except ImportError:
        jax_version = None
    cmd = "python benchmarks/peers.py " + " ".join(argv if argv is not None else sys.argv[1:])
    result: dict[str, Any] = {
        "meta": {"command": cmd.strip(), "steps": args.steps, "repeats": args.repeats,
                 "warmup_steps": args.warmup_steps, "learning_starts": args.learning_starts,
                 "torch": torch.__version__, "jax": jax_version,
                 "machine": f"{platform.processor() or platform.machine()}, "
                            f"{os.cpu_count()} cores", "time": time.strftime("%Y-%m-%d %H:%M")},
        "raw": raw, "compile_s": compile_s,
    }
    result["summary"] = summarise(raw, args.steps)
    md = markdown(result)
    print()
    print(md)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    if not args.no_docs:
        write_docs(md)
    return result


if __name__ == "__main__":
    main()
