#!/usr/bin/env bash
# Builds the project and its tests with clang's AddressSanitizer and
# UndefinedBehaviorSanitizer in build-sanitize/ and runs the whole suite; any report fails.
# The same build serves the libFuzzer targets (scripts/fuzz.sh): the parsers' modules are
# also compiled with -fsanitize=fuzzer-no-link (lib/CMakeLists.txt), whose coverage
# callbacks the sanitizer runtime answers in the test binaries. -g1 keeps the line tables
# a report names (docs/performance.md, "CI").
# Usage: scripts/sanitize.sh [build|test] (default: both).
set -euo pipefail
cd "$(dirname "$0")/.."
phase=${1:-all}
case "$phase" in build|test|all) ;; *) echo "usage: scripts/sanitize.sh [build|test]" >&2; exit 2 ;; esac

if [ "$phase" != test ]; then
  bash scripts/install-deps.sh
  flags="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
  CC=clang CXX=clang++ cmake -S . -B build-sanitize -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DOSTEOSCALE_BUILD_BENCH=OFF -DOSTEOSCALE_BUILD_PYTHON=OFF -DOSTEOSCALE_BUILD_FUZZ=ON \
    -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_C_FLAGS="$flags" \
    -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -g1 -DNDEBUG" -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O2 -g1 -DNDEBUG" \
    -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" > /dev/null
  cmake --build build-sanitize --parallel "$(nproc)"
fi

if [ "$phase" != build ]; then
  # Leaks inside Mesa's llvmpipe and VTK's global singletons are not ours: suppressed by
  # library (scripts/lsan.supp), while our own code is checked.
  export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1
  export LSAN_OPTIONS=suppressions=$PWD/scripts/lsan.supp:print_suppressions=0
  export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
  # The consumer test builds an uninstrumented project against the instrumented libraries,
  # which cannot link; it runs in the ordinary build. The browser tests check the page's
  # JavaScript, which no sanitizer sees; the C++ behind their reports runs here through the
  # CLI's run tests. The OpenSim checks measure OpenSim's answers against the command
  # line's, which the CLI tests already run here under the sanitizers.
  ctest --test-dir build-sanitize --output-on-failure --parallel "$(nproc)" -E "install_and_consume|browser_|opensim_"
fi
