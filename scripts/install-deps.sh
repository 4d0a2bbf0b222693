#!/usr/bin/env bash
# Installs every build and test dependency of osteoscale: Debian 12's packages through
# apt-get, then the pinned npm packages of the report's 3D viewer (third_party/three:
# three.js and esbuild) and of its browser test (tests/browser: playwright-core, which
# drives Debian's Chromium), each by `npm ci` from its package-lock.json; last, OpenSim 4.6
# from PyPI into .venv-opensim/, the tests' oracle (scripts/install-opensim.sh).
# Idempotent: packages already installed are skipped, apt is not touched at all when
# nothing is missing, and npm runs only when a lock file is newer than its install.
set -euo pipefail

packages=(
  build-essential cmake pkg-config git
  libeigen3-dev          # linear algebra (fit)
  libassimp-dev          # mesh I/O
  libvtk9-dev            # .vtp I/O and off-screen rendering
  libosmesa6-dev         # off-screen OpenGL for VTK
  libpng-dev             # PNG encoding of the images (render)
  libgtest-dev libgmock-dev googletest  # tests
  libbenchmark-dev       # bench/
  time                   # /usr/bin/time: a benchmarked command's own peak memory (bench/command_bench.cpp)
  libcli11-dev           # argument parsing (app)
  nlohmann-json3-dev     # JSON (landmarks, fits, reports)
  libfmt-dev             # formatting
  libtomlplusplus-dev    # study files and landmark rules
  libpugixml-dev         # MeshLab .pp landmark files and OpenSim models (XML)
  libnanoflann-dev       # KD-tree of the surface refinement (registration)
  libssl-dev             # SHA-256 of every run's inputs and outputs (run.json)
  pybind11-dev python3-dev python3-numpy python3-pytest  # the Python module (app/python) and its tests
  python3-venv           # OpenSim 4.6's own environment, the tests' oracle (scripts/install-opensim.sh)
  clang libclang-rt-14-dev  # libFuzzer targets (scripts/fuzz.sh)
  chromium               # the report's 3D view, tested headless (tests/browser)
  snakemake              # workflows/Snakefile, and its test against osteoscale batch
  slurm-wlm munge        # a one-node Slurm for the job-array test (tests/workflow/slurm_job_array.sh)
)
# Node.js and npm, from Debian unless the machine already has them (e.g. from NodeSource).
if ! command -v npm > /dev/null; then packages+=(nodejs npm); fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages already installed"
else
  echo "install-deps: installing ${missing[*]}"
  sudo_cmd=()
  if [ "$(id -u)" -ne 0 ]; then sudo_cmd=(sudo); fi
  export DEBIAN_FRONTEND=noninteractive
  "${sudo_cmd[@]}" apt-get update -qq
  "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

root="$(cd "$(dirname "$0")/.." && pwd)"
for dir in third_party/three tests/browser; do
  stamp="$root/$dir/node_modules/.package-lock.json"
  if [ -f "$stamp" ] && [ "$stamp" -nt "$root/$dir/package-lock.json" ]; then
    echo "install-deps: $dir: npm packages already installed"
    continue
  fi
  echo "install-deps: $dir: npm ci"
  (cd "$root/$dir" && npm ci --no-audit --no-fund --loglevel=error)
done

bash "$root/scripts/install-opensim.sh"
