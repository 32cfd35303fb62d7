#!/usr/bin/env python3
"""Compares two runs' decisions step by step: two summaries (`vantage run --summary`) or two
batches (`vantage eval --json`, matched by scene, policy and seed). Per observation the robot
pose, the action and every hypothesis (class, pose, probability); then the decision. A
command's expected gain and confidence are compared as f32 — the precision the wire carries
them at. Exit 1 when any run differs.

    python3 scripts/same_decisions.py A.json B.json
"""
import json
import struct
import sys


def f32(x):
    return struct.unpack("f", struct.pack("f", x))[0]


def decisions(run):
    steps = []
    for st in run["steps"]:
        action = dict(st["action"])
        if "expected_gain" in action:
            action["expected_gain"] = f32(action["expected_gain"])
        hyps = [(h["class"], h["x"], h["y"], h["yaw"], h["p"]) for h in st["hypotheses"]]
        steps.append((st["robot"]["theta"], st["robot"]["torso"], sorted(action.items()), hyps))
    d = run.get("decision")
    decided = None if d is None else (d["class"], d["x"], d["y"], d["yaw"], f32(d["confidence"]))
    return run["outcome"], decided, steps


def runs(path):
    with open(path) as f:
        data = json.load(f)
    # vantage eval --json: {"runs": [...], ...}; older builds wrote the array alone.
    if isinstance(data, dict) and "runs" in data:
        data = data["runs"]
    data = data if isinstance(data, list) else [data]
    return {(r["scene"], r["policy"], r["seed"]): r for r in data}


def main(a_path, b_path):
    a, b = runs(a_path), runs(b_path)
    differ = [k for k in a if k not in b or decisions(a[k]) != decisions(b[k])]
    for k in differ:
        print("differs:", *k)
    print(f"{len(a) - len(differ)} of {len(a)} runs decide the same")
    return 1 if differ or len(a) != len(b) else 0


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    sys.exit(main(sys.argv[1], sys.argv[2]))
