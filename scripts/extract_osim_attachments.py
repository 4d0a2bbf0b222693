#!/usr/bin/env python3
"""Writes the origin and insertion of every muscle of an OpenSim 4 model as a CSV table.

This is the second, independent reader of the .osim files that tests/opensim_test.cpp
(OsimModel.AgreesWithTheTableExtractedByAnotherReader) holds osteoscale's own reader
against: the Python standard library's xml.etree, no osteoscale code.

One row per muscle of the ForceSet, in file order. The origin is the first point of the
muscle's GeometryPath/PathPointSet, the insertion the last, each in its own body's frame
(the last component of its socket_parent_frame). A MovingPathPoint is evaluated at the
default value of its coordinates; that value must be one of its spline's knots (as the
knee's 0 is in gait2392), where a SimmSpline takes the knot's value, so no spline is
interpolated here. A MultiplierFunction multiplies its function by its scale. Numbers are
rounded to 10 decimal places and written without trailing zeros.

    python3 scripts/extract_osim_attachments.py MODEL.osim > TABLE.csv
"""

import sys
import xml.etree.ElementTree as ET


def numbers(text):
    return [float(v) for v in text.split()]


def evaluate(function, q):
    """The value at q of a SimmSpline, a Constant or a MultiplierFunction of one."""
    if function.tag == "MultiplierFunction":
        inner = next(iter(function.find("function")))
        return evaluate(inner, q) * float(function.find("scale").text)
    if function.tag == "Constant":
        return float(function.find("value").text)
    if function.tag in ("SimmSpline", "NaturalCubicSpline", "PiecewiseLinearFunction"):
        x, y = numbers(function.find("x").text), numbers(function.find("y").text)
        if len(set(y)) == 1:
            return y[0]
        if q in x:
            return y[x.index(q)]
        raise SystemExit(f"{function.tag}: {q} is not one of its knots {x}; this reader does not interpolate")
    raise SystemExit(f"cannot evaluate a {function.tag}")


def coordinate_defaults(model):
    defaults = {}
    for joint in model.iter():
        coordinates = joint.find("coordinates")
        if coordinates is None:
            continue
        for coordinate in coordinates.findall("Coordinate"):
            value = coordinate.find("default_value")
            path = f"/jointset/{joint.get('name')}/{coordinate.get('name')}"
            defaults[path] = float(value.text) if value is not None else 0.0
    return defaults


def number(value):
    """Rounded to 10 decimal places (0.1 nm), without trailing zeros."""
    return f"{round(value, 10):.12g}"


def body_of(point):
    return point.find("socket_parent_frame").text.strip().split("/")[-1]


def location(point, defaults):
    if point.tag == "MovingPathPoint":
        return [
            evaluate(next(iter(point.find(f"{axis}_location"))),
                     defaults[point.find(f"socket_{axis}_coordinate").text.strip()])
            for axis in "xyz"
        ]
    return numbers(point.find("location").text)


def main(path):
    model = ET.parse(path).getroot().find("Model")
    defaults = coordinate_defaults(model)
    print("muscle,body,origin_x,origin_y,origin_z,insertion_x,insertion_y,insertion_z,insertion_body,n_path_points")
    for muscle in model.find("ForceSet/objects"):
        points = muscle.find("GeometryPath/PathPointSet/objects")
        if points is None:
            continue
        points = list(points)
        first, last = points[0], points[-1]
        row = [muscle.get("name"), body_of(first)]
        row += [number(v) for v in location(first, defaults)]
        row += [number(v) for v in location(last, defaults)]
        row += [body_of(last), str(len(points))]
        print(",".join(row))


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit("usage: extract_osim_attachments.py MODEL.osim > TABLE.csv")
    main(sys.argv[1])
