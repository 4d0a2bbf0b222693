#!/usr/bin/python3
"""Compares two folders written by scripts/bundled-outputs.sh, file by file and byte by byte.

What may differ between two builds of the same behaviour is masked first: the version
string (every output records it), and in run.json the stage timings, the host and the
run's date; the report's table of stage timings; the output folder's own path. Everything else, images included, must be identical. Exit status 1 lists
each file that differs, is missing or is extra.
    python3 scripts/compare-outputs.py BEFORE AFTER"""
import json, os, re, sys

VOLATILE_RUN_KEYS = {"timings", "host", "started", "finished", "version", "command"}

# The stages of `run`, whose wall times its report tabulates.
STAGES = rb"prepare|load|fit|crossval|scale|write|wait|render|report|record"


def masked_json(value, key=None):
    if isinstance(value, dict):
        masked = {k: ("<masked>" if k in VOLATILE_RUN_KEYS else masked_json(v, k)) for k, v in value.items()}
        # An output's SHA-256 follows its bytes, which are compared on their own, masked.
        if key == "outputs" and "sha256" in masked:
            masked["sha256"] = "<compared as a file>"
        return masked
    if isinstance(value, list):
        return [masked_json(v, key) for v in value]
    return value


def normalised(path, root):
    data = open(path, "rb").read().replace(root.encode(), b"<root>")
    if os.path.basename(path) == "run.json":
        return json.dumps(masked_json(json.loads(data)), sort_keys=True).encode()
    # The report's table of stage timings, in Markdown and in HTML.
    data = re.sub(rb"(\| (?:" + STAGES + rb") \| )\d+\.\d+( \|)", rb"\1<seconds>\2", data)
    data = re.sub(rb"(<tr><td>(?:" + STAGES + rb")</td><td>)\d+\.\d+(</td></tr>)", rb"\1<seconds>\2", data)
    # The version string, "osteoscale 0.3.0 (g1234abc-dirty)" or the like, and a date
    # beside it in report footers, differ from build to build and day to day.
    data = re.sub(rb"osteoscale \d+\.\d+\.\d+[^\"<\n,]*", b"osteoscale <version>", data)
    data = re.sub(rb'"version": "[^"]*"', b'"version": "<version>"', data)
    data = re.sub(rb"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d(\.\d+)?Z?", b"<time>", data)
    return data


def files(root):
    found = set()
    for folder, _, names in os.walk(root):
        for name in names:
            found.add(os.path.relpath(os.path.join(folder, name), root))
    return found


def main(before, after):
    a, b = files(before), files(after)
    problems = [f"only in {before}: {p}" for p in sorted(a - b)] + [f"only in {after}: {p}" for p in sorted(b - a)]
    for p in sorted(a & b):
        if normalised(os.path.join(before, p), before) != normalised(os.path.join(after, p), after):
            problems.append(f"differs: {p}")
    for line in problems:
        print(line)
    print(f"compared {len(a & b)} files: {len(problems)} difference(s)")
    return 1 if problems else 0


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    sys.exit(main(sys.argv[1], sys.argv[2]))
