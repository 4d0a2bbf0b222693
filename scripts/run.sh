#!/usr/bin/env bash
# README command 1: install dependencies, build, and run the main job on the bundled
# specimens. For now the main job is a similarity fit of the gait2392 generic tibia
# onto OpenSim's scaled subject01 tibia, whose true scale (0.988523) is known; its
# result is printed and written to out/tibia_r_fit.json.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
mkdir -p out
./build/app/osteoscale fit \
  specimens/gait2392-right/tibia_r_attachments.csv \
  specimens/gait2392-subject01/tibia_r_attachments.csv \
  --reflection allow --json out/tibia_r_fit.json
