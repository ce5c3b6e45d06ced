#!/usr/bin/env python3
"""Where pusher test episodes stall after the key step.

For each run folder (with a checkpoint), traces its test episodes on the
held-out environments (`eatc render RUN --episode N --out eN.jsonl`, one JSON
object per frame: docs/RUNS.md "Recording a test episode") and reports, over
the episodes that reached the pushing side (the key step):

- when the key step came and how far the object then was from the goal;
- the object's mean speed toward the goal after it (mm per step; the base
  moves at most 2.5 mm per step);
- the share of 50-step windows after the key step in which the object came
  less than 5 mm closer to the goal ("stalled"), and in those windows where
  the end effector was (in contact with the object: < 4.5 cm from its
  centre; near: < 10 cm; far), how fast the base and the joints moved (mean
  fraction of their maximum speed) and whether the end effector was behind
  the object (cosine of end effector -> object against object -> goal; -1 is
  straight behind).

Observation indices are the pusher's (crates/eatc-pusher/src/observation.rs).

Usage:
  python3 experiments/pusher_stalls.py RUN... [--eatc target/release/eatc]
      [--episodes 30] [--traces DIR]
Traces are written to DIR/<run path with / replaced by _>/ and reused when
present.
"""

import argparse
import glob
import json
import math
import os
import statistics as st
import subprocess

# crates/eatc-pusher/src/observation.rs
BASE_VEL = slice(2, 4)
JOINT_VEL = slice(12, 16)
EE_TO_OBJECT = 25
OBJECT_TO_GOAL = 27
POSITION_SCALE = 0.5
WINDOW = 50
STALL_M = 0.005
CONTACT_M = 0.045
NEAR_M = 0.10


def trace_run(eatc, run, episodes, out):
    os.makedirs(out, exist_ok=True)
    for e in range(episodes):
        f = os.path.join(out, f"e{e}.jsonl")
        if not os.path.exists(f):
            subprocess.run(
                [eatc, "render", run, "--episode", str(e), "--out", f],
                check=True,
                stdout=subprocess.DEVNULL,
            )
    return sorted(
        glob.glob(os.path.join(out, "e*.jsonl")),
        key=lambda f: int(os.path.basename(f)[1:-6]),
    )


def norm(v):
    return math.hypot(v[0], v[1])


def behind_cos(obs):
    """cos of (end effector -> object) against (object -> goal): -1 behind."""
    oe = (-obs[EE_TO_OBJECT], -obs[EE_TO_OBJECT + 1])  # object -> end effector
    og = (obs[OBJECT_TO_GOAL], obs[OBJECT_TO_GOAL + 1])
    return (oe[0] * og[0] + oe[1] * og[1]) / (norm(oe) * norm(og) + 1e-9)


def analyse(files):
    n = len(files)
    succ = 0
    keyed = []
    windows = stalled = 0
    where = {"contact": 0, "near": 0, "far": 0}
    base, joints, behind = [], [], []
    for f in files:
        rows = [json.loads(line) for line in open(f)]
        solved = rows[-1]["env_phase"] >= 2
        succ += solved
        first = next((r for r in rows if r["env_phase"] >= 1), None)
        if first is None:
            continue
        d0 = first["target_distance"]
        d1 = 0.0 if solved else rows[-1]["target_distance"]
        steps = rows[-1]["step"] - first["step"]
        keyed.append((first["step"], d0, 1000 * (d0 - d1) / max(steps, 1)))
        post = [r for r in rows if r["env_phase"] == 1]
        for i in range(0, len(post) - WINDOW, WINDOW):
            windows += 1
            w = post[i : i + WINDOW]
            if w[0]["target_distance"] - w[-1]["target_distance"] >= STALL_M:
                continue
            stalled += 1
            eo = st.mean(norm(r["obs"][EE_TO_OBJECT : EE_TO_OBJECT + 2]) for r in w)
            eo *= POSITION_SCALE
            where["contact" if eo < CONTACT_M else "near" if eo < NEAR_M else "far"] += 1
            base.append(st.mean(norm(r["obs"][BASE_VEL]) for r in w))
            joints.append(st.mean(sum(abs(x) for x in r["obs"][JOINT_VEL]) / 4 for r in w))
            behind.append(st.mean(behind_cos(r["obs"]) for r in w))
    return n, succ, keyed, windows, stalled, where, base, joints, behind


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--eatc", default="target/release/eatc")
    ap.add_argument("--episodes", type=int, default=30)
    ap.add_argument("--traces", default="runs/traces")
    a = ap.parse_args()
    print(
        "| run | solved | key steps | key step at (median step) | object to goal then (m) "
        "| object speed after it (mm/step) | stalled windows | of those: contact / near / far "
        "| base speed in stalls | joint speed in stalls | behind (cos) in stalls |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for run in a.runs:
        out = os.path.join(a.traces, run.strip("/").replace("/", "_"))
        files = trace_run(a.eatc, run, a.episodes, out)
        n, succ, keyed, windows, stalled, where, base, joints, behind = analyse(files)
        med = lambda xs, fmt: fmt.format(st.median(xs)) if xs else "-"
        print(
            f"| {run} | {succ}/{n} | {len(keyed)}/{n} "
            f"| {med([k[0] for k in keyed], '{:.0f}')} "
            f"| {med([k[1] for k in keyed], '{:.2f}')} "
            f"| {med([k[2] for k in keyed], '{:.2f}')} "
            f"| {100 * stalled / max(windows, 1):.0f} % of {windows} "
            f"| {where['contact']} / {where['near']} / {where['far']} "
            f"| {med(base, '{:.2f}')} | {med(joints, '{:.2f}')} | {med(behind, '{:.2f}')} |"
        )


if __name__ == "__main__":
    main()
