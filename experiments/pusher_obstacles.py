#!/usr/bin/env python3
"""The obstacles a pusher run's agent trained among: read the replay buffer of each run folder's
checkpoint (`checkpoint/agent/replay.safetensors`, the last `sac.buffer_capacity` transitions) and
print one markdown row per run and phase.

The observation holds the 3 obstacles nearest the base (crates/eatc-pusher/src/observation.rs:
offset x, y from the base / 0.5, w / 0.3, h / 0.3, zeros when absent). Columns, over the stored
transitions of each phase (phase flag 0: reach, 1: push):
- the summed area of the 3 nearest obstacles (cm^2) and their mean width and height (cm);
- the nearest range-finder reading (cm);
- the share of transitions with one of them on the object's straight way to the goal (its centre
  within its half diagonal plus 3 cm of the object -> goal segment).

Without a generator (no-eg, SAC) the figures are the task suite's; with one they show where the
generator's proposals have taken the obstacles by the time the agent trains among them.
Needs numpy.

Usage: python3 experiments/pusher_obstacles.py RUN_DIR...
"""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from pusher_replay import load  # noqa: E402

RAYS, NEAR = slice(33, 49), slice(49, 61)
OBJ, GOAL, BASE, PHASE = slice(18, 20), slice(22, 24), slice(0, 2), 24
SCALE, SIZE = 0.5, 0.3


def rows(run):
    o = load(run + "/checkpoint/agent/replay.safetensors")["obs"]
    o = o[np.abs(o).sum(1) > 0]
    near = o[:, NEAR].reshape(-1, 3, 4)
    present = np.abs(near).sum(2) > 0
    w, h = near[:, :, 2] * SIZE, near[:, :, 3] * SIZE
    centre = near[:, :, 0:2] * SCALE + (o[:, BASE] * SCALE)[:, None, :]
    half_diag = 0.5 * np.sqrt(w**2 + h**2)
    obj, goal = o[:, OBJ] * SCALE, o[:, GOAL] * SCALE
    seg = goal - obj
    length2 = np.maximum((seg**2).sum(1), 1e-9)
    t = np.clip(((centre - obj[:, None, :]) * seg[:, None, :]).sum(2) / length2[:, None], 0, 1)
    dist = np.linalg.norm(centre - (obj[:, None, :] + t[:, :, None] * seg[:, None, :]), axis=2)
    on_way = ((dist < half_diag + 0.03) & present).any(1)
    push = o[:, PHASE] > 0.5
    for name, sel in (("reach", ~push), ("push", push)):
        p = present[sel]
        yield (
            f"| {run} | {name} | {sel.sum()} | {1e4 * (w * h)[sel].sum(1).mean():.0f} "
            f"| {100 * w[sel][p].mean():.1f} | {100 * h[sel][p].mean():.1f} "
            f"| {50 * o[sel][:, RAYS].min(1).mean():.1f} | {100 * on_way[sel].mean():.0f} |"
        )


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    print("| run | phase | transitions | area of the 3 nearest (cm²) | width (cm) | height (cm) "
          "| nearest ray (cm) | on the object's way (%) |")
    print("|---|---|---|---|---|---|---|---|")
    for run in sys.argv[1:]:
        for r in rows(run.rstrip("/")):
            print(r)


if __name__ == "__main__":
    main()
