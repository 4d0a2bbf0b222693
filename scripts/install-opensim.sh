#!/usr/bin/env bash
# Installs OpenSim 4.6 (the official `opensim` wheel from PyPI) into the project's own
# virtual environment, .venv-opensim/, made from Debian's python3. OpenSim is the test
# oracle and the optional model checker (scripts/opensim_check.py), never a dependency of
# the library, the command line or the Python module: the wheel brings its own numpy 2,
# so it lives apart from Debian's numpy 1.24, against which the osteoscale module is built,
# and the checks run in their own process (docs/opensim.md, "Checked by OpenSim itself").
# Idempotent: nothing is downloaded when the environment already imports OpenSim and is
# newer than tests/opensim/requirements.txt.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
venv="$root/.venv-opensim"
requirements="$root/tests/opensim/requirements.txt"  # the pinned versions
stamp="$venv/.installed"
python=/usr/bin/python3

if [ -f "$stamp" ] && [ "$stamp" -nt "$requirements" ] && "$venv/bin/python" -c "import opensim" 2> /dev/null; then
  echo "install-opensim: OpenSim already installed in .venv-opensim"
  exit 0
fi
if ! "$python" -c "import venv, ensurepip" 2> /dev/null; then
  echo "install-opensim: $python cannot make a virtual environment (Debian's python3-venv is missing)" >&2
  exit 1
fi
echo "install-opensim: installing $(grep -v '^#' "$requirements" | tr '\n' ' ')into .venv-opensim"
rm -rf "$venv"
"$python" -m venv "$venv"
if ! "$venv/bin/pip" install --quiet --disable-pip-version-check -r "$requirements"; then
  rm -rf "$venv"
  echo "install-opensim: pip could not install $requirements from PyPI (see above); nothing is left in .venv-opensim" >&2
  exit 1
fi
if ! "$venv/bin/python" -c "import opensim; opensim.Model()" > /dev/null; then
  echo "install-opensim: OpenSim installed but does not import (see above)" >&2
  exit 1
fi
touch "$stamp"
echo "install-opensim: $("$venv/bin/python" -c 'import opensim; print(opensim.GetVersionAndDate())')"
