#!/usr/bin/env bash
# Re-creates the known-truth subject of study c from the gait2392 right leg: every bone
# mapped by the similarity transform in truth.json, and Gaussian noise of sigma = 1 mm
# per axis (seed 1995) added to the landmarks. Run from the project root after a build.
set -euo pipefail
tool=${OSTEOSCALE:-build/app/osteoscale}
here=specimens/known-truth
for bone in tibia_r femur_r; do
  "$tool" mesh transform specimens/gait2392-right/$bone.vtp --units m --fit $here/truth.json \
    --output-units mm -o $here/$bone.stl
  "$tool" landmarks transform specimens/gait2392-right/$bone.landmarks.csv --fit $here/truth.json \
    --output-units mm --noise 1.0 --seed 1995 -o $here/$bone.landmarks.csv
done
