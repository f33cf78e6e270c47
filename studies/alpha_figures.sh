#!/usr/bin/env bash
# Study 4a's figures with study 3's OVDE_G (Table 4's explore step 0.05) beside its own runs
# (0.005, 0.0005), from the finished runs' files:
#   bash studies/alpha_figures.sh
# Writes studies/noisy_idp_alpha/figures/{sensitivity,curves_by_alpha}.png (Fig. 4c-style:
# last-8% return against ovd.explore_step; the three curves in one panel) and
# studies/noisy_idp_alpha/alpha_table.md (ovde table's results over the three values).
set -euo pipefail
py="${PYTHON:-.venv/bin/python}"
out=studies/noisy_idp_alpha
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
for s in studies/noisy_idp/runs/ovde_g__*/summary.json "$out"/runs/ovde_g__*/summary.json; do
  d="$(dirname "$s")"; n="$(basename "$d")"
  mkdir -p "$tmp/alpha/$n"
  cp "$d/config.yaml" "$d/metrics.csv" "$d/summary.json" "$tmp/alpha/$n/"
done
"$py" -m ovde.cli plot "$tmp/alpha" --kind sensitivity --key ovd.explore_step --out "$tmp/fig"
"$py" -m ovde.cli plot "$tmp/alpha" --kind curves --key ovd.explore_step --smooth 10 \
  --out "$tmp/curves"
cp "$tmp/fig/sensitivity.png" "$out/figures/sensitivity.png"
cp "$tmp/curves/curves.png" "$out/figures/curves_by_alpha.png"
"$py" -m ovde.cli table "$tmp/alpha" --out "$tmp/tables" > /dev/null
cp "$tmp/tables/results.md" "$out/alpha_table.md"
