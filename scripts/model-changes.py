#!/usr/bin/env python3
"""The largest fibre-length changes of a scaled OpenSim model, from its model/changes.json
(written by `osteoscale run`, or `osteoscale scale ... --changes-json`), as a Markdown table.

    python3 scripts/model-changes.py out/study-b/model/changes.json [N]
"""
import json
import sys


def main() -> None:
    changes = json.load(open(sys.argv[1]))
    count = int(sys.argv[2]) if len(sys.argv) > 2 else 8
    scaled = [m for m in changes["muscles"] if m["scaled"] and m.get("optimal_fiber_length")]
    scaled.sort(key=lambda m: -abs(m["optimal_fiber_length"][1] / m["optimal_fiber_length"][0] - 1.0))
    print("| muscle | fibre length, mm | tendon slack length, mm | change |")
    print("|---|---|---|---|")
    for m in scaled[:count]:
        fibre, tendon = m["optimal_fiber_length"], m["tendon_slack_length"]
        print(f"| {m['muscle']} | {1000 * fibre[0]:.1f} → {1000 * fibre[1]:.1f} | "
              f"{1000 * tendon[0]:.1f} → {1000 * tendon[1]:.1f} | {100 * (fibre[1] / fibre[0] - 1):+.1f} % |")
    print(f"\n{len(scaled)} of {len(changes['muscles'])} muscles rescaled; model mass "
          f"{changes['model_mass'][0]:.2f} → {changes['model_mass'][1]:.2f} kg")


if __name__ == "__main__":
    main()
