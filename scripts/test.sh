#!/usr/bin/env bash
# README command 2: install dependencies, build, and run every test under ctest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
ctest --test-dir build --output-on-failure --parallel "$(nproc)"
