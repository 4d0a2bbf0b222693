#!/usr/bin/env bash
# Builds the libFuzzer targets (clang, with ASan and UBSan) and runs each for a bounded
# time on its committed seed corpus. A crash, a hang (-timeout) or a sanitizer report
# fails. Usage: scripts/fuzz.sh [SECONDS_PER_TARGET] (default 60).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-60}
bash scripts/install-deps.sh
CC=clang CXX=clang++ cmake -S fuzz -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo > /dev/null
cmake --build build-fuzz --parallel "$(nproc)"
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
for target in landmark_csv slicer_json slicer_fcsv meshlab_pp atlas_csv study_toml study_json fit_json osim; do
  work=$(mktemp -d)
  cp fuzz/corpus/$target/* "$work"/
  echo "fuzz_$target: ${seconds} s"
  # New inputs go to a scratch copy of the corpus, so the committed seeds stay as they are.
  log="$work.log"
  status=0
  ./build-fuzz/fuzz_$target "$work" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=65536 \
    -print_final_stats=1 -artifact_prefix="$PWD/build-fuzz/crash-$target-" > "$log" 2>&1 || status=$?
  grep -E "^(Done|stat::number_of_executed_units)" "$log" || true
  rm -rf "$work"
  if [ "$status" -ne 0 ]; then
    echo "fuzz_$target FAILED (exit $status); the input is in build-fuzz/crash-$target-*:"
    tail -40 "$log"
    exit 1
  fi
  rm -f "$log"
done
echo "fuzzing: all targets clean"
