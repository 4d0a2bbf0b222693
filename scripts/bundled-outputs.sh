#!/usr/bin/env bash
# Runs the built tool on every bundled study, the paper's Application 1 and a small
# simulated cohort, into one folder, so that two builds' outputs can be compared file by
# file with scripts/compare-outputs.py (CONTRIBUTING.md, "A change that must not change
# outputs").
#   bash scripts/bundled-outputs.sh OUT [TOOL]
set -euo pipefail
out=${1:?usage: bundled-outputs.sh OUT [TOOL]}
cd "$(dirname "$0")/.."
tool=${2:-build/app/osteoscale}
mkdir -p "$out"
for study in specimens/studies/*.toml; do
  name=$(basename "$study" .toml)
  "$tool" run "$study" --output "$out/${name%%-*}" > "$out/${name%%-*}.stdout"
done
"$tool" simulate attitude --trials 20 --seed 1995 --csv "$out/attitude.csv" --plot "$out/attitude.png" > /dev/null
"$tool" simulate cohort --subjects 4 --seed 7 --output "$out/cohort-input" > /dev/null
"$tool" batch "$out/cohort-input/template.toml" "$out/cohort-input/manifest.csv" --output "$out/cohort" --jobs 2 > /dev/null
# The single commands, each on a bundled pair: the fit (landmarks, refined, every model),
# leave-one-out, the scaled atlas and model, and the landmark rules.
S=specimens/vhf-right L=specimens/vhf-left G=specimens/gait2392-right
mkdir -p "$out/commands"
"$tool" fit $S/tibia_r.landmarks.csv $L/tibia_l.landmarks.csv --reflection allow --json "$out/commands/fit.json" > "$out/commands/fit.txt"
"$tool" fit $S/tibia_r.landmarks.csv $L/tibia_l.landmarks.csv --reflection allow --model auto \
  --source-mesh $S/VHF_Right_Bone_Tibia_smooth.stl --target-mesh $L/VHF_Left_Bone_Tibia_smooth.stl --refine surface \
  --json "$out/commands/refined.json" > "$out/commands/refined.txt"
"$tool" crossval $S/tibia_r.landmarks.csv $L/tibia_l.landmarks.csv --reflection allow --csv "$out/commands/loo.csv" \
  --json "$out/commands/loo.json" --markdown "$out/commands/loo.md" > "$out/commands/loo.txt"
"$tool" fit $G/tibia_r.landmarks.csv $L/tibia_l.landmarks.csv --reflection allow --json "$out/commands/gait.json" > /dev/null
"$tool" scale $G/gait2392_millard2012muscle.osim --fit tibia_r="$out/commands/gait.json" --csv "$out/commands/scaled.csv" \
  --json "$out/commands/scaled.json" --osim "$out/commands/scaled.osim" > "$out/commands/scaled.txt" 2>&1
"$tool" landmarks derive $L/tibia_l.derive.toml -o "$out/commands/derived.csv" > "$out/commands/derived.txt"
