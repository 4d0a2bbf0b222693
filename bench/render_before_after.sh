#!/usr/bin/env bash
# Per-study render time before and after, in one run: builds the command-line tool of an
# earlier commit in a temporary worktree, then runs every bundled study with both tools,
# alternating, ROUNDS times each, and prints the median render stage (`run --timings`) and
# whole run of each, and their ratios. Each tool runs its own tree's bundled studies.
#
#   bash bench/render_before_after.sh REF [ROUNDS]      e.g. REF = 8de5ebf, ROUNDS = 5
#
# The earlier build is kept in $TMPDIR/osteoscale-before-REF for the next run.
set -euo pipefail
cd "$(dirname "$0")/.."
ref="${1:?usage: bench/render_before_after.sh REF [ROUNDS]}"
rounds="${2:-5}"
after_bin="$PWD/build/app/osteoscale"
[[ -x "$after_bin" ]] || { echo "build this tree first (bash scripts/build.sh)" >&2; exit 1; }
before_tree="${TMPDIR:-/tmp}/osteoscale-before-$ref"
if [[ ! -x "$before_tree/build/app/osteoscale" ]]; then
  rm -rf "$before_tree"
  git worktree add --detach "$before_tree" "$ref" >/dev/null
  # The report's 3D viewer is bundled from third_party/three's pinned packages.
  if [[ -f "$before_tree/third_party/three/package-lock.json" ]]; then
    (cd "$before_tree/third_party/three" && npm ci --no-audit --no-fund --silent)
  fi
  cmake -S "$before_tree" -B "$before_tree/build" -DCMAKE_BUILD_TYPE=Release -DOSTEOSCALE_BUILD_TESTS=OFF \
    -DOSTEOSCALE_BUILD_BENCH=OFF -DOSTEOSCALE_BUILD_PYTHON=OFF -DOSTEOSCALE_INSTALL=OFF >/dev/null
  cmake --build "$before_tree/build" -j"$(nproc)" --target osteoscale >/dev/null
fi
scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT

# "render 1.234 total 2.345" from one run of study $2 in tree $1 with tool $3.
timed_run() {
  (cd "$1" && "$3" run "specimens/studies/$2" --output "$scratch/out" --timings 2>/dev/null) |
    awk '$1 == "render" { r = $2 } $1 == "total" { t = $2 } END { print r, t }'
}
median() { sort -g | awk '{ v[NR] = $1 } END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }

printf '%-36s %12s %12s %7s   %12s %12s %7s\n' study "render before" "render after" ratio "total before" "total after" ratio
for study_file in specimens/studies/*.toml; do
  study="$(basename "$study_file")"
  [[ -f "$before_tree/specimens/studies/$study" ]] || continue
  : >"$scratch/before" && : >"$scratch/after"
  for _ in $(seq "$rounds"); do
    timed_run "$before_tree" "$study" "$before_tree/build/app/osteoscale" >>"$scratch/before"
    timed_run "$PWD" "$study" "$after_bin" >>"$scratch/after"
  done
  rb=$(cut -d' ' -f1 "$scratch/before" | median) ra=$(cut -d' ' -f1 "$scratch/after" | median)
  tb=$(cut -d' ' -f2 "$scratch/before" | median) ta=$(cut -d' ' -f2 "$scratch/after" | median)
  awk -v s="$study" -v rb="$rb" -v ra="$ra" -v tb="$tb" -v ta="$ta" \
    'BEGIN { printf "%-36s %10.3f s %10.3f s %6.2fx   %10.3f s %10.3f s %6.2fx\n", s, rb, ra, rb / ra, tb, ta, tb / ta }'
done
echo "medians of $rounds runs each, alternating; before = $ref ($(git log -1 --format=%cd --date=short "$ref")), after = $(git describe --always --dirty)"
