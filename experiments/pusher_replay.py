#!/usr/bin/env python3
"""What a pusher run's agent trained on in its push phase: read the replay buffer of each run
folder's checkpoint (`checkpoint/agent/replay.safetensors`, the last `sac.buffer_capacity`
transitions) and print one markdown row per run.

Columns, over the stored push-phase (phase flag 1) transitions, split by whether the agent's goal
slot held the final goal (flat methods: always) or an interior sub-goal of the tree:
- share of the push-phase transitions pursuing an interior sub-goal;
- angle between object -> pursued sub-goal and object -> final goal (median, share above 30 deg):
  how far a sub-goal's push turns away from the push the observation describes when it shows the
  final goal;
- object displacement per step (mean, mm) and the share of steps with the end effector within
  4 cm of the object's centre (in contact or about to be);
- the median cosine of the end effector's bearing from the object with the direction straight
  behind it for the pursued goal (1 = straight behind, on the pushing side).

The observation layout is the pusher's (crates/eatc-pusher/src/observation.rs) with the
trainer's shared goal slot appended (goal, goal - achieved; crates/eatc-core/src/trainer/mod.rs,
`InputLayout`). Needs numpy.

Usage: python3 experiments/pusher_replay.py RUN_DIR...
"""
import json
import struct
import sys

import numpy as np

SCALE = 0.5  # observation positions are divided by the map's half side
EE, OBJ, GOAL, PHASE = slice(16, 18), slice(18, 20), slice(22, 24), 24
# the goal slot follows the 61 observation values of the default 16 rays; the input is 65
# values wide, 66 with `trainer.target_flag`
SLOT = slice(61, 63)


def check_width(o, run):
    if o.shape[1] not in (65, 66):
        sys.exit(f"{run}: input of {o.shape[1]} values; this script reads the 16-ray layout")


def load(path):
    with open(path, "rb") as f:
        data = f.read()
    n = struct.unpack("<Q", data[:8])[0]
    header = json.loads(data[8 : 8 + n])
    base = 8 + n
    out = {}
    for k, v in header.items():
        if k == "__metadata__":
            continue
        a, b = v["data_offsets"]
        out[k] = np.frombuffer(data[base + a : base + b], dtype=np.float32).reshape(v["shape"])
    return out


def unit(v):
    return v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-9)


def final_goal(o, push):
    """The final goal of each stored transition, and whether it is known. Reaching (phase 0)
    always observes it; a push-phase transition takes it from the last reaching transition
    stored before it (the buffer holds transitions in the order they were taken, so this is the
    same episode's; with `observe_pursued_goal` the push phase's observation shows the pursued
    sub-goal instead). Push transitions before the buffer's first reaching one keep their own
    observed goal and are marked unknown."""
    final = o[:, GOAL] * SCALE
    last = np.maximum.accumulate(np.where(~push, np.arange(len(push)), -1))
    final = np.where((last >= 0)[:, None], final[np.maximum(last, 0)], final)
    return final, last >= 0


def subtask_starts(o, term):
    """Whether each stored transition starts a sub-task: it continues its predecessor's when
    the goal slot is unchanged and the predecessor did not end it."""
    same_goal = np.linalg.norm(o[1:, SLOT] - o[:-1, SLOT], axis=1) < 1e-6
    first = np.ones(len(o), bool)
    first[1:] = ~(same_goal & ~term[:-1])
    return first


def row(run):
    d = load(f"{run}/checkpoint/agent/replay.safetensors")
    o, no = d["obs"], d["next_obs"]
    check_width(o, run)
    slot = o[:, SLOT]  # the shared goal slot: goal, then goal - achieved
    ee, obj = o[:, EE] * SCALE, o[:, OBJ] * SCALE
    push = o[:, PHASE] > 0.5
    final, _ = final_goal(o, push)
    interior = push & (np.linalg.norm(slot - final, axis=1) > 1e-4)
    step = np.linalg.norm(no[:, OBJ] * SCALE - obj, axis=1)
    angle = np.degrees(
        np.arccos(np.clip((unit(slot - obj) * unit(final - obj)).sum(1), -1.0, 1.0))
    )
    rel = ee - obj
    behind = -(unit(rel) * unit(slot - obj)).sum(1)
    near = np.linalg.norm(rel, axis=1) < 0.04

    def cells(m):
        # a few hundred rows at the buffer's wrap point may take the wrong episode's goal
        if m.sum() < 1000:
            return ["-"] * 5
        return [
            f"{np.median(angle[m]):.1f}",
            f"{(angle[m] > 30).mean():.2f}",
            f"{1000 * step[m].mean():.2f}",
            f"{near[m].mean():.2f}",
            f"{np.median(behind[m]):.2f}",
        ]

    target = push & ~interior
    return (
        [run, str(int(push.sum())), f"{interior[push].mean():.2f}"]
        + cells(interior)[:2]
        + cells(interior)[2:]
        + cells(target)[2:]
    )


def main(runs):
    head = [
        "run",
        "push-phase transitions",
        "interior share",
        "angle to final goal (median deg)",
        "angle > 30 deg",
        "object mm/step (interior)",
        "near object (interior)",
        "behind cos (interior)",
        "object mm/step (final goal)",
        "near object (final goal)",
        "behind cos (final goal)",
    ]
    print_table(head, (row(r) for r in runs))


def print_table(head, rows):
    """Print a markdown table: the header `head`, then one line per row of cells."""
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for cells in rows:
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
