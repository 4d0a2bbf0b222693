"""The Python module against the C++ library and the command line (issue: a Python
module with numpy arrays in and out). Run by ctest (tests/CMakeLists.txt), with
PYTHONPATH at the build's python/ folder, OSTEOSCALE_SPECIMENS and OSTEOSCALE_EXE set."""

import gc
import json
import math
import os
import re
import resource
import subprocess
import warnings

import numpy as np
import pytest

import osteoscale

SPECIMENS = os.environ["OSTEOSCALE_SPECIMENS"]
EXE = os.environ["OSTEOSCALE_EXE"]
RIGHT = os.path.join(SPECIMENS, "vhf-right", "tibia_r.landmarks.csv")
LEFT = os.path.join(SPECIMENS, "vhf-left", "tibia_l.landmarks.csv")
RIGHT_MESH = os.path.join(SPECIMENS, "vhf-right", "VHF_Right_Bone_Tibia_smooth.stl")
LEFT_MESH = os.path.join(SPECIMENS, "vhf-left", "VHF_Left_Bone_Tibia_smooth.stl")


def cli(*args, cwd=None):
    run = subprocess.run([EXE, *args], capture_output=True, text=True, cwd=cwd, env={**os.environ, "DISPLAY": ""})
    assert run.returncode == 0, run.stderr
    return run


def cli_error(*args):
    run = subprocess.run([EXE, *args], capture_output=True, text=True)
    assert run.returncode != 0
    assert run.stderr.startswith("error: ")
    return run.stderr[len("error: "):].strip()


# ---- results equal the command line's ----------------------------------------------------

def test_a_fit_is_the_command_lines_json_to_the_byte(tmp_path):
    out = tmp_path / "fit.json"
    cli("fit", RIGHT, LEFT, "--reflection", "allow", "--json", str(out))
    fit = osteoscale.fit(osteoscale.read_landmarks(RIGHT), osteoscale.read_landmarks(LEFT), reflection="allow")
    assert fit.to_json() == out.read_text()
    assert fit.determinant < 0 and fit.mirrored
    assert fit.residuals.shape == (8, 3)
    assert fit.names[3] == "tibial_tuberosity"


def test_a_surface_refined_auto_fit_is_the_command_lines_json(tmp_path):
    out = tmp_path / "fit.json"
    args = ["--reflection", "allow", "--refine", "surface", "--model", "auto"]
    cli("fit", RIGHT, LEFT, "--source-mesh", RIGHT_MESH, "--target-mesh", LEFT_MESH, *args, "--json", str(out))
    fit = osteoscale.fit(osteoscale.read_landmarks(RIGHT), osteoscale.read_landmarks(LEFT), reflection="allow",
                         refine="surface", source_mesh=RIGHT_MESH, target_mesh=LEFT_MESH, model="auto")
    assert fit.to_json() == out.read_text()
    assert fit.surface["after"]["mean"] < 1.1
    assert [m["model"] for m in fit.models] == ["similarity", "affine", "tps", "tps-surface"]


def test_leave_one_out_is_the_command_lines(tmp_path):
    out = tmp_path / "cv.json"
    cli("crossval", RIGHT, LEFT, "--reflection", "allow", "--json", str(out))
    with pytest.warns(osteoscale.Warning) as issued:
        cv = osteoscale.leave_one_out(osteoscale.read_landmarks(RIGHT), osteoscale.read_landmarks(LEFT),
                                      reflection="allow")
    assert cv.to_json() == out.read_text()
    # The flagged fold is a warning with its code, in the JSON, in .warnings and issued.
    assert [(w.code, w.severity) for w in cv.warnings] == [("crossval.landmark_flagged", "medium")]
    assert "landmark 'tibial_tuberosity'" in cv.warnings[0].message
    assert [w.message for w in issued] == cv.warnings
    data = json.loads(out.read_text())
    assert cv.names == [f["name"] for f in data["folds"]]
    np.testing.assert_array_equal(cv.distance, [f["distance"] for f in data["folds"]])
    np.testing.assert_array_equal(cv.predicted, [f["predicted"] for f in data["folds"]])
    assert cv.flagged.tolist() == [f["flagged"] for f in data["folds"]]
    assert cv.flagged[cv.names.index("tibial_tuberosity")]
    assert cv.summary["median"]["distance"] == data["summary"]["median"]["distance"]
    for model in ("affine", "tps"):
        cli("crossval", RIGHT, LEFT, "--reflection", "allow", "--model", model, "--json", str(out))
        assert osteoscale.leave_one_out(osteoscale.read_landmarks(RIGHT), osteoscale.read_landmarks(LEFT),
                                        reflection="allow", model=model).to_json() == out.read_text()


def test_scale_atlas_is_the_command_lines(tmp_path):
    fit_json = tmp_path / "fit.json"
    scaled_json = tmp_path / "scaled.json"
    atlas = os.path.join(SPECIMENS, "gait2392-right", "gait2392_millard2012muscle.osim")
    gait = os.path.join(SPECIMENS, "gait2392-right", "tibia_r.landmarks.csv")
    cli("fit", gait, LEFT, "--reflection", "allow", "--mirror-plane", "z", "--json", str(fit_json))
    cli("scale", atlas, "--fit", f"tibia_r={fit_json}", "--only-fitted", "--json", str(scaled_json))
    fit = osteoscale.Fit.from_json(fit_json)
    scaled = osteoscale.scale_atlas(atlas, {"tibia_r": fit}, only_fitted=True)
    assert scaled.json == scaled_json.read_text()
    mapped = [r for r in scaled.records if r["mapped"]]
    assert len(mapped) == 42
    assert all(r["muscle"].endswith("_l") for r in mapped)  # the mirror relabels
    # A table given as rows maps as its CSV does.
    table = os.path.join(SPECIMENS, "gait2392-right", "muscle_attachments.csv")
    with open(table) as f:
        lines = [line for line in f if not line.startswith("#")]
    import csv
    rows = list(csv.DictReader(lines))
    from_rows = osteoscale.scale_atlas(rows, {"tibia_r": fit}, units="m", only_fitted=True)
    from_file = osteoscale.scale_atlas(table, {"tibia_r": fit}, units="m", only_fitted=True)
    assert [r["subject"] for r in from_rows.records] == [r["subject"] for r in from_file.records]


def test_run_study_writes_what_the_command_line_writes(tmp_path):
    study = os.path.join(SPECIMENS, "studies", "c-known-truth.toml")
    result = osteoscale.run_study(study, output=tmp_path / "py", render=False)
    cli("run", study, "--output", str(tmp_path / "cli"), "--no-render")
    assert "fits/tibia_r.json" in result["files"]
    assert "tibia_r: s = 1.07" in result["summary"]
    assert list(result["timings"]) == ["prepare", "load", "fit", "crossval", "scale", "write", "wait", "render",
                                      "report", "record"]
    assert all(seconds >= 0 for seconds in result["timings"].values())
    assert result["render_timings"] == {}  # no images drawn
    # Study c keeps the other bones' points unmapped, as it asks: notes, not warnings.
    assert any("kept unmapped" in note for note in result["notes"])
    assert not any("kept unmapped" in str(warning) for warning in result["warnings"])
    # Its one warning, a landmark 2.54 mm off its mesh, with its code, as run.json has it.
    assert [(w.code, w.severity) for w in result["warnings"]] == [("landmarks.off_surface", "medium")]
    record = json.loads((tmp_path / "py" / "run.json").read_text())
    assert record["warnings"] == [{"code": w.code, "severity": w.severity, "message": w.message}
                                  for w in result["warnings"]]
    for name in ("fits/tibia_r.json", "fits/femur_r.json", "crossval/tibia_r.json", "atlas/scaled.json"):
        assert (tmp_path / "py" / name).read_text() == (tmp_path / "cli" / name).read_text(), name
    # And a fit of the study's own landmark files gives the study's fit.
    truth = os.path.join(SPECIMENS, "known-truth")
    fit = osteoscale.fit(osteoscale.read_landmarks(os.path.join(SPECIMENS, "gait2392-right", "tibia_r.landmarks.csv")),
                         osteoscale.read_landmarks(os.path.join(truth, "tibia_r.landmarks.csv")), reflection="allow")
    study_fit = json.loads((tmp_path / "py" / "fits" / "tibia_r.json").read_text())
    assert fit.scale == study_fit["scale"]
    np.testing.assert_array_equal(fit.rotation, study_fit["rotation"])


# ---- arrays in and out ---------------------------------------------------------------------

def test_arrays_give_the_same_fit_as_files_and_are_taken_without_copies():
    a, b = osteoscale.read_landmarks(RIGHT), osteoscale.read_landmarks(LEFT)
    from_files = osteoscale.fit(a, b, reflection="allow")
    from_arrays = osteoscale.fit(a.points, b.points, names=a.names, reflection="allow")
    assert from_arrays.scale == from_files.scale
    np.testing.assert_array_equal(from_arrays.transform(a.points), from_files.transform(a.points))
    points = np.ascontiguousarray(a.points)
    assert osteoscale._points(points, "x") is points  # float64, C order: the same array
    assert osteoscale._points(points.tolist(), "x").dtype == np.float64
    ints = np.arange(30).reshape(10, 3)
    assert osteoscale._points(ints, "x").dtype == np.float64


def test_a_fits_warnings_are_in_fit_warnings_and_issued_as_osteoscale_warnings():
    a = osteoscale.read_landmarks(RIGHT)
    # The subject's landmarks written in micrometres, read as mm: a scale of 1000.
    with pytest.warns(osteoscale.Warning) as issued:
        mixed_up = osteoscale.fit(a.points, 1000.0 * a.points, names=a.names)
    assert mixed_up.scale == pytest.approx(1000.0)
    assert mixed_up.warnings, "the fit's own warnings reach Fit.warnings"
    assert any("unit" in str(w) for w in mixed_up.warnings), mixed_up.warnings
    # Each a warning with its code and severity (docs/warnings.md), the one that was issued.
    # The two sets' extents differ 1000-fold: the unit mix-up is named (and not a second
    # time as a scale out of range).
    assert [(w.code, w.severity) for w in mixed_up.warnings] == [("landmarks.units_differ", "high")]
    assert [w.message for w in issued if w.category is osteoscale.Warning] == mixed_up.warnings
    assert issued[0].message.code == "landmarks.units_differ"
    assert all(w.message in mixed_up.summary for w in mixed_up.warnings)  # the text gives them too
    # The fit's JSON carries them, and a fit read back from it has them.
    assert json.loads(mixed_up.to_json())["warnings"] == [
        {"code": "landmarks.units_differ", "severity": "high", "message": mixed_up.warnings[0].message}]
    assert osteoscale.Fit.from_json(mixed_up.to_json()).warnings == mixed_up.warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error", osteoscale.Warning)
        with pytest.raises(osteoscale.Warning):
            osteoscale.fit(a.points, 1000.0 * a.points, names=a.names)
    # A plain fit warns of nothing: the same tibia scaled by 1.08 and moved.
    with warnings.catch_warnings():
        warnings.simplefilter("error", osteoscale.Warning)
        assert osteoscale.fit(a.points, 1.08 * a.points + 40.0, names=a.names).warnings == []
    # The bundled right-to-left tibia fit flags its tibial tuberosity (docs/results.md), and
    # its leave-one-out warning is one of the fit's.
    with pytest.warns(osteoscale.Warning) as issued:
        real = osteoscale.fit(a, osteoscale.read_landmarks(LEFT), reflection="allow")
    assert [(w.code, w.severity) for w in real.warnings] == [("crossval.landmark_flagged", "medium")]
    assert "landmark 'tibial_tuberosity'" in real.warnings[0].message
    assert [w.message for w in issued] == real.warnings


def test_weights_of_zero_leave_a_landmark_out():
    a, b = osteoscale.read_landmarks(RIGHT), osteoscale.read_landmarks(LEFT)
    w = np.ones(8)
    w[3] = 0.0
    fit = osteoscale.fit(a.points, b.points, names=a.names, weights=w, reflection="allow")
    assert fit.json["used_landmarks"] == 7


def test_a_spline_fit_maps_points_as_the_command_line_maps_landmarks(tmp_path):
    source = os.path.join(SPECIMENS, "known-truth-bent", "tibia_r.specimen-landmarks.csv")
    target = os.path.join(SPECIMENS, "known-truth-bent", "tibia_r.landmarks.csv")
    fit = osteoscale.fit(osteoscale.read_landmarks(source), osteoscale.read_landmarks(target), model="auto")
    assert fit.model == "tps"
    (tmp_path / "fit.json").write_text(fit.to_json())
    cli("landmarks", "transform", source, "--fit", str(tmp_path / "fit.json"), "-o", str(tmp_path / "mapped.csv"))
    mapped = osteoscale.read_landmarks(tmp_path / "mapped.csv")
    np.testing.assert_allclose(fit.transform(osteoscale.read_landmarks(source).points), mapped.points, atol=1e-5)
    with pytest.raises(osteoscale.Error, match="no closed-form inverse"):
        fit.inverse()


def test_to_json_and_from_json_round_trip(tmp_path):
    fit = osteoscale.fit(osteoscale.read_landmarks(RIGHT), osteoscale.read_landmarks(LEFT), reflection="allow")
    again = osteoscale.Fit.from_json(fit.to_json())
    path = tmp_path / "fit.json"
    path.write_text(fit.to_json())
    from_path = osteoscale.Fit.from_json(path)
    from_str_path = osteoscale.Fit.from_json(str(path))
    points = osteoscale.read_landmarks(RIGHT).points
    for other in (again, from_path, from_str_path):
        assert other.to_json() == fit.to_json()
        np.testing.assert_array_equal(other.transform(points), fit.transform(points))
    # The inverse undoes the fit.
    np.testing.assert_allclose(fit.inverse().transform(fit.transform(points)), points, atol=1e-9)


def test_meshes_and_landmark_files_read_and_write():
    mesh = osteoscale.read_mesh(RIGHT_MESH)
    assert mesh.vertices.shape == (30183, 3) and mesh.faces.shape == (60362, 3)
    assert mesh.faces.min() == 0 and mesh.faces.max() == 30182
    assert mesh.unit == "mm"
    gait = osteoscale.read_mesh(os.path.join(SPECIMENS, "gait2392-right", "tibia_r.vtp"))
    assert gait.unit == "m" and np.ptp(gait.vertices[:, 1]) > 300  # metres read, mm returned


@pytest.mark.parametrize("extension", ["csv", "mrk.json", "fcsv", "pp"])
def test_write_landmarks_writes_every_format(tmp_path, extension):
    a = osteoscale.read_landmarks(RIGHT)
    path = tmp_path / f"out.{extension}"
    osteoscale.write_landmarks(path, a)
    again = osteoscale.read_landmarks(path)
    assert again.names == a.names
    np.testing.assert_allclose(again.points, a.points, atol=1e-3)
    osteoscale.write_landmarks(tmp_path / f"arrays.{extension}", a.points, names=a.names)
    assert osteoscale.read_landmarks(tmp_path / f"arrays.{extension}").names == a.names


# ---- errors: raised, never a crash, with the command line's message -----------------------

def test_errors_carry_the_command_lines_message(tmp_path):
    collinear = tmp_path / "collinear.csv"
    collinear.write_text("name,x,y,z\na,0,0,0\nb,1,2,3\nc,2,4,6\n")
    message = cli_error("fit", str(collinear), str(collinear))
    with pytest.raises(osteoscale.Error) as e:
        osteoscale.fit(osteoscale.read_landmarks(collinear), osteoscale.read_landmarks(collinear))
    assert str(e.value) == message
    assert isinstance(e.value, ValueError)
    missing = str(tmp_path / "missing.csv")
    with pytest.raises(osteoscale.Error) as e:
        osteoscale.read_landmarks(missing)
    assert str(e.value) == f"cannot read '{missing}': No such file or directory"


BAD_POINTS = [
    (np.array([[0, 0, 0], [1, np.nan, 0], [0, 1, 0], [0, 0, 1]], dtype=float), "landmark 'p2': y is not finite"),
    (np.array([[0, 0, 0], [np.inf, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float), "landmark 'p2': x is not finite"),
    (np.zeros((4, 2)), "expected an array of shape (n, 3)"),
    (np.zeros(12), "expected an array of shape (n, 3)"),
    (np.zeros((0, 3)), "holds no points"),
    (np.array([["a", "b", "c"]] * 4), "expected numbers"),
    (np.array([[object(), 1, 2]] * 4, dtype=object), "expected numbers"),
    (np.array([[1 + 2j, 0, 0]] * 4), "expected numbers"),
    ([[0, 0, 0], [1, 2, 3], [2, 4, 6]], "collinear"),
    ([[0, 0, 0], [0, 0, 0], [0, 0, 0]], "coincide"),
]


@pytest.mark.parametrize("points, fragment", BAD_POINTS)
def test_bad_arrays_raise_and_never_crash(points, fragment):
    good = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0], [0, 0, 10]], dtype=float)
    with pytest.raises(osteoscale.Error) as e:
        osteoscale.fit(points, good if len(np.asarray(points)) == 4 else points)
    assert fragment in str(e.value)


def test_bad_arguments_raise():
    a, b = osteoscale.read_landmarks(RIGHT), osteoscale.read_landmarks(LEFT)
    cases = [
        (lambda: osteoscale.fit(a, b, reflection="sometimes"), "sometimes"),
        (lambda: osteoscale.fit(a, b, mirror_plane="w"), "w"),
        (lambda: osteoscale.fit(a, b, model="spline"), "unknown model 'spline'"),
        (lambda: osteoscale.fit(a, b, model="tps-surface"), "the tps-surface model is driven by the surface refinement"),
        (lambda: osteoscale.fit(a, b, refine="surface"), "needs both meshes"),
        (lambda: osteoscale.fit(a, b, source_mesh=RIGHT_MESH), "the meshes come in pairs"),
        (lambda: osteoscale.fit(a.points, b.points, weights=[1, 2]), "expected 8 weights"),
        (lambda: osteoscale.fit(a.points, b.points, weights=-np.ones(8)), "weight -1 must be finite and >= 0"),
        (lambda: osteoscale.fit(a.points, b.points, names=["x"] * 8), "'x'"),
        (lambda: osteoscale.fit(a, b, names=a.names), "names and weights come with a Landmarks set"),
        (lambda: osteoscale.leave_one_out(a.points[:3], b.points[:3]), "at least 4 landmarks"),
        (lambda: osteoscale.read_mesh(RIGHT, units="mm"), "cannot read mesh"),
        (lambda: osteoscale.read_landmarks(RIGHT, units="furlong"), "furlong"),
        (lambda: osteoscale.Fit.from_json('{"scale": "big"}'), "scale"),
        (lambda: osteoscale.scale_atlas(RIGHT, {}), "non-empty mapping"),
        (lambda: osteoscale.scale_atlas(RIGHT, {"tibia_r": 3}), "expected a Fit"),
        (lambda: osteoscale.run_study(RIGHT), "tibia_r.landmarks.csv"),
        (lambda: osteoscale.fit(a, b).transform(np.zeros((2, 4))), "shape (n, 3)"),
    ]
    for call, fragment in cases:
        with pytest.raises(osteoscale.Error) as e:
            call()
        assert fragment in str(e.value), (fragment, str(e.value))


# ---- no reference leaks ----------------------------------------------------------------------

def test_no_reference_leaks_over_a_hundred_thousand_calls():
    a = osteoscale.read_landmarks(RIGHT)
    fit = osteoscale.fit(a, osteoscale.read_landmarks(LEFT), reflection="allow")
    points = a.points

    def calls(n):
        for _ in range(n):
            fit.transform(points)
            try:
                fit.transform(points[:, :2])
            except osteoscale.Error:
                pass

    calls(1000)  # warm up: caches, interned strings
    gc.collect()
    objects = len(gc.get_objects())
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    calls(100000)
    gc.collect()
    assert len(gc.get_objects()) - objects < 100
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss < 20 * 1024  # kB
    for _ in range(2000):  # the heavier calls, fewer times
        osteoscale.leave_one_out(a, a)
        osteoscale.Fit.from_json(fit.to_json())
    gc.collect()
    assert len(gc.get_objects()) - objects < 100


# ---- the package's surface: docstrings, stubs, the example --------------------------------

def test_every_public_name_has_a_docstring_and_a_stub():
    import ast
    import inspect
    stub_path = os.path.join(os.path.dirname(osteoscale.__file__), "__init__.pyi")
    with open(stub_path) as f:
        tree = ast.parse(f.read())
    stubbed = {node.name: node for node in tree.body if isinstance(node, (ast.FunctionDef, ast.ClassDef))}
    for name in osteoscale.__all__:
        if name == "__version__":
            continue
        obj = getattr(osteoscale, name)
        assert inspect.getdoc(obj), f"{name} has no docstring"
        assert name in stubbed, f"{name} has no stub"
        if inspect.isfunction(obj):
            real = list(inspect.signature(obj).parameters)
            stub = [a.arg for a in stubbed[name].args.args]
            assert real == stub, (name, real, stub)
        if inspect.isclass(obj):
            for member, value in vars(obj).items():
                if not member.startswith("_") and (inspect.isfunction(value) or isinstance(value, (classmethod, property))):
                    assert inspect.getdoc(getattr(obj, member)) or isinstance(value, property), f"{name}.{member}"


def test_the_example_runs(tmp_path):
    example = os.path.join(os.path.dirname(SPECIMENS), "examples", "python", "scale_tibia.py")
    run = subprocess.run([os.sys.executable, example, "--plot", str(tmp_path / "loo.png")], capture_output=True,
                         text=True, env={**os.environ, "OSTEOSCALE_SPECIMENS": SPECIMENS})
    assert run.returncode == 0, run.stderr
    assert "scaled: 42 attachment points mapped" in run.stdout
    assert "tibial_tuberosity" in run.stdout


def test_run_json_records_every_input_and_output_by_sha256(tmp_path):
    # Python's hashlib is an independent implementation of the digest run.json gives.
    import hashlib
    study = os.path.join(SPECIMENS, "studies", "c-known-truth.toml")
    osteoscale.run_study(study, output=tmp_path / "c", render=False)
    record = json.loads((tmp_path / "c" / "run.json").read_text())
    assert record["version"].startswith(osteoscale.__version__)
    assert record["host"]
    assert len(record["inputs"]) >= 5
    for entry in record["inputs"]:
        with open(entry["path"], "rb") as f:
            assert entry["sha256"] == hashlib.sha256(f.read()).hexdigest(), entry["path"]
    for entry in record["outputs"]:
        with open(tmp_path / "c" / entry["path"], "rb") as f:
            assert entry["sha256"] == hashlib.sha256(f.read()).hexdigest(), entry["path"]
    fit = json.loads((tmp_path / "c" / "fits" / "tibia_r.json").read_text())
    assert fit["version"] == record["version"]  # one version in every output
    report = (tmp_path / "c" / "report.md").read_text()
    assert f"Made by osteoscale {record['version']}" in report


def test_batch_over_a_simulated_cohort_matches_the_command_line(tmp_path):
    # simulate_cohort and batch from Python give the cohort.csv that the CLI's batch gives,
    # and a second run skips every subject; the fitted scales match the truth.
    cohort = tmp_path / "cohort"
    osteoscale.simulate_cohort(cohort, subjects=4, seed=9, specimens=SPECIMENS)
    subjects = osteoscale.batch(cohort / "template.toml", cohort / "manifest.csv", tmp_path / "py", jobs=2, render=False)
    assert [s["status"] for s in subjects] == ["done"] * 4
    for s in subjects:  # each stage's wall time, within the subject's whole time
        assert {"prepare", "load", "fit", "crossval", "scale", "write", "report", "record"} <= set(s["timings"])
        assert 0 < sum(s["timings"].values()) <= s["seconds"]
    again = osteoscale.batch(cohort / "template.toml", cohort / "manifest.csv", tmp_path / "py", render=False)
    assert [s["status"] for s in again] == ["skipped"] * 4
    assert all(s["timings"] == {} for s in again)
    subprocess.run([EXE, "batch", str(cohort / "template.toml"), str(cohort / "manifest.csv"), "--output",
                    str(tmp_path / "cli"), "--no-render"], check=True, capture_output=True)
    assert (tmp_path / "py" / "cohort.csv").read_text() == (tmp_path / "cli" / "cohort.csv").read_text()
    truth = json.loads((cohort / "truth.json").read_text())
    rows = json.loads((tmp_path / "py" / "cohort.json").read_text())["rows"]
    for row in rows:
        true_scale = truth[row["subject"]]["bones"][row["bone"]]["scale"]
        assert abs(row["scale"] - true_scale) < 0.02 + truth[row["subject"]]["bones"][row["bone"]]["bow"]
    with pytest.raises(osteoscale.Error, match="shard 3/2"):
        osteoscale.batch(cohort / "template.toml", cohort / "manifest.csv", tmp_path / "x", shard=(3, 2))


def test_batch_rows_carry_each_subjects_fit_warnings_as_the_cohort_json_does(tmp_path):
    # Seed 7's cohort (the bundled one): one simulated femur flags a landmark in its
    # leave-one-out, at 2.4 x its predicted error. Each row's warnings are osteoscale.Warning
    # objects, the ones cohort.json gives for that subject's bones, prefixed by the bone.
    cohort = tmp_path / "cohort"
    osteoscale.simulate_cohort(cohort, subjects=4, seed=7, specimens=SPECIMENS)
    subjects = osteoscale.batch(cohort / "template.toml", cohort / "manifest.csv", tmp_path / "py", jobs=2, render=False)
    rows = json.loads((tmp_path / "py" / "cohort.json").read_text())["rows"]
    for s in subjects:
        assert all(isinstance(w, osteoscale.Warning) for w in s["warnings"])
        expected = [(r["bone"] + ": " + w["message"], w["code"], w["severity"])
                    for r in rows if r["subject"] == s["subject"] for w in r["fit_warnings"]]
        assert sorted((w.message, w.code, w.severity) for w in s["warnings"]) == sorted(expected)
    assert sum(len(s["warnings"]) for s in subjects) >= 1
    assert any(w.code == "crossval.landmark_flagged" for s in subjects for w in s["warnings"])
    again = osteoscale.batch(cohort / "template.toml", cohort / "manifest.csv", tmp_path / "py", render=False)
    assert all(s["warnings"] == [] for s in again)  # skipped: not run here


# ---- OpenSim's Scale Tool --------------------------------------------------------------------

def test_scale_model_reproduces_subject01_and_lengths_follow(tmp_path):
    generic = os.path.join(SPECIMENS, "gait2392-right", "gait2392_millard2012muscle.osim")
    factors = {"pelvis": 1.02457703783319, "torso": 1.07971989182957}
    for side in ("_r", "_l"):
        factors.update({"femur" + side: 1.14724, "tibia" + side: 0.988523, "talus" + side: 1.11397807405311,
                        "calcn" + side: 1.02708476828216, "toes" + side: [1.02708476828216] * 3})
    result = osteoscale.scale_model(generic, factors, subject_mass=72.6, output=tmp_path / "s01.osim")
    assert (tmp_path / "s01.osim").read_text() == result["osim"]
    assert abs(result["changes"]["model_mass"][1] - 72.6) < 1e-9
    ours = re.findall(r"<optimal_fiber_length>([^<]+)<", result["osim"])
    with open(os.path.join(SPECIMENS, "gait2392-subject01", "subject01.osim")) as f:
        theirs = re.findall(r"<optimal_fiber_length>([^<]+)<", f.read())
    assert len(ours) == len(theirs) == 92
    assert max(abs(float(a) / float(b) - 1.0) for a, b in zip(ours, theirs)) < 1e-9
    before, after = osteoscale.model_lengths(generic), osteoscale.model_lengths(tmp_path / "s01.osim")
    for m in result["changes"]["muscles"]:
        assert abs(after[m["muscle"]] / before[m["muscle"]] - m["ratio"]) < 1e-12
    with pytest.raises(osteoscale.Error, match="one factor or three"):
        osteoscale.scale_model(generic, {"tibia_r": [1.0, 2.0]})
    with pytest.raises(osteoscale.Error, match="no body 'tibia_rr'"):
        osteoscale.scale_model(generic, {"tibia_rr": 1.1})


def test_scale_model_takes_the_scale_tools_inertia_rule_under_unequal_factors():
    generic = os.path.join(SPECIMENS, "gait2392-right", "gait2392_millard2012muscle.osim")

    def tibia_inertia(osim):
        body = osim[osim.index('<Body name="tibia_r">'):]
        return [float(v) for v in re.search(r"<inertia>([^<]+)<", body).group(1).split()]

    stretch = osteoscale.scale_model(generic, {"tibia_r": [1.1, 0.9, 1.05]})
    cylinder = osteoscale.scale_model(generic, {"tibia_r": [1.1, 0.9, 1.05]}, inertia="scale-tool")
    i, j = tibia_inertia(stretch["osim"]), tibia_inertia(cylinder["osim"])
    # The Scale Tool takes the tibia for a cylinder along its smallest moment (y): Ixx = Izz.
    assert abs(j[0] - j[2]) < 1e-15
    assert abs(i[0] - i[2]) > 1e-4
    assert any("body 'tibia_r' is scaled unequally" in n for n in stretch["changes"]["notes"])
    assert not any("scaled unequally" in n for n in cylinder["changes"]["notes"])
    with pytest.raises(osteoscale.Error, match="inertia rule 'cylinder'"):
        osteoscale.scale_model(generic, {"tibia_r": 1.1}, inertia="cylinder")


def test_the_map_error_comes_from_the_meshes_and_the_anatomical_term_is_added_by_name():
    # The VHF right tibia mirrored onto the left, as study d: both meshes, no refinement,
    # measure the map's error at every attachment (docs/math.md); attachment_sd adds in
    # quadrature and is reported beside it.
    right = osteoscale.read_landmarks(RIGHT)
    left = osteoscale.read_landmarks(LEFT)
    atlas = os.path.join(SPECIMENS, "vhf-right", "tibia_r_attachments.csv")
    without = osteoscale.fit(right, left, reflection="allow")
    with_meshes = osteoscale.fit(right, left, reflection="allow", source_mesh=RIGHT_MESH, target_mesh=LEFT_MESH)
    plain = [r for r in osteoscale.scale_atlas(atlas, {"tibia_r": without}, only_fitted=True).records if r["mapped"]]
    measured = osteoscale.scale_atlas(atlas, {"tibia_r": with_meshes}, only_fitted=True, attachment_sd=2.0).records
    measured = [r for r in measured if r["mapped"]]
    assert {r["map_error_source"] for r in plain} == {"landmarks"}
    assert {r["map_error_source"] for r in measured} == {"surfaces"}
    for r in measured:
        assert r["attachment_sd"] == 2.0
        assert abs(r["predicted_error"] - math.hypot(r["map_error"], 2.0)) < 1e-9
    with pytest.raises(osteoscale.Error, match="attachment_sd"):
        osteoscale.scale_atlas(atlas, {"tibia_r": without}, attachment_sd=-1.0)


def test_transfer_landmarks_is_the_command_lines(tmp_path):
    out = tmp_path / "left.json"
    cli("landmarks", "transfer", LEFT_MESH, "--atlas-mesh", RIGHT_MESH, "--atlas-landmarks", RIGHT,
        "--reflection", "allow", "--json", str(out))
    placed, transfer = osteoscale.transfer_landmarks(LEFT_MESH, osteoscale.read_mesh(RIGHT_MESH), RIGHT,
                                                     reflection="allow")
    expected = json.loads(out.read_text())
    assert transfer["landmarks"] == expected["landmarks"]
    assert transfer["mirrored"]
    assert placed.names == [landmark["name"] for landmark in expected["landmarks"]]
    np.testing.assert_allclose(placed.points, [landmark["position"] for landmark in expected["landmarks"]])
    with pytest.raises(osteoscale.Error, match="reflection"):
        osteoscale.transfer_landmarks(LEFT_MESH, RIGHT_MESH, RIGHT, reflection="sometimes")
