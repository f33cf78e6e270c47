"""Start-up time of the command line and of ``import ovde``, and that torch stays unloaded.

    .venv/bin/python benchmarks/startup.py [--repeats 15]

Each command runs ``--repeats`` times in a fresh interpreter; reported: the median wall time
and the median CPU time (user + system, from ``resource.getrusage`` of the child). On a machine
that other work shares, wall time includes waiting for a core; CPU time is what the command
itself costs. Writes benchmarks/results/startup.json.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

BIN = Path(sys.executable).parent
COMMANDS = {
    "import ovde": [sys.executable, "-c", "import ovde"],
    "ovde --help": [str(BIN / "ovde"), "--help"],
    "ovde train --help": [str(BIN / "ovde"), "train", "--help"],
    "python -c pass (interpreter floor)": [sys.executable, "-c", "pass"],
}


def measure(cmd: list[str], repeats: int) -> dict[str, float]:
    walls, cpus = [], []
    for _ in range(repeats):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        walls.append(time.perf_counter() - t0)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return {"wall_s_median": statistics.median(walls), "wall_s_min": min(walls),
            "cpu_s_median": statistics.median(cpus)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=15)
    p.add_argument("--out", type=Path,
                   default=Path(__file__).parent / "results" / "startup.json")
    args = p.parse_args(argv)
    torch_free = subprocess.run(
        [sys.executable, "-c", "import sys, ovde, ovde.cli, ovde.commands.train; "
         "print('torch' in sys.modules)"], check=True, capture_output=True, text=True)
    out = {"torch_loaded_by_import_ovde_and_the_cli": torch_free.stdout.strip() == "True",
           "repeats": args.repeats,
           "commands": {name: measure(cmd, args.repeats) for name, cmd in COMMANDS.items()}}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1) + "\n")
    for name, m in out["commands"].items():
        print(f"{name:38s} wall {m['wall_s_median']:.3f} s (min {m['wall_s_min']:.3f})  "
              f"cpu {m['cpu_s_median']:.3f} s")
    print(f"torch loaded: {out['torch_loaded_by_import_ovde_and_the_cli']}; wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
