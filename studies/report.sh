#!/usr/bin/env bash
# Tables, figures and diagnostics of a study from its finished runs (summary.json present):
#   bash studies/report.sh studies/gridchaos_S
# A study may also be a folder of sweeps (studies/reading/gridchaos_short/*/runs/*): their
# finished runs are reported together.
# Copies the finished runs' files to a temporary folder (a study still running also has
# unfinished run directories), then runs ovde table, ovde plot (curves; on GridChaos also
# visits and the first-success curves, frg) and studies/summarize.py.
set -euo pipefail
study="${1:?usage: studies/report.sh STUDY_DIR}"
py="${PYTHON:-.venv/bin/python}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
mkdir -p "$tmp/study/runs"
for s in "$study"/runs/*/summary.json "$study"/*/runs/*/summary.json; do
  [ -f "$s" ] || continue
  d="$(dirname "$s")"; n="$(basename "$d")"
  mkdir -p "$tmp/study/runs/$n"
  cp "$d/config.yaml" "$d/metrics.csv" "$d/summary.json" "$tmp/study/runs/$n/"
  [ -f "$d/state_visits.npy" ] && cp "$d/state_visits.npy" "$tmp/study/runs/$n/"
done
ls "$tmp/study/runs" > "$study/finished_runs.txt"  # the runs these tables are of
rm -rf "$study/tables"
"$py" -m ovde.cli table "$tmp/study" --out "$study/tables"
"$py" -m ovde.cli plot "$tmp/study" --kind curves --smooth 10 --out "$study/figures"
if compgen -G "$tmp/study/runs/*/state_visits.npy" > /dev/null; then  # GridChaos studies
  "$py" -m ovde.cli plot "$tmp/study" --kind visits --out "$study/figures"
fi
if [ -f "$study/tables/survival.md" ]; then  # an env reports the goal: first-success curves
  "$py" -m ovde.cli plot "$tmp/study" --kind frg --out "$study/figures"
fi
"$py" studies/summarize.py "$tmp/study" && cp "$tmp/study/diagnostics.md" "$tmp/study/diagnostics.csv" "$study/"
