#!/usr/bin/env bash
# README command 2: install dependencies, build, and run every test (C++, command line,
# Python, browser) under ctest.
# Usage: scripts/test.sh [build|run] (default: both; .ci/run times them apart).
set -euo pipefail
cd "$(dirname "$0")/.."
phase=${1:-all}
case "$phase" in build|run|all) ;; *) echo "usage: scripts/test.sh [build|run]" >&2; exit 2 ;; esac
if [ "$phase" != run ]; then bash scripts/build.sh; fi
if [ "$phase" != build ]; then ctest --test-dir build --output-on-failure --parallel "$(nproc)"; fi
