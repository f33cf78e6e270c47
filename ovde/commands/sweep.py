"""``ovde sweep SWEEP_DIR``: a grid of runs on a local process pool or a Ray cluster.

The library is ``ovde.sweep``; this module only parses flags. At module level it imports only
the torch-free ``ovde.sweep.spec`` (for the suites' names); the training stack is imported
inside ``main``, so ``ovde --help`` stays fast.
"""

from __future__ import annotations

import argparse
import signal
import sys

from ovde.sweep.spec import suite_names

EXIT_RUNS_FAILED = 1
"""Exit status when at least one run failed or was interrupted (bad input exits 2)."""

_EPILOG = """\
examples:
  ovde sweep sweeps/tiny --algos dsac,ovde_g --seeds 0-1 --preset quickstart --budget 3000
  ovde sweep sweeps/t5 --suite table5                  # Table 5, 120 runs, local pool
  ovde sweep sweeps/t5-short --suite table5 --budget 20000 --seeds 0-2
  ovde sweep sweeps/alpha --algos ovde_g --envs ovde/GridChaos-v0 --preset paper-gridchaos \\
      --grid ovd.explore_step=0.01,0.05,0.1 --grid env_kwargs.noise=S,A
  ovde sweep /shared/sweeps/t3 --suite table3 --backend ray --address auto

suites: {suites}

Rerunning the same command skips finished runs and resumes interrupted ones. Each run is an
ordinary run directory at SWEEP_DIR/runs/<run_id>; SWEEP_DIR/sweep.json is the index (spec, run
ids, status, host, start, end, error). See docs/experiments.md.
"""


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to ``subparsers``."""
    p = subparsers.add_parser(
        "sweep", help="run a grid of runs (a study) on a local pool or a Ray cluster",
        description="Run every combination of algorithms, envs, seeds and grid values as an "
                    "ordinary run directory under SWEEP_DIR/runs, with an index "
                    "SWEEP_DIR/sweep.json.",
        epilog=_EPILOG.format(suites=", ".join(suite_names())),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("sweep_dir", metavar="SWEEP_DIR",
                   help="the sweep's directory: new or empty, or one made by the same spec "
                        "(then finished runs are skipped and interrupted ones resumed)")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--suite", default=None, metavar="NAME",
                     help=f"a shipped study: {', '.join(suite_names())} (default: none)")
    src.add_argument("--spec", default=None, metavar="FILE",
                     help="a YAML spec with keys algos, envs, seeds, preset, grid, set, "
                          "budget (default: none)")
    p.add_argument("--algos", default=None, metavar="A,B",
                   help="algorithms, comma-separated (required without --suite/--spec)")
    p.add_argument("--envs", default=None, metavar="ID,ID",
                   help="env ids, comma-separated (default: the spec's, else "
                        "ovde/GridChaos-v0)")
    p.add_argument("--seeds", default=None, metavar="S",
                   help="seeds: a range 0-4, a list 0,2,5 or one seed (default: the spec's, "
                        "else 0-4)")
    p.add_argument("--preset", default=None, metavar="NAME",
                   help="settings applied over the Config defaults, as in ovde train "
                        "(default: the spec's, else none)")
    p.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2",
                   help="one axis of the grid: any Config key, e.g. ovd.explore_step=0.01,0.05"
                        " or env_kwargs.noise=S,A; a YAML list for list values "
                        "(hidden_sizes=[[64,64],[128,128]]); repeatable (default: none)")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="KEY=VALUE",
                   help="a setting of every run, e.g. --set ovd.beta=2.4; repeatable "
                        "(default: none; runs use torch_threads=1 unless set)")
    p.add_argument("--budget", type=int, default=None, metavar="N",
                   help="total_steps of every run, for a reduced version of a study "
                        "(default: the spec's settings)")
    p.add_argument("--device", default=None, choices=["cpu", "cuda"],
                   help="where each run's networks live; cuda runs ask Ray for a GPU "
                        "(default: cpu)")
    p.add_argument("--backend", default="local", choices=["local", "ray"],
                   help="local: a process pool on this machine; ray: one Ray task per run "
                        "(pip install 'ovde[ray]') (default: local)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local pool size (default: CPU cores // torch threads per run)")
    p.add_argument("--address", default=None, metavar="ADDR",
                   help="Ray cluster address, e.g. auto or ray://head:10001 (default: a new "
                        "local Ray instance)")
    p.add_argument("--max-retries", type=int, default=3, metavar="N",
                   help="Ray: retries of a run whose worker died; each resumes from the "
                        "run's last checkpoint (default: 3)")
    p.add_argument("--gpus-per-run", type=float, default=1.0, metavar="G",
                   help="Ray: GPUs per run with --device cuda, fractions share one "
                        "(default: 1)")
    p.add_argument("--repair", action="store_true",
                   help="train nothing: rebuild SWEEP_DIR/sweep.json from this spec and the "
                        "intact run directories, and rewrite the damaged summary.json of "
                        "finished runs (default: off)")
    p.add_argument("--dry-run", action="store_true",
                   help="validate and list the runs, write nothing (default: off)")
    p.add_argument("--quiet", action="store_true",
                   help="no progress bar or per-run lines, only the last line and errors "
                        "(default: off)")
    return p


def main(args: argparse.Namespace) -> int:
    """Run ``ovde sweep``; ConfigError (exit 2, one line) propagates to the caller."""
    from ovde import sweep as lib

    if args.suite is not None:
        base, source = lib.load_suite(args.suite), f"suite {args.suite}"
    elif args.spec is not None:
        base, source = lib.load_spec_file(args.spec), f"spec {args.spec}"
    else:
        base, source = None, "flags"
    spec = lib.spec_with_flags(base, algos=args.algos, envs=args.envs, seeds=args.seeds,
                               preset=args.preset, grid=args.grid, sets=args.overrides,
                               budget=args.budget, device=args.device)
    if args.repair:
        result = lib.repair_sweep(args.sweep_dir, spec, source=source, quiet=args.quiet)
        print(f"repaired: {lib.summarize(result)}")
        return 0
    if args.dry_run:
        import os

        from ovde.estimate import busy_note, estimate_seconds, format_duration, probe_rates

        path, plans, old = lib.prepare(args.sweep_dir, spec)
        rates = probe_rates([p.config for p in plans], lambda i, n: i or print(
            f"ovde: timing {n} configuration(s) on this machine, a second or two each",
            file=sys.stderr))
        secs = [estimate_seconds(p.config, r) for p, r in zip(plans, rates, strict=True)]
        for plan, s in zip(plans, secs, strict=True):
            print(f"{plan.run_id}  ({plan.config.total_steps} steps, ~{format_duration(s)})")
        state = "new" if old is None else "existing, same spec"
        n = min(args.workers or lib.default_workers(max(max(1, p.config.torch_threads)
                                                        for p in plans)), len(plans))
        print(f"{len(plans)} runs in {path} ({state}); nothing written\n"
              f"{sum(p.config.total_steps for p in plans):,} env steps; ~"
              f"{format_duration(sum(secs))} of run time at the rates just measured here, one "
              f"run at a time; {n} workers share the cores: between ~"
              f"{format_duration(sum(secs) / n)} and ~{format_duration(sum(secs))}, plus "
              "start-up")
        note = busy_note(rates, secs, n, load=os.getloadavg()[0] if hasattr(os, "getloadavg")
                         else None, cores=os.cpu_count())
        if note:
            print(note)
        return 0
    try:
        result = lib.run_sweep(args.sweep_dir, spec, backend=args.backend,
                               workers=args.workers, address=args.address,
                               max_retries=args.max_retries, gpus_per_run=args.gpus_per_run,
                               quiet=args.quiet, source=source)
    except KeyboardInterrupt as exc:
        signum = int(getattr(exc, "signum", signal.SIGINT))
        print(f"ovde: sweep interrupted by {signal.Signals(signum).name}; rerun the same "
              "command to resume", file=sys.stderr)
        return 128 + signum
    print(lib.summarize(result))
    return 0 if result.ok else EXIT_RUNS_FAILED
