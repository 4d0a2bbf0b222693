"""osteoscale: osteometric scaling from Python.

Least-squares similarity fits between bony landmarks (Challis 1995), their leave-one-out
cross-validation, non-homogeneous models (affine, thin-plate splines), surface refinement,
and the scaling of muscle-attachment atlases onto subjects. Arrays are numpy float64 of
shape (n, 3); lengths are in mm, as in the command line. The work is the C++ library's:
these functions check their arguments, call it, and turn its JSON into arrays.

Every error is an :class:`Error` (a ``ValueError``) with the command line's message.
Every warning of a fit is in its ``warnings`` and is also issued through Python's
``warnings`` module as an :class:`osteoscale.Warning`, so that it can be filtered or made
an error (``warnings.simplefilter("error", osteoscale.Warning)``).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import warnings as _warnings
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _osteoscale as _native
from ._osteoscale import Error, __version__

__all__ = [
    "Error",
    "Warning",
    "Fit",
    "Landmarks",
    "LeaveOneOut",
    "Mesh",
    "ScaledAtlas",
    "__version__",
    "batch",
    "fit",
    "leave_one_out",
    "model_lengths",
    "read_landmarks",
    "read_mesh",
    "run_study",
    "scale_atlas",
    "scale_model",
    "simulate_cohort",
    "transfer_landmarks",
    "write_landmarks",
]

PathLike = Union[str, "os.PathLike[str]"]


def _points(value: Any, what: str) -> np.ndarray:
    """``value`` as a C-ordered float64 (n, 3) array: the same array when it already is
    one (no copy), else a converted copy. Non-numeric dtypes, other shapes and empty
    arrays are an Error naming ``what``."""
    array = np.asarray(value)
    if array.dtype.kind not in "fiu":
        raise Error(f"{what}: expected numbers, got an array of dtype {array.dtype}")
    if array.ndim != 2 or array.shape[1] != 3:
        raise Error(f"{what}: expected an array of shape (n, 3), got shape {array.shape}")
    if array.shape[0] == 0:
        raise Error(f"{what}: the array holds no points")
    return np.ascontiguousarray(array, dtype=np.float64)


def _weights(value: Any, count: int, what: str) -> Optional[np.ndarray]:
    if value is None:
        return None
    array = np.asarray(value)
    if array.dtype.kind not in "fiu":
        raise Error(f"{what}: weights must be numbers, got dtype {array.dtype}")
    if array.shape != (count,):
        raise Error(f"{what}: expected {count} weights, one per point, got shape {array.shape}")
    return np.ascontiguousarray(array, dtype=np.float64)


def _path(value: Any, what: str) -> str:
    if not isinstance(value, (str, os.PathLike)):
        raise Error(f"{what}: expected a file path, got {type(value).__name__}")
    return os.fspath(value)


class Landmarks:
    """A landmark set: ``names`` (list), ``points`` ((n, 3) mm), ``weights`` ((n,)) and the
    ``unit`` its file was in. From :func:`read_landmarks`, or from arrays."""

    def __init__(self, points: Any, names: Optional[Sequence[str]] = None, weights: Any = None,
                 origin: str = "array") -> None:
        array = _points(points, origin)
        if names is None:
            names = [f"p{i + 1}" for i in range(array.shape[0])]
        names = list(names)
        if not all(isinstance(n, str) for n in names):
            raise Error(f"{origin}: landmark names must be strings")
        self._set = _native.make_landmarks(names, array, _weights(weights, array.shape[0], origin), origin)

    @classmethod
    def _wrap(cls, native_set: Any) -> "Landmarks":
        out = cls.__new__(cls)
        out._set = native_set
        return out

    @property
    def names(self) -> List[str]:
        return self._set.names

    @property
    def points(self) -> np.ndarray:
        return self._set.points

    @property
    def weights(self) -> np.ndarray:
        return self._set.weights

    @property
    def unit(self) -> str:
        """The unit of the file it was read from (its points are always mm)."""
        return self._set.unit

    @property
    def origin(self) -> str:
        return self._set.origin

    def __len__(self) -> int:
        return len(self.names)

    def __repr__(self) -> str:
        return f"Landmarks({len(self)} from {self.origin!r})"


def _landmarks(value: Any, what: str, names: Optional[Sequence[str]], weights: Any) -> Any:
    if isinstance(value, Landmarks):
        if names is not None or weights is not None:
            raise Error(f"{what}: names and weights come with a Landmarks set; give them with arrays only")
        return value._set
    return Landmarks(value, names, weights, what)._set


def read_landmarks(path: PathLike, units: Optional[str] = None) -> Landmarks:
    """Reads a landmark file (.csv, .mrk.json, .fcsv or .pp). ``units`` ("mm", "cm" or
    "m") is the file's unit when it states none; the points are returned in mm."""
    return Landmarks._wrap(_native.read_landmarks(_path(path, "read_landmarks"), units))


def write_landmarks(path: PathLike, landmarks: Any, names: Optional[Sequence[str]] = None, weights: Any = None,
                    unit: str = "mm") -> None:
    """Writes landmarks (a :class:`Landmarks`, or an (n, 3) array in mm with ``names``) in
    the format the extension names (.csv, .mrk.json, .fcsv, .pp), in ``unit``, atomically."""
    _native.write_landmarks(_path(path, "write_landmarks"), _landmarks(landmarks, "write_landmarks", names, weights), unit)


class Mesh:
    """A triangle mesh: ``vertices`` ((n, 3) mm), ``faces`` ((m, 3) vertex indices), the
    ``unit`` its file was in, and the ``warnings`` its reading raised (a dirty mesh)."""

    def __init__(self, native_mesh: Any) -> None:
        self._mesh = native_mesh

    vertices = property(lambda self: self._mesh.vertices)
    faces = property(lambda self: self._mesh.faces)
    unit = property(lambda self: self._mesh.unit)
    origin = property(lambda self: self._mesh.origin)
    warnings = property(lambda self: _warnings_of(self._mesh.warnings))

    def __repr__(self) -> str:
        return f"Mesh({len(self.vertices)} vertices, {len(self.faces)} faces from {self.origin!r})"


def read_mesh(path: PathLike, units: Optional[str] = None) -> Mesh:
    """Reads a mesh (.stl, .vtp, .ply, .obj, .off, ...). ``units`` overrides the file's; the
    vertices are returned in mm."""
    return Mesh(_native.read_mesh(_path(path, "read_mesh"), units))


def _mesh(value: Any, what: str) -> "Mesh":
    return value if isinstance(value, Mesh) else read_mesh(_path(value, what))


def transfer_landmarks(subject_mesh: Union[PathLike, "Mesh"], atlas_mesh: Union[PathLike, "Mesh"], atlas_landmarks: Any,
                       reflection: str = "forbid", model: str = "tps-surface",
                       side_labels: Optional[str] = None) -> Tuple["Landmarks", Dict[str, Any]]:
    """Places ``atlas_landmarks`` (:class:`Landmarks` or a path) on ``subject_mesh`` from the
    two meshes alone, as ``osteoscale landmarks transfer`` does (docs/registration.md). Returns
    the landmarks placed and the transfer's JSON as a dict (each landmark's
    ``predicted_error``, and the ``pose``); its warnings go to :mod:`warnings` as
    :class:`osteoscale.Warning`."""
    if reflection not in ("forbid", "allow", "force"):
        raise Error(f"reflection must be 'forbid', 'allow' or 'force', not {reflection!r}")
    if model not in ("tps-surface", "similarity"):
        raise Error(f"model must be 'tps-surface' or 'similarity', not {model!r}")
    landmarks = atlas_landmarks if isinstance(atlas_landmarks, Landmarks) else read_landmarks(
        _path(atlas_landmarks, "atlas_landmarks"))
    text, placed, warnings = _native.transfer_landmarks(_mesh(subject_mesh, "subject_mesh")._mesh,
                                                        _mesh(atlas_mesh, "atlas_mesh")._mesh, landmarks._set,
                                                        reflection, model, side_labels)
    _issue(_warnings_of(warnings))
    return Landmarks._wrap(placed), json.loads(text)


class Warning(UserWarning):  # noqa: A001 - osteoscale.Warning, as numpy has its own
    """A warning of osteoscale's: input that is legal but suspicious (a scale of 900, a
    handedness the landmarks barely decide, a dirty mesh), with its likely cause and fix.

    ``code`` is its stable name ("fit.handedness_weak"), ``severity`` "high" (the result is
    likely wrong until the input is fixed), "medium" (check what it names) or "low" (it
    changes no result), and ``message`` the sentence; docs/warnings.md lists every code.
    ``str()`` gives the message."""

    def __init__(self, message: str, code: str = "", severity: str = "medium") -> None:
        super().__init__(message)
        self.message: str = message
        self.code: str = code
        self.severity: str = severity

    def __str__(self) -> str:
        return self.message

    def __repr__(self) -> str:
        return f"osteoscale.Warning({self.code!r}, {self.severity!r}, {self.message!r})"

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Warning):
            return NotImplemented
        return (self.code, self.severity, self.message) == (other.code, other.severity, other.message)

    def __hash__(self) -> int:
        return hash((self.code, self.severity, self.message))


def _warnings_of(entries: Iterable[Any]) -> List[Warning]:
    """Warnings from the native module's (code, severity, message) tuples, from JSON's
    {code, severity, message} objects, or as they are."""
    out = []
    for entry in entries:
        if isinstance(entry, Warning):
            out.append(entry)
        elif isinstance(entry, str):  # a fit JSON from before warnings had codes
            out.append(Warning(entry, "unclassified", "medium"))
        elif isinstance(entry, Mapping):
            out.append(Warning(entry["message"], entry["code"], entry["severity"]))
        else:
            code, severity, message = entry
            out.append(Warning(message, code, severity))
    return out


def _issue(warnings: Iterable[Warning]) -> None:
    """Each through Python's warnings module, attributed to the caller of the public function."""
    for warning in warnings:
        _warnings.warn(warning, stacklevel=3)


class Fit:
    """A fit: the similarity ``scale``, ``rotation`` (3 x 3), ``translation``,
    ``determinant``, ``rms``, per-landmark ``residuals`` ((n, 3), in ``names`` order) and
    ``helical_angles_deg``, and the ``model`` points go through (similarity, affine, tps,
    tps-surface). ``transform(points)`` maps specimen points onto the subject.
    ``to_json()`` and ``Fit.from_json()`` read and write the command line's fit JSON."""

    def __init__(self, json_text: str, text: str = "", warnings: Optional[Iterable[Any]] = None,
                 origin: str = "fit") -> None:
        self._text = json_text
        self._json = json.loads(json_text)
        self._model = _native.PointModel(json_text, origin)
        self.summary: str = text
        # A fit read from its JSON has the warnings the JSON holds.
        self.warnings: List[Warning] = _warnings_of(self._json.get("warnings") or [] if warnings is None else warnings)

    @classmethod
    def from_json(cls, text_or_path: Union[str, "os.PathLike[str]"]) -> "Fit":
        """A fit from its JSON text, or from a file that holds it."""
        if isinstance(text_or_path, os.PathLike) or not str(text_or_path).lstrip().startswith("{"):
            path = os.fspath(text_or_path)
            try:
                with open(path, encoding="utf-8") as f:
                    return cls(f.read(), origin=path)
            except OSError as e:
                raise Error(f"{path}: cannot read the fit: {e.strerror}") from None
        return cls(str(text_or_path))

    def to_json(self) -> str:
        """The fit JSON, as ``osteoscale fit --json`` writes it."""
        return self._text

    def _array(self, key: str) -> np.ndarray:
        return np.array(self._json[key], dtype=np.float64)

    scale = property(lambda self: float(self._json["scale"]))
    rotation = property(lambda self: self._array("rotation"))
    translation = property(lambda self: self._array("translation"))
    determinant = property(lambda self: float(self._json["determinant"]))
    rms = property(lambda self: float(self._json["rms"]) if self._json.get("rms") is not None else float("nan"))
    helical_angles_deg = property(lambda self: self._array("helical_angles_deg"))

    @property
    def model(self) -> str:
        return self._model.kind

    @property
    def mirrored(self) -> bool:
        return self._model.mirrored

    @property
    def names(self) -> List[str]:
        return [l["name"] for l in self._json.get("landmarks", [])]

    @property
    def residuals(self) -> np.ndarray:
        """Per landmark, the similarity's residual T(x) - y, mm (NaN where missing)."""
        rows = [[np.nan if v is None else v for v in l["residual"]] for l in self._json.get("landmarks", [])]
        return np.array(rows, dtype=np.float64).reshape(-1, 3)

    @property
    def surface(self) -> Optional[Dict[str, Any]]:
        """The surface refinement's distances and counts, when the fit was refined."""
        return self._json.get("surface")

    @property
    def models(self) -> Optional[List[Dict[str, Any]]]:
        """Each model's leave-one-out row, when another model than the similarity was asked for."""
        return self._json.get("models")

    @property
    def json(self) -> Dict[str, Any]:
        """The parsed fit JSON."""
        return self._json

    def transform(self, points: Any) -> np.ndarray:
        """Maps (n, 3) specimen points (mm) through the fit's model."""
        return self._model.apply(_points(points, "transform"))

    def inverse(self) -> "Fit":
        """The inverse map, subject -> specimen (similarity models only)."""
        if self.model != "similarity":
            raise Error(f"the {self.model} model has no closed-form inverse; fit the subject onto the specimen instead")
        inv = self._json["inverse"]
        return Fit(json.dumps({"unit": "mm", "scale": inv["scale"], "rotation": inv["rotation"],
                               "translation": inv["translation"], "error_model": None}))

    def __repr__(self) -> str:
        return f"Fit(model={self.model!r}, scale={self.scale:.6g}, rms={self.rms:.4g} mm)"


def fit(source: Any, target: Any, weights: Any = None, rigid: bool = False, reflection: str = "forbid",
        mirror_plane: str = "x", model: str = "similarity", refine: Optional[str] = None,
        source_mesh: Union[None, PathLike, Mesh] = None, target_mesh: Union[None, PathLike, Mesh] = None,
        names: Optional[Sequence[str]] = None, fle: Optional[float] = None, trim: float = 0.9,
        landmark_weight: float = 0.001) -> Fit:
    """Fits y = s R x + v from ``source`` (specimen) to ``target`` (subject) landmarks, as
    ``osteoscale fit`` does.

    ``source`` and ``target`` are :class:`Landmarks` (matched by name) or (n, 3) arrays in
    the same order (with optional ``names`` and ``weights``). ``reflection`` is "forbid",
    "allow" or "force"; ``model`` is "similarity", "affine", "tps", "tps-surface" or
    "auto"; ``refine="surface"`` with both meshes (paths or :class:`Mesh`) refines the fit
    by the bone surfaces; both meshes without ``refine`` measure the map's error at the
    atlas points (docs/math.md). ``fle`` is a known RMS picking error, mm."""
    if refine not in (None, "surface"):
        raise Error(f"refine must be None or 'surface', not {refine!r}")
    meshes = []
    for mesh, what in ((source_mesh, "source_mesh"), (target_mesh, "target_mesh")):
        if mesh is None or isinstance(mesh, Mesh):
            meshes.append(mesh)
        else:
            meshes.append(read_mesh(_path(mesh, what)))
    source_set = _landmarks(source, "source", names, weights)
    target_set = _landmarks(target, "target", names, None)
    text, summary, warnings = _native.fit(source_set, target_set, rigid, reflection, mirror_plane, model, fle,
                                          refine is not None, meshes[0]._mesh if meshes[0] else None,
                                          meshes[1]._mesh if meshes[1] else None, trim, landmark_weight)
    result = Fit(text, summary, warnings)
    _issue(result.warnings)
    return result


class LeaveOneOut:
    """Leave-one-out cross-validation: per fold (one per landmark with weight > 0, in
    ``names`` order) its ``measured`` and ``predicted`` positions ((n, 3) mm), ``distance``,
    ``predicted_error``, ``predicted_tre``, ``error_ratio``, ``flagged`` and ``degenerate``; the ``summary``
    and the ``fle`` the predicted errors use."""

    def __init__(self, json_text: str) -> None:
        self._text = json_text
        data = json.loads(json_text)
        folds = data["folds"]
        nan = float("nan")

        def column(key: str) -> np.ndarray:
            return np.array([nan if f[key] is None else f[key] for f in folds], dtype=np.float64)

        def points(key: str) -> np.ndarray:
            rows = [[nan if v is None else v for v in (f[key] or [None] * 3)] for f in folds]
            return np.array(rows, dtype=np.float64).reshape(-1, 3)

        self.names: List[str] = [f["name"] for f in folds]
        self.measured = points("measured")
        self.predicted = points("predicted")
        self.distance = column("distance")
        self.predicted_error = column("predicted_error")
        self.predicted_tre = column("predicted_tre")
        self.error_ratio = column("error_ratio")
        self.flagged = np.array([bool(f["flagged"]) for f in folds])
        self.degenerate = np.array([bool(f["degenerate"]) for f in folds])
        self.summary: Dict[str, Any] = data["summary"]
        self.fle: float = nan if data.get("fle") is None else float(data["fle"])
        self.fle_source: str = data.get("fle_source", "")
        self.warnings: List[Warning] = _warnings_of(data.get("warnings", []))

    def to_json(self) -> str:
        """The cross-validation JSON, as ``osteoscale crossval --json`` writes it."""
        return self._text

    def __repr__(self) -> str:
        return f"LeaveOneOut({len(self.names)} folds, median {self.summary['median']['distance']:.4g} mm)"


def leave_one_out(source: Any, target: Any, weights: Any = None, rigid: bool = False, reflection: str = "forbid",
                  mirror_plane: str = "x", model: str = "similarity", names: Optional[Sequence[str]] = None,
                  fle: Optional[float] = None, flag_factor: float = 0.0, flag_min: float = 1.0) -> LeaveOneOut:
    """Leave-one-out cross-validation, as ``osteoscale crossval`` does: each landmark left
    out, predicted from a fit of ``model`` ("similarity", "affine" or "tps") to the others,
    and compared with where it was measured. A flagged or degenerate fold is in its
    ``warnings`` and is issued as an :class:`osteoscale.Warning`."""
    source_set = _landmarks(source, "source", names, weights)
    target_set = _landmarks(target, "target", names, None)
    result = LeaveOneOut(_native.leave_one_out(source_set, target_set, rigid, reflection, mirror_plane, model, fle,
                                               flag_factor, flag_min))
    _issue(result.warnings)
    return result


class ScaledAtlas:
    """The scaled atlas: ``records``, one dict per point (muscle, role, body, frame, mapped,
    specimen, subject, predicted_error, ...), the ``warnings``, and the table as ``csv``
    text and ``json`` text, as ``osteoscale scale`` writes them."""

    def __init__(self, json_text: str, csv_text: str, warnings: Iterable[Any]) -> None:
        self.json: str = json_text
        self.csv: str = csv_text
        self.warnings: List[Warning] = _warnings_of(warnings)
        self.records: List[Dict[str, Any]] = json.loads(json_text)["points"]

    def to_dataframe(self) -> Any:
        """The records as a pandas DataFrame (needs pandas)."""
        try:
            import pandas  # noqa: PLC0415 (optional)
        except ImportError:
            raise Error("to_dataframe needs pandas, which is not installed; use .records") from None
        return pandas.DataFrame.from_records(self.records)

    def __len__(self) -> int:
        return len(self.records)

    def __repr__(self) -> str:
        mapped = sum(1 for r in self.records if r["mapped"])
        return f"ScaledAtlas({len(self.records)} points, {mapped} mapped)"


def _fit_text(value: Any, body: str) -> str:
    if isinstance(value, Fit):
        return value.to_json()
    if isinstance(value, (str, os.PathLike)):
        return Fit.from_json(value).to_json()
    raise Error(f"fits[{body!r}]: expected a Fit, a fit JSON text or its path, got {type(value).__name__}")


def scale_atlas(atlas: Any, fits: Mapping[str, Any], units: Optional[str] = None, keep_unmapped: bool = False,
                only_fitted: bool = False, side_labels: Optional[str] = None,
                attachment_sd: float = 0.0) -> ScaledAtlas:
    """Maps an atlas onto a subject, each point with the fit of its own bone, as
    ``osteoscale scale`` does. ``atlas`` is an attachment CSV or an OpenSim .osim path, or
    a table (a list of dicts, or a pandas DataFrame) with the CSV's columns, in ``units``
    (mm by default). ``fits`` maps each body to a :class:`Fit`, its JSON text or path.
    Each point's ``map_error`` is the error of its bone's map there; ``attachment_sd`` (mm,
    the anatomical spread of attachments between people, 0 by default) is added to it in
    quadrature in ``predicted_error`` (docs/math.md)."""
    if not (isinstance(attachment_sd, (int, float)) and math.isfinite(attachment_sd) and attachment_sd >= 0):
        raise Error(f"attachment_sd: expected a number of mm, 0 or more, not {attachment_sd!r}")
    if not isinstance(fits, Mapping) or not fits:
        raise Error("fits: expected a non-empty mapping of body name to Fit")
    texts = {str(body): _fit_text(value, str(body)) for body, value in fits.items()}
    if isinstance(atlas, (str, os.PathLike)):
        scaled = ScaledAtlas(*_native.scale_atlas(os.fspath(atlas), texts, units, keep_unmapped, only_fitted,
                                                  side_labels, float(attachment_sd)))
        _issue(scaled.warnings)
        return scaled
    rows = atlas.to_dict("records") if hasattr(atlas, "to_dict") else list(atlas)
    if not rows or not all(isinstance(r, Mapping) for r in rows):
        raise Error("atlas: expected a path, or a non-empty table of rows (dicts) with the atlas CSV's columns")
    # The table as CSV text, in memory, for the same parser as a file.
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=list(rows[0].keys()), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    scaled = ScaledAtlas(*_native.scale_atlas_table(text.getvalue(), texts, units, keep_unmapped, only_fitted,
                                                    side_labels, float(attachment_sd)))
    _issue(scaled.warnings)
    return scaled


def _factors(value: Any, body: str) -> List[float]:
    array = np.asarray(value, dtype=float).reshape(-1)
    if array.size == 1:
        array = np.repeat(array, 3)
    if array.size != 3:
        raise Error(f"scale_model: body '{body}' needs one factor or three (x, y, z), not {array.size}")
    return [float(f) for f in array]


def scale_model(model: PathLike, factors: Mapping[str, Any], subject_mass: Optional[float] = None,
                output: Optional[PathLike] = None, inertia: str = "stretch") -> Dict[str, Any]:
    """Scales an OpenSim model body by body as OpenSim's Scale Tool does (docs/opensim.md): each
    body of ``factors`` by one factor or three (x, y, z), with the fibre and tendon slack lengths
    following each muscle's length in the default pose, and the masses ``subject_mass`` kg kept in
    the generic model's distribution (else each by its volume). ``inertia`` is ``"stretch"`` (the
    body's mass distribution stretched with it) or ``"scale-tool"`` (the Scale Tool's cylinder
    under unequal factors, to reproduce its model). Returns ``osim`` (the document),
    ``changes`` (every muscle and body before and after, as ``--changes-json`` writes it) and
    ``summary``; writes ``output`` when given. Muscles that cannot be measured (a WrapTorus)
    are warned about through ``warnings`` with the ``osteoscale.Warning`` category."""
    texts = {str(body): _factors(value, str(body)) for body, value in factors.items()}
    osim, changes, summary, warnings = _native.scale_model(
        _path(model, "scale_model"), texts, None if subject_mass is None else float(subject_mass), str(inertia),
        None if output is None else _path(output, "output"))
    issued = _warnings_of(warnings)
    _issue(issued)
    return {"osim": osim, "changes": json.loads(changes), "summary": summary, "warnings": issued}


def model_lengths(model: PathLike) -> Dict[str, Optional[float]]:
    """Every muscle's musculotendon length in the model's default pose, in metres, by name;
    None for a path that cannot be measured (docs/opensim.md, "Kinematics")."""
    lengths = json.loads(_native.model_lengths(_path(model, "model_lengths")))
    return {m["muscle"]: m["length"] for m in lengths["muscles"]}


def run_study(path: PathLike, output: Optional[PathLike] = None, render: bool = True) -> Dict[str, Any]:
    """Runs a study file, as ``osteoscale run`` does, and returns its ``output`` folder,
    ``summary`` text, ``warnings`` (what may be wrong) and ``notes`` (what was done as the
    study asks, such as a mirror the sides ask for), ``wrote_model``, the ``files`` it wrote (relative), and
    the wall time in seconds of each stage (``timings``: prepare, load, fit, crossval, scale,
    write, wait, render, report, record) and of each image within the render stage (``render_timings``:
    "tibia_r overlay" and so on), as ``run --timings`` prints them."""
    result = _native.run_study(_path(path, "run_study"), None if output is None else _path(output, "output"), render)
    folder = os.fspath(result["output"])
    files = sorted(os.path.relpath(os.path.join(root, name), folder)
                   for root, _, names in os.walk(folder) for name in names)
    result["output"] = folder
    result["files"] = files
    result["warnings"] = _warnings_of(result["warnings"])
    _issue(result["warnings"])
    return result


def batch(template: PathLike, manifest: PathLike, output: PathLike, jobs: int = 1, shard: Tuple[int, int] = (1, 1),
          render: bool = True, force: bool = False) -> List[Dict[str, Any]]:
    """Runs a study template once per manifest row, as ``osteoscale batch`` does (docs/batch.md),
    and returns one ``{subject, status, error, timings, seconds, warnings}`` per subject of the shard:
    status ``done``, ``skipped`` (unchanged since the last run) or ``failed`` (with its error;
    the others go on); ``timings`` maps each stage of a subject run here (prepare, load, fit,
    crossval, scale, write, wait, render, report, record) to its wall time in seconds, and ``seconds``
    is the subject's whole wall time, checks included; ``warnings`` holds, as ``osteoscale.Warning``
    objects, every warning of the subject's fits ("tibia_r: ..."), as cohort.json gives them, for
    a subject run here (they are returned, not issued: the cohort's pages gather them).
    ``shard=(i, n)`` takes every n-th subject from the i-th (1-based). ``output/cohort.csv``,
    ``cohort.json`` and ``cohort.html`` summarise the cohort. Raises Error for a bad template or
    manifest, before anything runs."""
    index, count = shard
    if not (1 <= index <= count):
        raise Error(f"shard {index}/{count} does not exist: shards are 1/n to n/n")
    subjects = _native.batch(_path(template, "template"), _path(manifest, "manifest"), _path(output, "output"),
                             int(jobs), index - 1, count, bool(render), bool(force))
    for subject in subjects:
        subject["warnings"] = _warnings_of(subject["warnings"])
    return subjects


def simulate_cohort(output: PathLike, subjects: int = 20, seed: int = 1, noise: float = 1.0, bow: float = 0.03,
                    specimens: PathLike = "specimens") -> None:
    """Writes a cohort with a known truth, as ``osteoscale simulate cohort`` does: ``manifest.csv``,
    ``template.toml``, ``truth.json`` and ``subjects/`` under ``output``."""
    _native.simulate_cohort(int(subjects), int(seed), float(noise), float(bow), _path(specimens, "specimens"),
                            _path(output, "output"))
