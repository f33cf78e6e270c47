"""``ovde inspect RUN_DIR --figure actions|uncertainty-map|visits``: what a run's critics
believe, from one of its checkpoints (docs/inspect.md; Figs. 3c, 7).

Nothing heavy is imported at module level: torch and matplotlib are imported in ``main``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

_EPILOG = """\
examples:
  ovde inspect runs/gc --figure actions                      # Fig. 3c at the newest checkpoint
  ovde inspect runs/gc --figure actions --checkpoint 134900  # a kept checkpoint ("epoch 1249")
  ovde inspect runs/gc --figure actions --state 0.2,-0.3 --actions "0,1;0.5,1"
  ovde inspect runs/gc --figure uncertainty-map              # Fig. 7d-f
  ovde inspect runs/gc --figure visits --from 100000 --to 135000   # Fig. 7a-c

writes <figure>_step<N>.png, .pdf and .csv (visits: visits_<from>-<to>.*) into --out.
Keep checkpoints at chosen steps while training: ovde train ... --set keep_checkpoints=[...].
"""


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "inspect", help="per-action uncertainty bars, uncertainty maps and state-visit "
                        "heatmaps of a run",
        description="Draw one figure of what a run's critics believe at one of its "
                    "checkpoints, as PNG and PDF with the numbers as CSV.",
        epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run directory (ovde train --run-dir)")
    p.add_argument("--figure", required=True, metavar="F",
                   help="actions: sigma_epistemic, sigma_aleatoric, Phi, the Eq. 9 objective "
                        "and DOAC's Q_UB for a set of actions at one state (Fig. 3c); "
                        "uncertainty-map: the aleatoric uncertainty, the epistemic/aleatoric "
                        "ratio and DOAC's uncertainty over the 2-D position at the policy's "
                        "mean action (Fig. 7d-f); visits: the state-visit heatmap of a window "
                        "of env steps (Fig. 7a-c)")
    p.add_argument("--checkpoint", type=int, default=None, metavar="STEP",
                   help="the checkpoint written at this env step: the newest or a kept one "
                        "(default: the newest)")
    p.add_argument("--state", default=None, metavar="X,Y,...",
                   help="actions: the state; uncertainty-map: the reference state whose "
                        "non-position entries the map uses (default: GridChaos, the centre "
                        "of the start rectangle; other envs, the first observation of "
                        "reset(seed=config seed))")
    p.add_argument("--actions", default=None, metavar="A;A;...",
                   help="actions: action vectors in [-1, 1]^A separated by ';', e.g. "
                        "'0,0;0.5,0' (default: GridChaos, the four compass moves; other envs, "
                        "the policy's mean action and its +/- --perturbation per dimension)")
    p.add_argument("--perturbation", type=float, default=0.5, metavar="D",
                   help="actions on envs without compass moves: the change of each action "
                        "entry (default: 0.5)")
    p.add_argument("--grid", type=int, default=50, metavar="N",
                   help="uncertainty-map: cells per axis, 1..1000 (default: 50, the visit "
                        "grid's)")
    p.add_argument("--from", dest="start", type=int, default=None, metavar="N",
                   help="visits: from after env step N, a multiple of the run's "
                        "visit_window (default: 0)")
    p.add_argument("--to", dest="stop", type=int, default=None, metavar="M",
                   help="visits: up to env step M, a multiple of visit_window or the last "
                        "recorded step (default: the checkpoint's step)")
    p.add_argument("--seed", type=int, default=0, metavar="S",
                   help="seed of the z-bar draws when ovd.k_samples > 1 (default: 0)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="where the files go (default: inspect/<RUN_DIR's name> in the current "
                        "directory; the run directory is left as it is)")


GRID_MAX = 1000
"""The largest ``--grid``: a 1000 x 1000 map is a million critic evaluations."""


def main(args: argparse.Namespace) -> int:
    from ovde.analysis.inspect import FIGURES, inspect_run
    from ovde.analysis.tables import check_choice
    from ovde.commands import writes_to
    from ovde.config import ConfigError

    check_choice("--figure", args.figure, FIGURES)
    if not 1 <= args.grid <= GRID_MAX:  # before anything is read or allocated
        raise ConfigError(f"--grid {args.grid}: must be in 1..{GRID_MAX} (cells per axis; "
                          f"{GRID_MAX}**2 states is the most one map evaluates)")
    out = (Path(args.out) if args.out is not None  # inspect_run's default: never the run dir
           else Path("inspect", Path(args.run_dir).resolve().name))
    with writes_to(out, args.out is not None):
        paths = inspect_run(Path(args.run_dir), args.figure, args.out,
                            checkpoint=args.checkpoint, state=args.state,
                            actions=args.actions, start=args.start, stop=args.stop,
                            perturbation=args.perturbation, grid=args.grid, seed=args.seed)
    print(f"wrote {', '.join(str(p) for p in paths)}")
    return 0
