"""Study c's known truth checked by a path that shares no code with osteoscale: the truth
is read with json and applied with numpy, the generic meshes are read from their VTK XML
with xml.etree and the subject's STL with numpy, and the study's outputs are read as JSON.
A fault shared by osteoscale's `mesh transform`, `landmarks transform` and fit reader
(specimens/known-truth/generate.sh made the subject with them) cannot cancel out here."""

import csv
import json
import os
import subprocess
import xml.etree.ElementTree as ET

import numpy as np

SPECIMENS = os.environ["OSTEOSCALE_SPECIMENS"]
EXE = os.environ["OSTEOSCALE_EXE"]
TRUTH_DIR = os.path.join(SPECIMENS, "known-truth")
GENERIC_DIR = os.path.join(SPECIMENS, "gait2392-right")


def truth():
    with open(os.path.join(TRUTH_DIR, "truth.json")) as f:
        t = json.load(f)
    assert t["unit"] == "mm"
    s, rotation, v = t["scale"], np.array(t["rotation"]), np.array(t["translation"])
    return lambda x_mm: s * (np.asarray(x_mm) @ rotation.T) + v, s, rotation


def vtp_triangles(path):
    """The triangles of an ASCII VTK XML PolyData file, as corners (n, 3, 3), in its unit."""
    piece = ET.parse(path).getroot().find("PolyData/Piece")
    points = np.array(piece.find("Points/DataArray").text.split(), dtype=float).reshape(-1, 3)
    arrays = {a.get("Name"): np.array(a.text.split(), dtype=np.int64) for a in piece.find("Polys")}
    starts = np.concatenate([[0], arrays["offsets"][:-1]])
    counts = arrays["offsets"] - starts
    assert np.all(counts == 3), "a generic tibia or femur face that is not a triangle"
    return points[arrays["connectivity"].reshape(-1, 3)]


def stl_triangles(path):
    """The facets of a binary STL, as corners (n, 3, 3)."""
    with open(path, "rb") as f:
        data = f.read()
    count = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0])
    record = np.dtype([("normal", "<f4", 3), ("corners", "<f4", (3, 3)), ("attribute", "<u2")])
    assert len(data) == 84 + count * record.itemsize
    return np.frombuffer(data, dtype=record, count=count, offset=84)["corners"].astype(float)


def landmarks(path):
    with open(path) as f:
        rows = [r for r in csv.reader(line for line in f if not line.startswith("#"))]
    header = rows[0]
    name, x = header.index("name"), header.index("x")
    return {r[name]: np.array([float(r[x]), float(r[x + 1]), float(r[x + 2])]) for r in rows[1:]}


def test_the_subject_meshes_are_the_generic_bones_under_the_truth():
    apply, _, _ = truth()
    for bone in ("tibia_r", "femur_r"):
        generic = vtp_triangles(os.path.join(GENERIC_DIR, bone + ".vtp")) * 1000.0  # m -> mm
        subject = stl_triangles(os.path.join(TRUTH_DIR, bone + ".stl"))
        assert subject.shape == generic.shape, bone
        # Float32 corners about 1 m from the origin: 2^-24 of 1000 mm is 6e-5 mm.
        np.testing.assert_allclose(subject, apply(generic.reshape(-1, 3)).reshape(subject.shape), rtol=0, atol=2e-4)


def test_the_subject_landmarks_are_the_specimens_under_the_truth_plus_one_millimetre_of_noise():
    apply, _, _ = truth()
    noise = []
    for bone in ("tibia_r", "femur_r"):
        specimen = landmarks(os.path.join(GENERIC_DIR, bone + ".landmarks.csv"))
        subject = landmarks(os.path.join(TRUTH_DIR, bone + ".landmarks.csv"))
        assert specimen.keys() == subject.keys()
        for name, x in specimen.items():
            noise.append(subject[name] - apply(x * 1000.0))
    noise = np.array(noise)
    # sigma = 1 mm per axis over 48 draws: the sample SD lies within [0.75, 1.25] with
    # probability > 0.999 (chi-square with 47 degrees of freedom), the mean within 0.6 mm.
    assert 0.75 < noise.std() < 1.25, noise.std()
    assert np.all(np.abs(noise.mean(axis=0)) < 0.6), noise.mean(axis=0)


def test_study_c_recovers_the_truth_and_its_mapped_attachments_lie_near_it(tmp_path):
    apply, s, rotation = truth()
    study = os.path.join(SPECIMENS, "studies", "c-known-truth.toml")
    run = subprocess.run([EXE, "run", study, "--output", str(tmp_path / "c"), "--no-render"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    for bone in ("tibia_r", "femur_r"):
        with open(tmp_path / "c" / "fits" / f"{bone}.json") as f:
            fit = json.load(f)
        assert abs(fit["scale"] - s) < 0.01, (bone, fit["scale"])
        # The angle between the fitted rotation and the truth's: well under a degree for
        # 8 landmarks with 1 mm noise spread over 200-400 mm.
        relative = np.array(fit["rotation"]) @ rotation.T
        angle = np.degrees(np.arccos(np.clip((np.trace(relative) - 1.0) / 2.0, -1.0, 1.0)))
        assert angle < 1.0, (bone, angle)
    with open(tmp_path / "c" / "atlas" / "scaled.json") as f:
        points = [p for p in json.load(f)["points"] if p["mapped"]]
    assert len(points) == 47
    errors = np.array([np.linalg.norm(np.array(p["subject"]) - apply(p["specimen"])) for p in points])
    # 1 mm landmark noise on 8 landmarks a bone: the transform's error at a point is about
    # 1 mm / sqrt(8) near the landmarks, and grows away from them.
    assert np.median(errors) < 1.5, np.median(errors)
    assert errors.max() < 4.0, errors.max()
