"""What a study's critics learned of the noise, by noise region: sigma_aleatoric and the rest.

    .venv/bin/python studies/by_region.py studies/noisy_idp

For every finished run below the study that still has its checkpoints (the sweep keeps them
locally; they are not committed), loads the newest checkpoint (``ovde.analysis.inspect``),
takes the states of its replay buffer (the states its training visited), splits them by the
env's noise region (noisy MuJoCo: ``env.unwrapped.noise.region_of``, region 0 the noisy one,
docs/envs.md; GridChaos: the quadrant), and evaluates the critics at each state and the
policy's mean action tanh(mu_T(s)), the point where the explorers evaluate them: means of
sigma_aleatoric, sigma_epistemic, Phi and m (``action_values``, Eqs. 11-13, 15), and the
region's share of the states and its mean stay (consecutive steps of one episode in it,
``region_stays``: a stay much shorter than the return's horizon 1 / (1 - gamma) mixes the
regions' noise into every return). For the algorithms that shift the behaviour mean (OVD and OAC
explorers) it also evaluates the run's own explorer there and the critics at the behaviour
mean tanh(mu_E(s)): the shift in policy stds, ``d_sigma_aleatoric`` = sigma_aleatoric at mu_E
minus at mu_T (negative: the shift turns towards actions whose outcome the critics think less
noisy), the share of states where it is negative (0.5: no preference), and
``d_sigma_epistemic`` likewise (nan for algorithms without a shift). Writes
STUDY/by_region.md and STUDY/by_region.csv; the per-algorithm lines are means over its runs
(per algorithm and grid setting where the sweep had a grid, as in ``studies/summarize.py``,
and per env where the study has several). A pure function of the checkpoints.

Checkpoints stay on the machine that ran a run, so a study that spans machines or sessions
has checkpoints for only some of its runs at a time. The rows of an existing
STUDY/by_region.csv whose run (algo, env, seed) has no checkpoint now are kept and reported
with the new ones (each kept run is named on stderr); a run with a checkpoint replaces its
old rows. ``--fresh`` drops the old rows instead.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

import numpy as np
import torch

from ovde.analysis.inspect import (
    action_values,
    checkpointed_runs,
    load_run,
    policy_mean_action,
    region_stays,
    replay_in_time_order,
)
from ovde.analysis.report import fmt_cell, group_means, markdown_table, setting_of
from ovde.ovd_math import shift_in_std
from ovde.registry import get_algorithm

COLS = ("share", "stay", "sigma_aleatoric", "sigma_epistemic", "phi", "m", "shift_std",
        "d_sigma_aleatoric", "share_d_aleatoric_negative", "d_sigma_epistemic")
CSV_COLS = ("algo", "env", "seed", "env_steps", "region", "states", *COLS)
"""by_region.csv's columns: one row per run and region."""
AT_MEAN = ("sigma_aleatoric", "sigma_epistemic", "phi", "m")
"""The critics' values at the policy's mean action; the other columns (after share) come from
the explorer's shift; ``stay`` is the buffer's mean stay in the region, in steps."""


def regions_of(run, obs: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:  # type: ignore[no-untyped-def]
    """Region index per state and the regions' names (with the env's noise variance)."""
    env = run.env.unwrapped
    noise = getattr(env, "noise", None)
    if noise is not None and hasattr(noise, "region_of"):
        idx = obs[:, noise.region_index] >= noise.region_threshold
        var = list(noise.noise_var)
        off = ", noise off" if noise.noise_prob == 0.0 else ""  # a control: the regions, no gusts
        return idx.astype(int), {r: f"region {r} (var {var[r]:g}{off})" for r in (0, 1)}
    from ovde.envs.grid_chaos import GridChaos, quadrant_of

    if isinstance(env, GridChaos):  # the observation is the position (x, y)
        q = np.array([quadrant_of(float(x), float(y)) for x, y in obs[:, :2]])
        var = list(env.noise_variances)
        return q, {k: f"quadrant {k} (var {var[k - 1]:g})" for k in (1, 2, 3, 4)}
    raise SystemExit(f"{run.config.env_id}: no noise regions known to this script")


def run_rows(run_dir: Path) -> list[dict[str, object]]:
    run = load_run(run_dir)
    replay = run.state["replay"]
    n = int(replay["size"])
    obs_t = replay["obs"][:n].to(torch.float32)
    obs = obs_t.numpy().astype(np.float64)
    reg, names = regions_of(run, obs)
    explorer = get_algorithm(run.config.algo).explorer
    shifts = explorer in ("ovd", "oac")
    timed = replay_in_time_order(replay)
    stays = region_stays(regions_of(run, timed["obs"])[0], timed["episode_end"], list(names))
    vals: dict[str, list[torch.Tensor]] = {k: [] for k in COLS[2:] if shifts or k in AT_MEAN}
    ex_fn = run.explorer() if shifts else None
    for i in range(0, n, 4096):
        o = obs_t[i:i + 4096]
        a = policy_mean_action(run.actor, o)
        noise = run.z_noise()
        out = action_values(run.critic, o, a, run.config.ovd, run.config.oac, noise)
        for k in AT_MEAN:
            vals[k].append(out[k])
        if not shifts:
            continue
        with torch.no_grad():
            mean, std = run.actor(o)
        ex = ex_fn.behaviour_mean(o, mean, std, run.critic)
        at_e = action_values(run.critic, o, torch.tanh(ex.mean.detach()), run.config.ovd,
                             run.config.oac, noise)  # the same z-bar draws at both actions
        d_al = at_e["sigma_aleatoric"] - out["sigma_aleatoric"]
        vals["shift_std"].append(shift_in_std(ex.mean.detach() - mean, std).to(torch.float64))
        vals["d_sigma_aleatoric"].append(d_al)
        vals["share_d_aleatoric_negative"].append((d_al < 0).to(torch.float64))
        vals["d_sigma_epistemic"].append(at_e["sigma_epistemic"] - out["sigma_epistemic"])
    cat = {k: torch.cat(v).numpy() for k, v in vals.items()}
    rows = []
    for r, name in names.items():
        mask = reg == r
        row: dict[str, object] = {"algo": setting_of(run_dir, run.config.algo),
                                  "env": run.config.env_id, "seed": run.config.seed,
                                  "env_steps": run.env_steps, "region": name,
                                  "states": int(mask.sum()), "share": float(mask.mean()),
                                  "stay": stays[r]}
        for k in COLS[2:]:
            row[k] = float(cat[k][mask].mean()) if k in cat and mask.any() else math.nan
        rows.append(row)
    return rows


def report_lines(rows: list[dict[str, object]]) -> list[str]:
    """by_region.md's lines: the per-algorithm-and-region means, then every run's rows."""
    cols = list(CSV_COLS)
    several = len({r["env"] for r in rows}) > 1  # a probe over tasks: one line per algo and env
    groups = group_means(rows, lambda r: (f"{r['algo']} on {r['env']}" if several
                                          else str(r["algo"]), str(r["region"])), COLS)
    lines = ["Per algorithm and noise region: means over its runs of the critics' values at "
             "the replay buffer's states and the policy's mean action, at each run's last "
             "checkpoint (share: the region's fraction of those states; stay: the mean "
             "number of consecutive steps of an episode spent in the region), and for the "
             "algorithms that shift the behaviour mean the shift in policy stds and what it "
             "changes: d_sigma_* = sigma at tanh(mu_E) minus at tanh(mu_T), and the share of "
             "states "
             "where the shift lowers sigma_aleatoric. Made by "
             "`studies/by_region.py` from the runs' checkpoints.", "",
             *markdown_table(["algorithm", "region", "runs", *COLS],
                             [[algo, region, str(n), *cells]
                              for (algo, region), n, cells in groups], right_from=2)]
    lines += ["", "Per run:", "",
              *markdown_table(cols, [[fmt_cell(r[k]) for k in cols] for r in rows])]
    return lines


def _run_key(row: dict[str, object]) -> tuple[str, str, int]:
    return str(row["algo"]), str(row["env"]), int(str(row["seed"]))


def read_rows(path: Path) -> list[dict[str, object]]:
    """A by_region.csv's rows with their numbers as numbers (the inverse of its writer)."""
    with path.open(newline="") as fh:
        rows: list[dict[str, object]] = []
        for raw in csv.DictReader(fh):
            if set(raw) != set(CSV_COLS):
                raise SystemExit(f"{path}: columns {sorted(raw)} are not by_region.csv's "
                                 f"{list(CSV_COLS)}; rerun with --fresh")
            row: dict[str, object] = dict(raw)
            for k in ("seed", "env_steps", "states"):
                row[k] = int(raw[k])
            for k in COLS:
                row[k] = float(raw[k])
            rows.append(row)
    return rows


def merge_rows(old: list[dict[str, object]],
               new: list[dict[str, object]]) -> tuple[list[dict[str, object]], list[str]]:
    """``new``'s rows with those of ``old`` whose run is not in ``new``, sorted by run (algo,
    env, seed; the sort is stable, so each run keeps its own row order); and the kept runs'
    names."""
    fresh = {_run_key(r) for r in new}
    kept = [r for r in old if _run_key(r) not in fresh]
    names = sorted({f"{a}/{e}/s{s}" for a, e, s in map(_run_key, kept)})
    return sorted(kept + new, key=_run_key), names


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("study", type=Path)
    p.add_argument("--fresh", action="store_true",
                   help="drop the rows of an existing by_region.csv instead of keeping those "
                        "of runs that have no checkpoint now")
    args = p.parse_args(argv)
    runs = checkpointed_runs(args.study)
    if not runs:
        print(f"{args.study}: no finished runs with checkpoints", file=sys.stderr)
        return 2
    rows = [row for r in runs for row in run_rows(r)]
    old_csv = args.study / "by_region.csv"
    if old_csv.is_file() and not args.fresh:
        rows, kept = merge_rows(read_rows(old_csv), rows)
        if kept:
            print(f"[by_region] kept the rows of {len(kept)} run(s) with no checkpoint now, "
                  f"from {old_csv}: {', '.join(kept)}", file=sys.stderr)
    with (args.study / "by_region.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=CSV_COLS)
        w.writeheader()
        w.writerows(rows)
    lines = report_lines(rows)
    (args.study / "by_region.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines[:lines.index("Per run:") - 1]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
