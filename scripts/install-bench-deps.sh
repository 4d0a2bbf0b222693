#!/usr/bin/env bash
# The benchmarks' own peers beyond the build's dependencies: Open3D's ICP for
# BM_Open3dIcpCtResolution (bench/command_bench.cpp), from Debian's python3-open3d.
# Idempotent; not needed to build or test.
set -euo pipefail
if /usr/bin/python3 -c "import open3d" 2>/dev/null; then
  echo "install-bench-deps: python3-open3d already installed"
  exit 0
fi
sudo_cmd=()
[ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
"${sudo_cmd[@]}" apt-get update -qq
DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends python3-open3d
