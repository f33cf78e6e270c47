"""Where a GridChaos study's behaviour shifts point: towards the goal chamber's gate or not.

    .venv/bin/python studies/shift_direction.py studies/reading/gridchaos_short

For every run below the study that still has its checkpoints (the sweep keeps them locally;
they are not committed), loads the newest checkpoint (``ovde.analysis.inspect.load_run``),
evaluates the run's own explorer at every state of its replay buffer (every state its
training visited) and compares the behaviour mean's move with the target policy's:

    move(a) = max_move * (a1 + 1) / 2 * (cos(pi a0), sin(pi a0))   (GridChaos, docs/envs.md)
    d = move(tanh(mu_E)) - move(tanh(mu_T)),  towards = d . (gate - x) / |gate - x|,

with the gate the centre of the goal chamber's floor opening, (gate_x, chamber_floor_y). Per
run and half of the map (x < 0, where the agent starts, and x >= 0): the share of the
states, the mean shift in policy stds (``ovde.ovd_math.shift_in_std``), the share of states
whose shift moves the agent towards the gate (towards > 0; 0.5 would be no preference) and
the mean of ``towards`` in map units, and the mean change of the move's length
``|move(tanh(mu_E))| - |move(tanh(mu_T))|`` (map units; a shift can point away from the gate
by shortening a move that points to it). Algorithms without a mean shift (dsac) are skipped.
Writes STUDY/shift_direction.md and .csv. A pure function of the checkpoints.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

import torch

from ovde.analysis.inspect import checkpointed_runs, load_run
from ovde.ovd_math import shift_in_std
from ovde.registry import get_algorithm

COLS = ("share", "shift_std", "share_towards_gate", "towards_gate", "d_distance")


def _move(action: torch.Tensor, max_move: float) -> torch.Tensor:
    """[B, 2] GridChaos's noiseless move (map units) for actions [B, 2] in [-1, 1]^2."""
    dist = max_move * (action[:, 1] + 1.0) / 2.0
    angle = math.pi * action[:, 0]
    return torch.stack([dist * torch.cos(angle), dist * torch.sin(angle)], dim=-1)


def run_rows(run_dir: Path) -> list[dict[str, object]]:
    run = load_run(run_dir)
    explorer = get_algorithm(run.config.algo).explorer
    if explorer not in ("ovd", "oac"):
        return []
    env = run.env.unwrapped
    gate = torch.tensor([float(env.gate_x), float(env.chamber_floor_y)], dtype=torch.float64)
    replay = run.state["replay"]
    n = int(replay["size"])
    obs_all = replay["obs"][:n].to(torch.float32)
    ex_fn = run.explorer()
    parts: dict[str, list[torch.Tensor]] = {"x": [], "shift_std": [], "towards": [],
                                            "d_distance": []}
    for i in range(0, n, 4096):
        obs = obs_all[i:i + 4096]
        with torch.no_grad():
            mean, std = run.actor(obs)
        out = ex_fn.behaviour_mean(obs, mean, std, run.critic)
        move_e = _move(torch.tanh(out.mean), env.max_move).to(torch.float64)
        move_t = _move(torch.tanh(mean), env.max_move).to(torch.float64)
        d = move_e - move_t
        pos = obs[:, :2].to(torch.float64)
        to_gate = gate - pos
        unit = to_gate / to_gate.norm(dim=-1, keepdim=True).clamp_min(1e-12)
        parts["x"].append(pos[:, 0])
        parts["shift_std"].append(shift_in_std(out.mean - mean, std).to(torch.float64))
        parts["towards"].append((d * unit).sum(dim=-1))
        parts["d_distance"].append(move_e.norm(dim=-1) - move_t.norm(dim=-1))
    cat = {k: torch.cat(v).numpy() for k, v in parts.items()}
    rows = []
    for half, mask in (("x < 0", cat["x"] < 0), ("x >= 0", cat["x"] >= 0)):
        row: dict[str, object] = {"run": run_dir.name, "algo": run.config.algo,
                                  "seed": run.config.seed, "env_steps": run.env_steps,
                                  "half": half, "states": int(mask.sum()),
                                  "share": float(mask.mean())}
        if mask.any():
            row["shift_std"] = float(cat["shift_std"][mask].mean())
            row["share_towards_gate"] = float((cat["towards"][mask] > 0).mean())
            row["towards_gate"] = float(cat["towards"][mask].mean())
            row["d_distance"] = float(cat["d_distance"][mask].mean())
        else:
            row.update({k: math.nan for k in COLS[1:]})
        rows.append(row)
    return rows


def fmt(v: object) -> str:
    if isinstance(v, float):
        return "-" if math.isnan(v) else f"{v:.3g}"
    return str(v)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("study", type=Path)
    args = p.parse_args(argv)
    runs = checkpointed_runs(args.study)
    rows = [r for run in runs for r in run_rows(run)]
    if not rows:
        print(f"{args.study}: no finished OVD/OAC runs with checkpoints", file=sys.stderr)
        return 1
    cols = ["run", "algo", "seed", "env_steps", "half", "states", *COLS]
    with (args.study / "shift_direction.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        w.writerows(rows)
    lines = ["Per run and half of the map, at the run's last checkpoint over its replay states: "
             "the shift in policy stds, the share of states whose behaviour move is shifted "
             "towards the goal chamber's gate (0.5: no preference) and the mean component of "
             "the shift's move towards the gate and the mean change of the move's length (map "
             "units). Made by "
             "`studies/shift_direction.py` from the runs' checkpoints.", "",
             "| run | half | " + " | ".join(COLS) + " |", "|---|---|" + "---|" * len(COLS)]
    for r in rows:
        lines.append(f"| {r['run']} | {r['half']} | "
                     + " | ".join(fmt(r[k]) for k in COLS) + " |")
    (args.study / "shift_direction.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {args.study / 'shift_direction.md'} ({len(runs)} runs)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
