"""Small OpenSim models whose one muscle crosses a knee over a wrap object of each kind
(docs/opensim.md, "Checked by OpenSim itself"): a thigh welded to ground, a shank on a pin
about z at the thigh's origin (knee -120 to 10 degrees), and the muscle from the front of
the thigh to the front of the shank, over the object at the knee, the way the quadriceps
wraps. Each kind comes placed straight and turned, with the path in the object's plane and
across it, with and without a quadrant.
"""

from pathlib import Path
from typing import Dict, List

TEMPLATE = """<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
<Model name="{name}">
<Ground name="ground"/>
<gravity>0 -9.8066 0</gravity>
<BodySet><objects>
<Body name="thigh"><mass>8</mass><mass_center>0 0.2 0</mass_center><inertia>0.1 0.02 0.1 0 0 0</inertia>
<WrapObjectSet><objects>{wrap}</objects></WrapObjectSet></Body>
<Body name="shank"><mass>3</mass><mass_center>0 -0.2 0</mass_center><inertia>0.04 0.005 0.04 0 0 0</inertia></Body>
</objects></BodySet>
<JointSet><objects>
<WeldJoint name="hip"><socket_parent_frame>ground_offset</socket_parent_frame><socket_child_frame>thigh_offset</socket_child_frame>
<frames><PhysicalOffsetFrame name="ground_offset"><socket_parent>/ground</socket_parent><translation>0 1 0</translation><orientation>0 0 0</orientation></PhysicalOffsetFrame>
<PhysicalOffsetFrame name="thigh_offset"><socket_parent>/bodyset/thigh</socket_parent><translation>0 0 0</translation><orientation>0 0 0</orientation></PhysicalOffsetFrame></frames></WeldJoint>
<PinJoint name="knee"><socket_parent_frame>thigh_knee</socket_parent_frame><socket_child_frame>shank_knee</socket_child_frame>
<coordinates><Coordinate name="knee_angle"><default_value>{default}</default_value><range>-2.0943951 0.17453293</range></Coordinate></coordinates>
<frames><PhysicalOffsetFrame name="thigh_knee"><socket_parent>/bodyset/thigh</socket_parent><translation>0 0 0</translation><orientation>0 0 0</orientation></PhysicalOffsetFrame>
<PhysicalOffsetFrame name="shank_knee"><socket_parent>/bodyset/shank</socket_parent><translation>0 0 0</translation><orientation>0 0 0</orientation></PhysicalOffsetFrame></frames></PinJoint>
</objects></JointSet>
<ForceSet><objects>
<Millard2012EquilibriumMuscle name="crossing">
<GeometryPath name="geometrypath"><PathPointSet><objects>
<PathPoint name="origin"><socket_parent_frame>/bodyset/thigh</socket_parent_frame><location>{origin}</location></PathPoint>
<PathPoint name="insertion"><socket_parent_frame>/bodyset/shank</socket_parent_frame><location>{insertion}</location></PathPoint>
</objects></PathPointSet>
<PathWrapSet><objects><PathWrap name="over"><wrap_object>{wrap_name}</wrap_object><method>{method}</method><range>-1 -1</range></PathWrap></objects></PathWrapSet>
</GeometryPath>
<max_isometric_force>1000</max_isometric_force><optimal_fiber_length>0.1</optimal_fiber_length><tendon_slack_length>0.2</tendon_slack_length>
</Millard2012EquilibriumMuscle>
</objects></ForceSet>
</Model>
</OpenSimDocument>
"""

# The wrap objects, each as OpenSim's XML gives it: name, kind, its own properties.
OBJECTS = {
    "cylinder": ("WrapCylinder", "<radius>0.035</radius><length>0.3</length>"),
    "sphere": ("WrapSphere", "<radius>0.04</radius>"),
    "ellipsoid": ("WrapEllipsoid", "<dimensions>0.035 0.05 0.045</dimensions>"),
    "torus": ("WrapTorus", "<inner_radius>0.012</inner_radius><outer_radius>0.03</outer_radius>"),
}

# (label, wrap translation, wrap rotation, quadrant, origin, insertion): the path in the
# knee's plane and across it, the object straight and turned.
PLACEMENTS = [
    ("in-plane", "0 0 0", "0 0 0", "all", "0.06 0.2 0", "0.05 -0.2 0"),
    ("across", "0 0 0", "0 0 0", "all", "0.06 0.2 0.03", "0.05 -0.2 -0.04"),
    ("turned", "0.005 0.01 0", "0.25 -0.3 0.15", "all", "0.06 0.2 0.02", "0.05 -0.2 -0.01"),
    ("quadrant", "0 0 0", "0 0 0", "+x", "0.06 0.2 0.01", "0.05 -0.2 -0.02"),
]
# A torus holds the path through its hole: the tube's axis along the path, the hole at the
# front of the knee.
TORUS_PLACEMENTS = [
    ("through", "0.05 0 0", "1.5707963267948966 0 0", "all", "0.05 0.2 0", "0.05 -0.2 0"),
    ("through-offset", "0.05 0 0.004", "1.5707963267948966 0.1 0", "all", "0.052 0.2 0.006", "0.047 -0.2 -0.003"),
]


def write_models(folder: Path) -> Dict[str, List[Path]]:
    """Every wrap model, by kind."""
    models: Dict[str, List[Path]] = {}
    for label, (kind, properties) in OBJECTS.items():
        for place, translation, rotation, quadrant, origin, insertion in (
                TORUS_PLACEMENTS if label == "torus" else PLACEMENTS):
            name = f"{label}-{place}"
            wrap = (f'<{kind} name="wrap"><xyz_body_rotation>{rotation}</xyz_body_rotation>'
                    f"<translation>{translation}</translation><quadrant>{quadrant}</quadrant>{properties}</{kind}>")
            text = TEMPLATE.format(name=name, wrap=wrap, wrap_name="wrap", origin=origin, insertion=insertion,
                                   method="hybrid", default="-0.5")
            path = folder / f"{name}.osim"
            path.write_text(text)
            models.setdefault(kind, []).append(path)
    return models
