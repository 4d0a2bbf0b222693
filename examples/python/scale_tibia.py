#!/usr/bin/env python3
"""Scales OpenSim gait2392's right-tibia muscle attachments onto the Visible Human Female's
left tibia, from Python: fit (mirror allowed, refined by the two bone surfaces), leave-one-out
cross-validation, the scaled attachments with their predicted errors, and a plot of the
leave-one-out errors when matplotlib is installed.

Run from the project root after README command 1:
    PYTHONPATH=build/python python3 examples/python/scale_tibia.py [--plot out.png]
"""

import argparse
import os
import sys

import osteoscale

SPECIMENS = os.environ.get("OSTEOSCALE_SPECIMENS", "specimens")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plot", help="write the leave-one-out errors as a PNG (needs matplotlib)")
    args = parser.parse_args()

    specimen = osteoscale.read_landmarks(os.path.join(SPECIMENS, "gait2392-right", "tibia_r.landmarks.csv"))
    subject = osteoscale.read_landmarks(os.path.join(SPECIMENS, "vhf-left", "tibia_l.landmarks.csv"))
    fit = osteoscale.fit(specimen, subject, reflection="allow", mirror_plane="z", refine="surface",
                         source_mesh=os.path.join(SPECIMENS, "gait2392-right", "tibia_r.vtp"),
                         target_mesh=os.path.join(SPECIMENS, "vhf-left", "VHF_Left_Bone_Tibia_smooth.stl"),
                         model="auto")
    print(f"fit: s = {fit.scale:.4f}, det R = {fit.determinant:+.0f}, model {fit.model}, "
          f"surface distance {fit.surface['before']['mean']:.2f} -> {fit.surface['after']['mean']:.2f} mm")

    cv = osteoscale.leave_one_out(specimen, subject, reflection="allow", mirror_plane="z")
    print(f"leave-one-out: median {cv.summary['median']['distance']:.2f} mm, FLE {cv.fle:.2f} mm")
    for name, distance, predicted, flagged in zip(cv.names, cv.distance, cv.predicted_error, cv.flagged):
        print(f"  {name:<24} {distance:6.2f} mm (predicted {predicted:5.2f}){'  flagged' if flagged else ''}")

    atlas = os.path.join(SPECIMENS, "gait2392-right", "gait2392_millard2012muscle.osim")
    scaled = osteoscale.scale_atlas(atlas, {"tibia_r": fit}, only_fitted=True)
    mapped = [r for r in scaled.records if r["mapped"]]
    print(f"scaled: {len(mapped)} attachment points mapped onto the subject; e.g.")
    for r in mapped[:3]:
        x, y, z = r["subject"]
        print(f"  {r['muscle']} {r['role']}: ({x:.1f}, {y:.1f}, {z:.1f}) mm +- {r['predicted_error']:.1f} mm")

    if args.plot:
        try:
            import matplotlib
            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
        except ImportError:
            print("matplotlib is not installed: no plot", file=sys.stderr)
            return 0
        positions = range(len(cv.names))
        fig, ax = plt.subplots(figsize=(9, 4))
        ax.bar(positions, cv.distance, color=["tab:red" if f else "tab:blue" for f in cv.flagged],
               label="leave-one-out distance")
        ax.plot(positions, cv.predicted_error, "kD", label="predicted error")
        ax.set_xticks(list(positions), cv.names, rotation=30, ha="right")
        ax.set_ylabel("mm")
        ax.legend()
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
