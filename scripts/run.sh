#!/usr/bin/env bash
# README command 1: install dependencies, build, and run the bundled studies.
#   out/study-a  gait2392 right tibia atlas onto the VHF LEFT tibia (a mirror)
#   out/study-b  gait2392 right tibia and femur onto the VHF right leg
#   out/study-c  known truth: the gait2392 leg under a stated similarity, 1 mm noise
#   out/study-d  the VHF right tibia mirrored onto her own left tibia, surface-refined
#   out/study-e  known truth beyond the similarity: a scaled, sheared and bent tibia
# Each folder holds report.html (self-contained), report.md, summary.txt, fits/,
# crossval/, atlas/ (the scaled atlas), images/, exports/ (Slicer, ParaView) and, for
# an OpenSim atlas, model/scaled.osim. The summary images the
# README shows are copied to renders/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
tool=build/app/osteoscale
for study in a-gait2392-right-to-vhf-left b-gait2392-right-to-vhf-right c-known-truth d-vhf-right-to-vhf-left e-known-truth-bent f-vhf-right-to-vhf-left-meshes-only; do
  letter=${study%%-*}
  "$tool" run "specimens/studies/$study.toml" --output "out/study-$letter" --timings
  echo
done
mkdir -p renders
# The paper's Application 1 (Fig. 2): attitude accuracy against the number of markers.
"$tool" simulate attitude --trials 100 --seed 1995 --csv out/attitude.csv --plot renders/attitude_fig2.png
cp out/study-a/images/tibia_r_overlay.png renders/study-a_tibia_overlay.png
cp out/study-a/images/tibia_r_attachments.png renders/study-a_tibia_attachments.png
cp out/study-a/images/tibia_r_crossval.png renders/study-a_tibia_crossval.png
cp out/study-b/images/femur_r_overlay.png renders/study-b_femur_overlay.png
cp out/study-b/images/femur_r_crossval.png renders/study-b_femur_crossval.png
cp out/study-d/images/tibia_r_overlay.png renders/study-d_tibia_overlay.png
# The reports' 3D views, checked in headless Chromium as the browser test does; the first
# one, pointed at, is the README's screenshot of a report in a browser.
node tests/browser/view_reports.mjs --screenshot renders/report_viewer.png out/study-*/report.html
echo "reports: out/study-a/report.html, out/study-b/report.html, out/study-c/report.html, out/study-d/report.html, out/study-e/report.html, out/study-f/report.html; images: renders/"
