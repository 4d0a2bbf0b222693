#!/usr/bin/env bash
# Builds the libFuzzer targets in the clang sanitizer build (build-sanitize/, ASan and
# UBSan; scripts/sanitize.sh configures it) and runs each for a bounded time on its
# committed seed corpus, two at a time, one a core. A crash, a hang (-timeout) or a
# sanitizer report fails.
# Usage: scripts/fuzz.sh [build|run] [SECONDS_PER_TARGET] (default: both, 60 s).
set -euo pipefail
cd "$(dirname "$0")/.."
phase=all
case "${1:-}" in build|run) phase=$1; shift ;; esac
seconds=${1:-60}
jobs=$(nproc)

if [ "$phase" != run ]; then
  [ -f build-sanitize/CMakeCache.txt ] || bash scripts/sanitize.sh build
  cmake --build build-sanitize --target fuzz_targets --parallel "$jobs"
fi
[ "$phase" = build ] && exit 0

bin=build-sanitize/fuzz
read -r -a targets <<< "$(tr ';' ' ' < "$bin/targets.txt")"
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
export LSAN_OPTIONS=suppressions=$PWD/scripts/lsan.supp:print_suppressions=0
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT

# One target's run: new inputs go to a scratch copy of the corpus, so the committed seeds
# stay as they are; its log is kept for the report below.
fuzz_one() {
  local target=$1 work="$scratch/$1"
  mkdir -p "$work"
  cp fuzz/corpus/"$target"/* "$work"/
  "$bin/fuzz_$target" "$work" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=65536 \
    -print_final_stats=1 -artifact_prefix="$PWD/$bin/crash-$target-" > "$scratch/$target.log" 2>&1
}

failed=()
for ((i = 0; i < ${#targets[@]}; i += jobs)); do
  batch=("${targets[@]:i:jobs}")
  pids=()
  for target in "${batch[@]}"; do
    echo "fuzz_$target: ${seconds} s"
    fuzz_one "$target" & pids+=($!)
  done
  for k in "${!batch[@]}"; do
    target=${batch[$k]}
    if wait "${pids[$k]}"; then
      grep -E "^(Done|stat::number_of_executed_units)" "$scratch/$target.log" | sed "s/^/fuzz_$target: /" || true
    else
      echo "fuzz_$target FAILED; the input is in $bin/crash-$target-*:"
      tail -40 "$scratch/$target.log"
      failed+=("$target")
    fi
  done
done
if [ ${#failed[@]} -ne 0 ]; then
  echo "fuzzing: ${#failed[@]} target(s) failed: ${failed[*]}"
  exit 1
fi
echo "fuzzing: all ${#targets[@]} targets clean"
