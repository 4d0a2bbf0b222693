#!/usr/bin/env python3
"""A model checked by OpenSim itself (docs/opensim.md, "Checked by OpenSim itself").

Runs in OpenSim's own environment, which scripts/install-opensim.sh makes:

    .venv-opensim/bin/python scripts/opensim_check.py MODEL.osim [MODEL.osim ...]
        [--osteoscale build/app/osteoscale] [--json OUT] [--poses 7] [--sweep-steps 60]

For each model it:
  * loads it with opensim.Model and initialises its system;
  * lists the geometry files OpenSim cannot find;
  * prints it back and loads that copy again, keeping its document version;
  * measures every muscle's length and moment arms with OpenSim (getLength,
    computeMomentArm) in the default pose and in poses spread over the coordinates'
    ranges, against `osteoscale model lengths --pose ... --moment-arms ...`;
  * sweeps each unlocked coordinate over its range and names every muscle whose length
    jumps between neighbouring samples (a wrap switching sides, a point crossing a bone).

It prints a table per model and, with --json, writes every figure. Exit 0 when OpenSim
loads every model and each check holds its bound; 1 when one does not; 2 for usage.
OpenSim is never imported by osteoscale itself: this script only calls its command line.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional

import opensim as osim

# OpenSim's default log file is opened in the folder of the first model it loads: the
# checker would write into its input's folder. Its findings are in the report instead.
osim.Logger.removeFileSink()

# Bounds on the difference between OpenSim's answer and osteoscale's, metres, as measured
# on the bundled models and on tests/opensim/wrap_models.py (docs/opensim.md, "Checked by
# OpenSim itself"). A path that wraps nothing, or wraps a sphere, is the same exact path in
# both: round-off. OpenSim finds a cylinder's tangent points by sliding them to within a
# degree, approximates an ellipsoid's geodesic (osteoscale computes the shortest path), and
# its torus is the same construction solved another way.
LENGTH_BOUND = {"none": 1e-9, "WrapSphere": 1e-9, "WrapTorus": 1e-6, "WrapCylinder": 5e-5, "WrapEllipsoid": 5e-5}
# Moment arms are -dL/dq: osteoscale's by a central difference of its exact lengths
# (2e-9 m), OpenSim's from the path's generalized force. Over an ellipsoid OpenSim's own
# computeMomentArm differs from the derivative of its own getLength by up to 1.2 mm.
MOMENT_ARM_BOUND = {"none": 1e-8, "WrapSphere": 1e-8, "WrapTorus": 1e-5, "WrapCylinder": 1e-4, "WrapEllipsoid": 2e-3}
# A length jumps where one step of a sweep changes it by more than this many times the
# median step of that sweep, and by more than JUMP_FLOOR metres.
JUMP_FACTOR = 8.0
JUMP_FLOOR = 0.002


@dataclass
class Loaded:
    model: osim.Model
    state: osim.State
    log: str
    missing_geometry: List[str]
    version: int


def document_version(path: Path) -> int:
    match = re.search(rb'<OpenSimDocument\s+Version="(\d+)"', path.read_bytes()[:4096])
    return int(match.group(1)) if match else 0


def load(path: Path) -> Loaded:
    """Loads and initialises @p path, keeping what OpenSim logged while it did."""
    sink = osim.StringLogSink()
    osim.Logger.addSink(sink)
    level = osim.Logger.getLevelString()
    osim.Logger.setLevelString("warn")  # a missing mesh is a warning
    try:
        model = osim.Model(str(path))
        state = model.initSystem()
    finally:
        osim.Logger.setLevelString(level)
        osim.Logger.removeSink(sink)
    log = sink.getString()
    missing = sorted(set(re.findall(r"Couldn't find file '([^']+)'", log)))
    return Loaded(model, state, log, missing, document_version(path))


def reload_printed(loaded: Loaded, path: Path, scratch: Path) -> Dict[str, object]:
    """Prints the model back, as OpenSim writes it, and loads that copy."""
    copy = scratch / f"printed_{path.name}"
    shutil.copy2(path, scratch / path.name)  # OpenSim resolves meshes beside the file
    loaded.model.printToXML(str(copy))
    again = osim.Model(str(copy))
    again.initSystem()
    return {"reloaded": True, "muscles_again": again.getMuscles().getSize()}


def coordinates(model: osim.Model) -> List[osim.Coordinate]:
    cs = model.getCoordinateSet()
    return [cs.get(i) for i in range(cs.getSize())]


def poses(model: osim.Model, count: int) -> List[Dict[str, float]]:
    """The default pose (empty) and @p count poses spread over the unlocked coordinates'
    ranges, each coordinate at another fraction of the middle 80 % of its range, in
    OpenSim's GUI units (degrees, metres)."""
    result: List[Dict[str, float]] = [{}]
    movable = [c for c in coordinates(model) if not c.getDefaultLocked() and c.getRangeMax() > c.getRangeMin()]
    for k in range(count):
        pose = {}
        for j, c in enumerate(movable):
            fraction = 0.1 + 0.8 * (((k + 3 * j) % count) + 0.5) / count
            value = c.getRangeMin() + fraction * (c.getRangeMax() - c.getRangeMin())
            pose[c.getName()] = math.degrees(value) if c.getMotionType() == 1 else value
        result.append(pose)
    return result


def set_pose(loaded: Loaded, pose: Dict[str, float]) -> None:
    for c in coordinates(loaded.model):
        value = c.getDefaultValue()
        if c.getName() in pose:
            value = math.radians(pose[c.getName()]) if c.getMotionType() == 1 else pose[c.getName()]
        c.setValue(loaded.state, value, False)
    loaded.model.realizePosition(loaded.state)


def moment_arm_coordinates(model: osim.Model) -> List[str]:
    """The unlocked coordinates of joints between two bodies (a muscle crosses none of the
    joints to ground)."""
    names = []
    for c in coordinates(model):
        parent = c.getJoint().getParentFrame().findBaseFrame().getName()
        if not c.getDefaultLocked() and parent != "ground":
            names.append(c.getName())
    return names


def opensim_measure(loaded: Loaded, pose: Dict[str, float], arm_coordinates: List[str]) -> Dict[str, Dict]:
    """Every muscle's length and moment arms, as OpenSim computes them, in @p pose."""
    set_pose(loaded, pose)
    muscles = loaded.model.getMuscles()
    cs = loaded.model.getCoordinateSet()
    result = {}
    for i in range(muscles.getSize()):
        muscle = muscles.get(i)
        arms = {name: muscle.computeMomentArm(loaded.state, cs.get(name)) for name in arm_coordinates}
        result[muscle.getName()] = {"length": muscle.getLength(loaded.state), "moment_arms": arms}
    return result


def osteoscale_measure(exe: str, path: Path, pose: Dict[str, float], arm_coordinates: List[str],
                       scratch: Path) -> Dict[str, Dict]:
    """The same from `osteoscale model lengths`, as a user runs it."""
    out = scratch / "lengths.json"
    command = [exe, "model", "lengths", str(path), "--json", str(out)]
    for name, value in pose.items():
        command += ["--pose", f"{name}={value!r}"]
    for name in arm_coordinates:
        command += ["--moment-arms", name]
    done = subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"osteoscale model lengths {path} failed ({done.returncode}): {done.stderr.strip()}")
    document = json.loads(out.read_text())
    return {m["muscle"]: m for m in document["muscles"]}


def wrap_types(model: osim.Model) -> Dict[str, str]:
    return {c.getName(): c.getConcreteClassName() for c in model.getComponentsList()
            if c.getConcreteClassName().startswith("Wrap")}


def path_class(wrapped: List[str], types: Dict[str, str]) -> str:
    """The wrap type whose bound a path takes: "none", or the loosest of those it wraps over."""
    classes = {types.get(name, "WrapEllipsoid") for name in wrapped}
    if not classes:
        return "none"
    return max(classes, key=lambda c: LENGTH_BOUND.get(c, 1e-4))


@dataclass
class Agreement:
    """The largest differences per path class, with the muscle and pose where each is."""
    worst: Dict[str, Dict] = field(default_factory=dict)
    failures: List[str] = field(default_factory=list)
    compared: int = 0

    def add(self, kind: str, what: str, difference: float, bound: float, where: str) -> None:
        key = f"{what} {kind}"
        if key not in self.worst or difference > self.worst[key]["difference"]:
            self.worst[key] = {"difference": difference, "bound": bound, "where": where}
        if not difference <= bound:
            self.failures.append(f"{where}: {what} differs by {difference:.3g} m (bound {bound:g}, {kind})")
        self.compared += 1


def compare_pose(agreement: Agreement, ours: Dict[str, Dict], theirs: Dict[str, Dict], types: Dict[str, str],
                 pose_name: str) -> None:
    for muscle, opensim_values in theirs.items():
        mine = ours.get(muscle)
        if mine is None or mine["length"] is None:
            agreement.failures.append(f"{pose_name}: osteoscale has no length for muscle '{muscle}'")
            continue
        kind = path_class(mine["wrapped"], types)
        where = f"{muscle} in {pose_name}"
        agreement.add(kind, "length", abs(mine["length"] - opensim_values["length"]), LENGTH_BOUND.get(kind, 1e-4), where)
        for coordinate, arm in opensim_values["moment_arms"].items():
            mine_arm = mine.get("moment_arms", {}).get(coordinate)
            difference = math.inf if mine_arm is None else abs(mine_arm - arm)
            agreement.add(kind, "moment arm", difference, MOMENT_ARM_BOUND.get(kind, 2e-3), f"{where} about {coordinate}")


def sweep_jumps(loaded: Loaded, steps: int) -> List[Dict]:
    """Each unlocked coordinate swept over its range, the others at their defaults: every
    muscle whose length jumps between neighbouring samples."""
    jumps = []
    muscles = loaded.model.getMuscles()
    for c in coordinates(loaded.model):
        if c.getDefaultLocked() or not (c.getRangeMax() > c.getRangeMin()):
            continue
        values = [c.getRangeMin() + (c.getRangeMax() - c.getRangeMin()) * k / steps for k in range(steps + 1)]
        lengths = []
        for value in values:
            set_pose(loaded, {})
            c.setValue(loaded.state, value, False)
            loaded.model.realizePosition(loaded.state)
            lengths.append([muscles.get(i).getLength(loaded.state) for i in range(muscles.getSize())])
        for i in range(muscles.getSize()):
            jumps += jumps_of(muscles.get(i).getName(), c, values, [row[i] for row in lengths])
    set_pose(loaded, {})
    return jumps


def jumps_of(muscle: str, c: osim.Coordinate, values: List[float], lengths: List[float]) -> List[Dict]:
    steps = [abs(b - a) for a, b in zip(lengths, lengths[1:])]
    typical = sorted(steps)[len(steps) // 2]
    found = []
    for k, step in enumerate(steps):
        if step > JUMP_FLOOR and step > JUMP_FACTOR * typical:
            at = [values[k], values[k + 1]]
            if c.getMotionType() == 1:
                at = [math.degrees(v) for v in at]
            found.append({"muscle": muscle, "coordinate": c.getName(), "between": at, "step": step,
                          "median_step": typical})
    return found


def check_model(path: Path, exe: Optional[str], pose_count: int, sweep_steps: int) -> Dict:
    """Every check of one model; "problems" lists what failed."""
    report: Dict = {"model": str(path), "opensim": osim.GetVersion(), "problems": []}
    try:
        loaded = load(path)
    except Exception as error:  # OpenSim's refusal, whatever its type, is the finding
        report["problems"].append(f"OpenSim cannot load it: {error}")
        return report
    model = loaded.model
    report.update({"loads": True, "document_version": loaded.version, "muscles": model.getMuscles().getSize(),
                   "missing_geometry": loaded.missing_geometry})
    if loaded.missing_geometry:
        report["problems"].append(f"{len(loaded.missing_geometry)} geometry file(s) not found: "
                                  + ", ".join(loaded.missing_geometry[:8]))
    with tempfile.TemporaryDirectory() as scratch_name:
        scratch = Path(scratch_name)
        try:
            report["printed"] = reload_printed(loaded, path, scratch)
        except Exception as error:
            report["problems"].append(f"printed back by OpenSim, it does not load again: {error}")
        if exe:
            report["agreement"] = agreement_with_osteoscale(loaded, path, exe, pose_count, scratch)
            report["problems"] += report["agreement"].pop("failures")
    report["jumps"] = sweep_jumps(loaded, sweep_steps)
    return report


def agreement_with_osteoscale(loaded: Loaded, path: Path, exe: str, pose_count: int, scratch: Path) -> Dict:
    arm_coordinates = moment_arm_coordinates(loaded.model)
    types = wrap_types(loaded.model)
    agreement = Agreement()
    all_poses = poses(loaded.model, pose_count)
    for k, pose in enumerate(all_poses):
        name = "the default pose" if not pose else f"pose {k}"
        theirs = opensim_measure(loaded, pose, arm_coordinates)
        ours = osteoscale_measure(exe, path, pose, arm_coordinates, scratch)
        compare_pose(agreement, ours, theirs, types, name)
    set_pose(loaded, {})
    return {"poses": all_poses, "moment_arm_coordinates": arm_coordinates, "compared": agreement.compared,
            "worst": agreement.worst, "failures": agreement.failures[:50]}


def format_report(report: Dict) -> str:
    lines = [f"{report['model']}: OpenSim {report['opensim']}"]
    if not report.get("loads"):
        return "\n".join(lines + [f"  REFUSED: {p}" for p in report["problems"]])
    lines.append(f"  loads and initialises: {report['muscles']} muscles, document version {report['document_version']}, "
                 f"{len(report['missing_geometry'])} geometry file(s) not found")
    if "printed" in report:
        lines.append("  printed back by OpenSim, it loads again")
    agreement = report.get("agreement")
    if agreement:
        lines.append(f"  against osteoscale model lengths, {len(agreement['poses'])} poses, "
                     f"{len(agreement['moment_arm_coordinates'])} moment-arm coordinates, {agreement['compared']} values:")
        lines.append(f"    {'quantity, path':<28} {'largest |difference|':>20} {'bound':>8}  where")
        for key, worst in sorted(agreement["worst"].items()):
            lines.append(f"    {key:<28} {worst['difference']:>18.3g} m {worst['bound']:>8.0e}  {worst['where']}")
    jumps = report.get("jumps", [])
    lines.append(f"  length jumps over a coordinate's range: {len(jumps) or 'none'}")
    for jump in jumps[:20]:
        lines.append(f"    {jump['muscle']} over {jump['coordinate']} between {jump['between'][0]:.4g} and "
                     f"{jump['between'][1]:.4g}: {1000 * jump['step']:.1f} mm in one step "
                     f"(median step {1000 * jump['median_step']:.2f} mm)")
    lines += [f"  PROBLEM: {p}" for p in report["problems"][:20]]
    lines.append("  ok" if not report["problems"] else f"  {len(report['problems'])} problem(s)")
    return "\n".join(lines)


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("models", nargs="+", type=Path, metavar="MODEL.osim")
    parser.add_argument("--osteoscale", default=os.environ.get("OSTEOSCALE_EXE") or shutil.which("osteoscale"),
                        help="the osteoscale executable whose lengths are compared (default: $OSTEOSCALE_EXE, PATH)")
    parser.add_argument("--json", type=Path, help="write every figure as JSON")
    parser.add_argument("--poses", type=int, default=7, help="poses besides the default one (default 7)")
    parser.add_argument("--sweep-steps", type=int, default=60, help="samples of each coordinate's sweep (default 60)")
    args = parser.parse_args(argv)
    for path in args.models:
        if not path.is_file():
            parser.error(f"{path}: no such file")
    osim.Logger.setLevelString("error")  # the findings are in the report, not on the console
    reports = [check_model(path.resolve(), args.osteoscale, args.poses, args.sweep_steps) for path in args.models]
    print("\n".join(format_report(r) for r in reports))
    if not args.osteoscale:
        print("osteoscale was not found (--osteoscale): lengths were not compared")
    if args.json:
        args.json.write_text(json.dumps({"models": reports}, indent=2) + "\n")
    return 0 if all(not r["problems"] for r in reports) else 1


if __name__ == "__main__":
    sys.exit(main())
