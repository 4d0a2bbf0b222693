"""Wrapped paths against OpenSim 4.6, wrap type by wrap type (tests/opensim/wrap_models.py;
docs/opensim.md, "Checked by OpenSim itself"): a muscle over a cylinder, a sphere, an
ellipsoid and a torus at a knee, placed straight and turned, in the knee's plane and
across it, with and without a quadrant, in the default pose and eight poses over the
knee's range. Each length and moment arm must agree with OpenSim's to the bound the
checker holds for that type.

One case is OpenSim's own discontinuity, held as such: over an ellipsoid with a quadrant,
OpenSim's length jumps by 2.6 cm between two knee angles 2 degrees apart, where
osteoscale's shortest path is continuous.
"""

import math
from pathlib import Path

import pytest

import opensim_check as check
import wrap_models

# The ellipsoid with a quadrant: OpenSim's path there is not the shortest (see above).
OPENSIM_DISCONTINUOUS = "ellipsoid-quadrant"


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    return wrap_models.write_models(tmp_path_factory.mktemp("wrap-models"))


def all_models(models):
    return [p for paths in models.values() for p in paths]


@pytest.mark.parametrize("kind", sorted(wrap_models.OBJECTS))
def test_each_wrap_type_agrees_with_opensim(kind, models, exe):
    kind_name = wrap_models.OBJECTS[kind][0]
    wrapped_poses = 0
    for path in models[kind_name]:
        if path.stem == OPENSIM_DISCONTINUOUS:
            continue
        report = check.check_model(path, exe, pose_count=8, sweep_steps=60)
        print(check.format_report(report))
        assert report["problems"] == [], path.stem
        worst = report["agreement"]["worst"]
        wrapped_poses += 1 if f"length {kind_name}" in worst else 0
    # Every placement wrapped in some pose: the comparison is of wrapped paths.
    expected = len(wrap_models.TORUS_PLACEMENTS if kind == "torus" else wrap_models.PLACEMENTS)
    assert wrapped_poses == expected - (1 if kind == "ellipsoid" else 0)


def sweep(path: Path, exe: str, values):
    loaded = check.load(path)
    theirs, ours = [], []
    for degrees in values:
        check.set_pose(loaded, {"knee_angle": degrees})
        theirs.append(loaded.model.getMuscles().get(0).getLength(loaded.state))
        ours.append(check.osteoscale_measure(exe, path, {"knee_angle": degrees}, [], path.parent)["crossing"]["length"])
    return theirs, ours


def test_opensims_ellipsoid_with_a_quadrant_jumps_where_the_shortest_path_does_not(models, exe):
    path = next(p for p in models["WrapEllipsoid"] if p.stem == OPENSIM_DISCONTINUOUS)
    values = list(range(-60, -39, 2))
    theirs, ours = sweep(path, exe, values)
    their_steps = [abs(b - a) for a, b in zip(theirs, theirs[1:])]
    our_steps = [abs(b - a) for a, b in zip(ours, ours[1:])]
    print("OpenSim's steps (mm):", [round(1000 * s, 2) for s in their_steps])
    print("osteoscale's steps (mm):", [round(1000 * s, 2) for s in our_steps])
    assert max(their_steps) > 0.02, "OpenSim's path jumps to the far side"
    assert max(our_steps) < 0.002, "osteoscale's stays continuous: 2 degrees move it by under 2 mm"
    # Away from the jump, the two agree as on every other ellipsoid.
    assert abs(theirs[0] - ours[0]) < 1e-9
    assert all(math.isfinite(v) for v in ours)


def test_the_checker_finds_a_path_that_switches_sides(models, exe):
    """Over a sphere held to its +x side, the path flips to the far side between two
    samples of the knee's sweep, in OpenSim and in osteoscale alike: a jump the checker
    must name, and only that one."""
    path = next(p for p in models["WrapSphere"] if p.stem == "sphere-quadrant")
    jumps = check.sweep_jumps(check.load(path), 60)
    assert [(j["muscle"], j["coordinate"]) for j in jumps] == [("crossing", "knee_angle")]
    low, high = jumps[0]["between"]
    assert -54 < low < high < -49 and jumps[0]["step"] > 0.02
    theirs, ours = sweep(path, exe, [low, high])
    assert abs(ours[1] - ours[0]) > 0.02 and max(abs(a - b) for a, b in zip(theirs, ours)) < 1e-9
    straight = next(p for p in models["WrapSphere"] if p.stem == "sphere-in-plane")
    assert check.sweep_jumps(check.load(straight), 60) == []
