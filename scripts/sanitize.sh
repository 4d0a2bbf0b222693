#!/usr/bin/env bash
# Builds the project and its tests with AddressSanitizer and UndefinedBehaviorSanitizer
# (gcc) in build-sanitize/ and runs the whole suite; any report fails.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
flags="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
cmake -S . -B build-sanitize -DCMAKE_BUILD_TYPE=RelWithDebInfo -DOSTEOSCALE_BUILD_BENCH=OFF -DOSTEOSCALE_BUILD_PYTHON=OFF \
  -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_C_FLAGS="$flags" \
  -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" > /dev/null
cmake --build build-sanitize --parallel "$(nproc)"
# Leaks inside Mesa's llvmpipe and VTK's global singletons are not ours: suppressed by
# library (scripts/lsan.supp), while our own code is checked.
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1
export LSAN_OPTIONS=suppressions=$PWD/scripts/lsan.supp:print_suppressions=0
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
# The consumer test builds an uninstrumented project against the instrumented libraries,
# which cannot link; it runs in the ordinary build. The browser tests check the page's
# JavaScript, which no sanitizer sees; the C++ behind their reports runs here through the
# CLI's run tests.
ctest --test-dir build-sanitize --output-on-failure --parallel "$(nproc)" -E "install_and_consume|browser_"
