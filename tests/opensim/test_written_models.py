"""Every model osteoscale writes, opened by OpenSim 4.6 (docs/opensim.md, "Checked by OpenSim
itself"): it loads and initialises, every mesh it names is found, it prints back and loads
again as the same document version, and every muscle's length and moment arms agree with
`osteoscale model lengths` in the default pose and seven poses across the coordinates'
ranges. A length that jumps over a coordinate's range must jump in the generic model too.
"""

import subprocess
from pathlib import Path

import pytest

import opensim_check as check

# The bundled studies whose atlas is an OpenSim model, so that each writes model/scaled.osim
# (d and f map the Visible Human's right tibia, a CSV atlas, and write none).
MODEL_STUDIES = ["a-gait2392-right-to-vhf-left", "b-gait2392-right-to-vhf-right"]

# subject01's factors (docs/opensim.md, "Reproducing the Scale Tool").
SUBJECT01 = {"pelvis": 1.02457703783319, "torso": 1.07971989182957}
for side in ("_r", "_l"):
    SUBJECT01.update({"femur" + side: 1.14724, "tibia" + side: 0.988523, "talus" + side: 1.11397807405311,
                      "calcn" + side: 1.02708476828216, "toes" + side: 1.02708476828216})


def gait2392(specimens: Path) -> Path:
    return specimens / "gait2392-right" / "gait2392_millard2012muscle.osim"


def scale_arguments(factors):
    arguments = []
    for body, f in factors.items():
        value = ",".join(repr(v) for v in f) if isinstance(f, tuple) else repr(f)
        arguments += ["--scale-factors", f"{body}={value}"]
    return arguments


@pytest.fixture(scope="session")
def generic_jumps(specimens):
    """The (muscle, coordinate) pairs whose length jumps in the generic gait2392."""
    loaded = check.load(gait2392(specimens))
    return {(j["muscle"], j["coordinate"]) for j in check.sweep_jumps(loaded, 60)}


@pytest.fixture(scope="session")
def scaled_outputs(exe, specimens, tmp_path_factory):
    """`scale` outputs: the subject01 reproduction, and a fit's model, each in a folder of
    its own as a user writes them."""
    out = tmp_path_factory.mktemp("scale-outputs")
    models = {}
    models["subject01 reproduction"] = out / "subject01" / "subject01-again.osim"
    models["subject01 reproduction"].parent.mkdir()
    subprocess.run([exe, "scale", str(gait2392(specimens)), "--subject-mass", "72.6", *scale_arguments(SUBJECT01),
                    "--osim", str(models["subject01 reproduction"])], check=True, stdout=subprocess.DEVNULL)
    return models


def assert_opensim_accepts(path: Path, exe: str, generic_jumps) -> dict:
    report = check.check_model(path, exe, pose_count=7, sweep_steps=60)
    print(check.format_report(report))
    assert report.get("loads"), report["problems"]
    assert report["missing_geometry"] == []
    assert report["printed"]["reloaded"]
    assert report["document_version"] == 40000, "a 4.x model is written as 4.x"
    new_jumps = [j for j in report["jumps"] if (j["muscle"], j["coordinate"]) not in generic_jumps]
    assert new_jumps == [], "lengths that jump in the scaled model but not in the generic one"
    assert report["agreement"]["compared"] > 8 * report["muscles"]
    assert report["problems"] == []
    return report


def test_every_bundled_study_with_a_model_wrote_one(study_outputs):
    written = sorted(p.parent.parent.name for p in study_outputs.glob("*/model/scaled.osim"))
    assert written == MODEL_STUDIES


@pytest.mark.parametrize("study", MODEL_STUDIES)
def test_opensim_accepts_the_model_a_study_writes(study, study_outputs, exe, generic_jumps):
    assert_opensim_accepts(study_outputs / study / "model" / "scaled.osim", exe, generic_jumps)


def test_opensim_accepts_the_subject01_reproduction(scaled_outputs, exe, generic_jumps):
    assert_opensim_accepts(scaled_outputs["subject01 reproduction"], exe, generic_jumps)


def test_opensim_accepts_the_generic_model_and_agrees_on_it(specimens, exe, generic_jumps):
    # The generic model's own meshes are bundled beside it (specimens/gait2392-right/Geometry).
    assert_opensim_accepts(gait2392(specimens), exe, generic_jumps)
