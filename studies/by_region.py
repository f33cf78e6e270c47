"""What a study's critics learned of the noise, by noise region: sigma_aleatoric and the rest.

    .venv/bin/python studies/by_region.py studies/noisy_idp

For every finished run below the study that still has its checkpoints (the sweep keeps them
locally; they are not committed), loads the newest checkpoint (``ovde.analysis.inspect``),
takes the states of its replay buffer (the states its training visited), splits them by the
env's noise region (noisy MuJoCo: ``env.unwrapped.noise.region_of``, region 0 the noisy one,
docs/envs.md; GridChaos: the quadrant), and evaluates the critics at each state and the
policy's mean action tanh(mu_T(s)), the point where the explorers evaluate them: means of
sigma_aleatoric, sigma_epistemic, Phi and m (``action_values``, Eqs. 11-13, 15), and the
region's share of the states. Writes STUDY/by_region.md and STUDY/by_region.csv; the
per-algorithm lines are means over its runs (per algorithm and grid setting where the sweep
had a grid, as in ``studies/summarize.py``; one env per study). A pure function of the checkpoints.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

import numpy as np
import torch

from ovde.analysis.inspect import action_values, load_run, policy_mean_action
from ovde.analysis.report import fmt_cell, group_means, markdown_table, setting_of

COLS = ("share", "sigma_aleatoric", "sigma_epistemic", "phi", "m")


def regions_of(run, obs: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:  # type: ignore[no-untyped-def]
    """Region index per state and the regions' names (with the env's noise variance)."""
    env = run.env.unwrapped
    noise = getattr(env, "noise", None)
    if noise is not None and hasattr(noise, "region_of"):
        idx = obs[:, noise.region_index] >= noise.region_threshold
        var = list(noise.noise_var)
        return idx.astype(int), {0: f"region 0 (var {var[0]:g})", 1: f"region 1 (var {var[1]:g})"}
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
    vals: dict[str, list[torch.Tensor]] = {k: [] for k in COLS[1:]}
    for i in range(0, n, 4096):
        o = obs_t[i:i + 4096]
        a = policy_mean_action(run.actor, o)
        out = action_values(run.critic, o, a, run.config.ovd, run.config.oac, run.z_noise())
        for k in vals:
            vals[k].append(out[k])
    cat = {k: torch.cat(v).numpy() for k, v in vals.items()}
    rows = []
    for r, name in names.items():
        mask = reg == r
        row: dict[str, object] = {"algo": setting_of(run_dir, run.config.algo),
                                  "seed": run.config.seed,
                                  "env_steps": run.env_steps, "region": name,
                                  "states": int(mask.sum()), "share": float(mask.mean())}
        for k in COLS[1:]:
            row[k] = float(cat[k][mask].mean()) if mask.any() else math.nan
        rows.append(row)
    return rows


def report_lines(rows: list[dict[str, object]]) -> list[str]:
    """by_region.md's lines: the per-algorithm-and-region means, then every run's rows."""
    cols = ["algo", "seed", "env_steps", "region", "states", *COLS]
    groups = group_means(rows, lambda r: (str(r["algo"]), str(r["region"])), COLS)
    lines = ["Per algorithm and noise region: means over its runs of the critics' values at "
             "the replay buffer's states and the policy's mean action, at each run's last "
             "checkpoint (share: the region's fraction of those states). Made by "
             "`studies/by_region.py` from the runs' checkpoints.", "",
             *markdown_table(["algorithm", "region", "runs", *COLS],
                             [[algo, region, str(n), *cells]
                              for (algo, region), n, cells in groups], right_from=2)]
    lines += ["", "Per run:", "",
              *markdown_table(cols, [[fmt_cell(r[k]) for k in cols] for r in rows])]
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("study", type=Path)
    args = p.parse_args(argv)
    runs = sorted(s.parent for s in args.study.rglob("summary.json")
                  if (s.parent / "checkpoints" / "latest.json").exists())
    if not runs:
        print(f"{args.study}: no finished runs with checkpoints", file=sys.stderr)
        return 2
    rows = [row for r in runs for row in run_rows(r)]
    cols = ["algo", "seed", "env_steps", "region", "states", *COLS]
    with (args.study / "by_region.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        w.writerows(rows)
    lines = report_lines(rows)
    (args.study / "by_region.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines[:4 + len({(r["algo"], r["region"]) for r in rows})]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
