#!/usr/bin/env python3
"""Re-creates the known-truth subject of study e: the gait2392 right tibia under the
non-homogeneous deformation stated in truth.json (an anisotropic scale, a shear and a bend
of the shaft), which no similarity can follow, with 12 landmarks and Gaussian noise of
0.5 mm per axis (seed 2016) on the subject's landmarks.

The 12 specimen landmarks are the tibia's 8 rule-derived ones and 4 mesh vertices, each
the vertex farthest from those already taken (farthest-point sampling), so that the set
spans the bone as a careful user's would.

Run from the project root after a build (plain Python 3, no packages):
    python3 specimens/known-truth-bent/generate.py
"""
import csv
import json
import math
import os
import random
import struct
import subprocess
import tempfile

HERE = "specimens/known-truth-bent"
TOOL = os.environ.get("OSTEOSCALE", "build/app/osteoscale")


def deform(p, truth):
    """truth.json's deformation of a point p (mm, the gait2392 tibia's frame)."""
    t = (p[1] - truth["bend_centre_y"]) / truth["bend_half_length"]
    linear = truth["linear"]
    q = [sum(linear[r][c] * p[c] for c in range(3)) + truth["translation"][r] for r in range(3)]
    q[0] += truth["bend_x"] * t * t
    q[2] += truth["bend_z"] * t * t * t
    return q


def read_stl(path):
    with open(path, "rb") as f:
        data = f.read()
    (count,) = struct.unpack_from("<I", data, 80)
    triangles = []
    for i in range(count):
        values = struct.unpack_from("<12f", data, 84 + 50 * i)
        triangles.append([values[3:6], values[6:9], values[9:12]])
    return triangles


def write_stl(path, triangles):
    out = bytearray(b"osteoscale known truth (study e): gait2392 tibia_r deformed by truth.json".ljust(80, b" "))
    out += struct.pack("<I", len(triangles))
    for a, b, c in triangles:
        u = [b[k] - a[k] for k in range(3)]
        v = [c[k] - a[k] for k in range(3)]
        n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]
        length = math.sqrt(sum(x * x for x in n)) or 1.0
        out += struct.pack("<12fH", *[x / length for x in n], *a, *b, *c, 0)
    with open(path, "wb") as f:
        f.write(out)


def main():
    with open(os.path.join(HERE, "truth.json")) as f:
        truth = json.load(f)
    with tempfile.TemporaryDirectory() as tmp:
        # The specimen mesh in mm, through osteoscale's own reader and writer.
        identity = os.path.join(tmp, "identity.json")
        with open(identity, "w") as f:
            json.dump({"unit": "mm", "scale": 1.0, "rotation": [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
                       "translation": [0, 0, 0], "error_model": None}, f)
        specimen_stl = os.path.join(tmp, "tibia_r.stl")
        subprocess.run([TOOL, "mesh", "transform", "specimens/gait2392-right/tibia_r.vtp", "--units", "m", "--fit",
                        identity, "--output-units", "mm", "-o", specimen_stl], check=True, stdout=subprocess.DEVNULL)
        triangles = read_stl(specimen_stl)
    write_stl(os.path.join(HERE, "tibia_r.stl"), [[deform(p, truth) for p in t] for t in triangles])

    # The specimen's landmarks: the 8 derived ones (in m) and 4 farthest-point vertices.
    with open("specimens/gait2392-right/tibia_r.landmarks.csv") as f:
        rows = [r for r in csv.reader(line for line in f if not line.startswith("#"))]
    header, body = rows[0], rows[1:]
    landmarks = [(r[0], [1000.0 * float(r[1]), 1000.0 * float(r[2]), 1000.0 * float(r[3])]) for r in body]
    vertices = sorted({tuple(round(x, 4) for x in p) for t in triangles for p in t})
    for _ in range(4):
        far = max(vertices, key=lambda v: min(math.dist(v, p) for _, p in landmarks))
        landmarks.append((f"vertex_{far[0]:.1f}_{far[1]:.1f}_{far[2]:.1f}", list(far)))
    with open(os.path.join(HERE, "tibia_r.specimen-landmarks.csv"), "w", newline="") as f:
        # In metres, as the specimen's mesh and its other landmark file are.
        f.write("# unit: m\n# gait2392 tibia_r: its 8 rule-derived landmarks and 4 farthest-point mesh vertices\n")
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["name", "x", "y", "z"])
        for name, p in landmarks:
            w.writerow([name] + [f"{x / 1000.0:.9f}" for x in p])
    rng = random.Random(2016)
    with open(os.path.join(HERE, "tibia_r.landmarks.csv"), "w", newline="") as f:
        f.write("# unit: mm\n# the specimen landmarks under truth.json, with Gaussian noise of 0.5 mm per axis (seed 2016)\n")
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["name", "x", "y", "z"])
        for name, p in landmarks:
            q = deform(p, truth)
            w.writerow([name] + [f"{x + rng.gauss(0.0, truth['landmark_noise_mm']):.6f}" for x in q])


if __name__ == "__main__":
    main()
