"""OpenSim's own Scale Tool, live: Model.scale(state, ScaleSet, preserveMassDistribution,
mass), with per-body factors, some unequal along the axes, against `osteoscale scale
--scale-factors ... --subject-mass ... --inertia scale-tool` on the same model, for
gait2392, Gait2354 and Hamner 2010 (docs/opensim.md, "Checked by OpenSim itself").

Compared, every one: each muscle's optimal fibre and tendon slack length, each body's mass,
mass centre and inertia, each joint's offset frames, each path point in the default pose,
each wrap object's size and place: 1e-12 relative, but for a muscle whose path wraps,
whose lengths are each code's own wrapped path (the bounds of WRAP_CASES). The three full
models have no wrapping muscle; each wrap type is scaled on tests/opensim/wrap_models.py.
"""

import math
import subprocess
from pathlib import Path

import opensim as osim
import pytest

import wrap_models
from test_written_models import SUBJECT01, scale_arguments

MASS = 72.6

GAIT2392_FACTORS = dict(SUBJECT01)
GAIT2392_FACTORS.update({"pelvis": (1.02, 1.05, 0.99), "femur_l": (1.12, 1.16, 1.13), "tibia_l": (0.97, 1.0, 1.02)})
# Hamner 2010 has arms: each of its bodies gets a factor, the arms' unequal.
HAMNER_FACTORS = {"pelvis": (1.04, 1.01, 1.07), "torso": 1.06, "humerus_r": (1.08, 1.11, 1.08),
                  "humerus_l": 1.09, "ulna_r": 1.03, "ulna_l": 1.03, "radius_r": 1.03, "radius_l": 1.03,
                  "hand_r": 0.97, "hand_l": 0.97}
for side in ("_r", "_l"):
    HAMNER_FACTORS.update({"femur" + side: (1.10, 1.13, 1.10), "tibia" + side: 1.05, "talus" + side: 0.98,
                           "calcn" + side: 0.98, "toes" + side: 0.98})

CASES = {
    "gait2392": ("gait2392-right/gait2392_millard2012muscle.osim", GAIT2392_FACTORS),
    "gait2354": ("opensim-models/gait2354_simbody.osim", GAIT2392_FACTORS),
    "hamner2010": ("opensim-models/FullBodyModel_Hamner2010_v2_0.osim", HAMNER_FACTORS),
}
# None of those three has a muscle that wraps: each wrap type, turned on a thigh scaled
# unequally along its axes, with its muscle wrapped in the default pose.
WRAP_FACTORS = {"thigh": (1.1, 1.2, 0.9), "shank": 1.05}
# The bound on a wrapping muscle's scaled fibre and tendon slack lengths, relative: its
# lengths before and after are OpenSim's wrapped paths, which osteoscale matches exactly
# over a sphere and to the measured bounds over the others (docs/opensim.md, "Bounds, as
# measured"); every wrap object's size and place must agree to 1e-12.
WRAP_CASES = {"cylinder-turned": 5e-8, "sphere-turned": 1e-12, "ellipsoid-turned": 5e-4,
              "torus-through-offset": 5e-8}


def vec(v) -> list:
    return [v.get(i) for i in range(3)]


def wrap_values(body: osim.Body) -> dict:
    values = {}
    wraps = body.getWrapObjectSet()
    for i in range(wraps.getSize()):
        w = wraps.get(i)
        kind = w.getConcreteClassName()
        key = f"wrap {w.getName()}"
        values[key + " translation"] = vec(w.get_translation())
        values[key + " rotation"] = vec(w.get_xyz_body_rotation())
        for name in ("radius", "length", "inner_radius", "outer_radius"):
            if w.hasProperty(name):
                values[f"{key} {name}"] = [w.getPropertyByName(name).toString()]
        if kind == "WrapEllipsoid":
            values[key + " dimensions"] = vec(osim.WrapEllipsoid.safeDownCast(w).get_dimensions())
    return values


def model_values(model: osim.Model) -> dict:
    """Every scaled quantity, named, with its kind: "plain", "wrap object", or "wrapped
    muscle" (a muscle whose path names a wrap object)."""
    state = model.initSystem()
    values = {}
    bodies = model.getBodySet()
    for i in range(bodies.getSize()):
        b = bodies.get(i)
        values[f"body {b.getName()} mass"] = ([b.getMass()], "plain")
        values[f"body {b.getName()} mass centre"] = (vec(b.getMassCenter()), "plain")
        inertia = b.getInertia()
        values[f"body {b.getName()} inertia"] = (vec(inertia.getMoments()) + vec(inertia.getProducts()), "plain")
        values.update({k: (v, "wrap object") for k, v in wrap_values(b).items()})
    joints = model.getJointSet()
    for i in range(joints.getSize()):
        j = joints.get(i)
        for label, frame in (("parent", j.getParentFrame()), ("child", j.getChildFrame())):
            offset = osim.PhysicalOffsetFrame.safeDownCast(frame)
            if offset is not None:
                values[f"joint {j.getName()} {label} translation"] = (vec(offset.get_translation()), "plain")
                values[f"joint {j.getName()} {label} orientation"] = (vec(offset.get_orientation()), "plain")
    muscles = model.getMuscles()
    for i in range(muscles.getSize()):
        m = muscles.get(i)
        kind = "wrapped muscle" if m.getGeometryPath().getWrapSet().getSize() > 0 else "plain"
        values[f"muscle {m.getName()} optimal fibre length"] = ([m.getOptimalFiberLength()], kind)
        values[f"muscle {m.getName()} tendon slack length"] = ([m.getTendonSlackLength()], kind)
        points = m.getGeometryPath().getPathPointSet()
        for k in range(points.getSize()):
            p = points.get(k)
            values[f"muscle {m.getName()} point {p.getName()}"] = (vec(p.getLocation(state)), "plain")
    return values


def relative_difference(a: float, b: float) -> float:
    return abs(a - b) / max(abs(a), abs(b), 1e-3)


def opensim_scaled(path: Path, factors: dict) -> osim.Model:
    model = osim.Model(str(path))
    state = model.initSystem()
    scale_set = osim.ScaleSet()
    for body, f in factors.items():
        scale = osim.Scale()
        scale.setSegmentName(body)
        f = f if isinstance(f, tuple) else (f, f, f)
        scale.setScaleFactors(osim.Vec3(*f))
        scale.setApply(True)
        scale_set.cloneAndAppend(scale)
    assert model.scale(state, scale_set, True, MASS)
    return model


def compare_scaled(case: str, generic: Path, factors: dict, exe: str, tmp_path: Path) -> dict:
    """The model as `scale` writes it against OpenSim's Scale Tool: the largest relative
    difference of each kind of quantity, with the quantity where it is."""
    written = tmp_path / f"{case}_scaled.osim"
    subprocess.run([exe, "scale", str(generic), "--subject-mass", repr(MASS), "--inertia", "scale-tool",
                    *scale_arguments(factors), "--osim", str(written)], check=True, stdout=subprocess.DEVNULL)
    theirs = model_values(opensim_scaled(generic, factors))
    ours = model_values(osim.Model(str(written)))
    assert set(ours) == set(theirs)
    worst = {kind: (0.0, "") for kind in ("plain", "wrap object", "wrapped muscle")}
    for key, (values, kind) in theirs.items():
        mine = ours[key][0]
        if isinstance(values[0], str):  # a wrap's size, as OpenSim prints it
            values, mine = [float(values[0])], [float(mine[0])]
        difference = max(relative_difference(a, b) for a, b in zip(values, mine))
        if difference > worst[kind][0]:
            worst[kind] = (difference, key)
    print(f"{case}: {len(theirs)} quantities; largest relative differences: "
          + "; ".join(f"{kind} {d:.3g} ({where})" for kind, (d, where) in worst.items()))
    assert all(math.isfinite(float(v[0])) for v, _ in theirs.values())
    return worst


@pytest.mark.parametrize("case", sorted(CASES))
def test_scale_equals_opensims_scale_tool(case, exe, specimens, tmp_path):
    relative, factors = CASES[case]
    worst = compare_scaled(case, specimens / relative, factors, exe, tmp_path)
    assert worst["plain"][0] <= 1e-12, worst["plain"]
    assert worst["wrap object"] == worst["wrapped muscle"] == (0.0, ""), "these models have no wrap object"


@pytest.mark.parametrize("case", sorted(WRAP_CASES))
def test_scale_equals_opensims_scale_tool_over_each_wrap_type(case, exe, tmp_path):
    models = {p.stem: p for paths in wrap_models.write_models(tmp_path).values() for p in paths}
    worst = compare_scaled(case, models[case], WRAP_FACTORS, exe, tmp_path)
    assert worst["plain"][0] <= 1e-12, worst["plain"]
    assert worst["wrap object"][0] <= 1e-12, worst["wrap object"]
    assert worst["wrapped muscle"][0] <= WRAP_CASES[case], worst["wrapped muscle"]
