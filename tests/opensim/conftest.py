"""The OpenSim checks' fixtures: OpenSim 4.6 in .venv-opensim (scripts/install-opensim.sh)
is the oracle; osteoscale is run as a user runs it, through its command line.

ctest passes, through the environment:
  OSTEOSCALE_EXE        the osteoscale executable
  OSTEOSCALE_SPECIMENS  specimens/
  OSTEOSCALE_STUDY_OUTPUTS  the folder the bundled studies were run into (the browser
                        tests' fixture), one sub-folder per study
None of them may be missing: a check that cannot run fails rather than skips.
"""

import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))


def _required(name: str) -> str:
    value = os.environ.get(name)
    if not value:
        raise RuntimeError(f"{name} is not set: run the OpenSim checks through ctest (tests/CMakeLists.txt)")
    return value


@pytest.fixture(scope="session")
def exe() -> str:
    return _required("OSTEOSCALE_EXE")


@pytest.fixture(scope="session")
def specimens() -> Path:
    return Path(_required("OSTEOSCALE_SPECIMENS"))


@pytest.fixture(scope="session")
def study_outputs() -> Path:
    return Path(_required("OSTEOSCALE_STUDY_OUTPUTS"))
