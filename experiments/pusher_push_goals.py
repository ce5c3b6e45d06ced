#!/usr/bin/env python3
"""How a pusher run's agent pushed toward the final goal and toward interior goals in training:
read each run folder's replay buffer (`checkpoint/agent/replay.safetensors`, the last
`sac.buffer_capacity` transitions in the order they were taken) and print one markdown row per
run and kind of push goal.

The stored push-phase (phase flag 1) transitions are cut into sub-tasks (a new sub-task starts
where the goal slot changes or the previous transition ended its sub-task) and split by the goal
in the slot: the final goal (a phase target; the final goal is read from the last reaching
transition before, whose observation always describes it) or an interior goal (a sub-goal of the
planner's tree or a REACH midpoint); an episode that completes its key step on its first step
has no reaching transition of its own and is read as pursuing an interior goal (about one
sub-task in a flat run's buffer). Columns, per kind:
- sub-tasks, and the share reached (ended as a terminal within the goal tolerance);
- the object's median distance to the goal when the sub-task started;
- how far the object came closer to the goal in the sub-task's first 50 steps (mean, cm);
- over all its transitions, the share with the end effector within 4 cm of the object's centre
  (in contact or about to be) and the object's mean displacement toward the goal per step (mm).

Layouts as in experiments/pusher_replay.py. Needs numpy.

Usage: python3 experiments/pusher_push_goals.py RUN_DIR...
"""
import sys

import numpy as np

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from pusher_replay import (  # noqa: E402
    EE,
    OBJ,
    PHASE,
    SCALE,
    SLOT,
    check_width,
    final_goal,
    load,
    print_table,
    subtask_starts,
)


def rows(run):
    d = load(f"{run}/checkpoint/agent/replay.safetensors")
    o, no, term = d["obs"], d["next_obs"], d["terminated"][:, 0] > 0.5
    check_width(o, run)
    push = o[:, PHASE] > 0.5
    slot = o[:, SLOT]
    ee, obj, next_obj = o[:, EE] * SCALE, o[:, OBJ] * SCALE, no[:, OBJ] * SCALE
    # the buffer's first push transitions may belong to an episode whose reaching was overwritten:
    # their final goal is unknown and they are left out
    final, known = final_goal(o, push)
    target = np.linalg.norm(slot - final, axis=1) < 1e-4
    begins = np.flatnonzero(subtask_starts(o, term))
    ends = np.r_[begins[1:], len(o)]
    u = slot - obj
    u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-9)
    toward = ((next_obj - obj) * u).sum(1)
    contact = np.linalg.norm(ee - obj, axis=1) < 0.04
    out = []
    for name, kind in (("final goal", True), ("interior goal", False)):
        subtasks = [
            (a, b) for a, b in zip(begins, ends) if push[a] and known[a] and target[a] == kind
        ]
        steps = push & known & (target == kind)
        if not subtasks:
            out.append([run, name, "0", "—", "—", "—", "—", "—"])
            continue
        reached = np.mean([term[b - 1] for a, b in subtasks])
        d0 = np.array([np.linalg.norm(slot[a] - obj[a]) for a, b in subtasks])
        d50 = np.array(
            [np.linalg.norm(slot[a] - next_obj[min(a + 50, b) - 1]) for a, b in subtasks]
        )
        out.append(
            [
                run,
                name,
                str(len(subtasks)),
                f"{100 * reached:.0f} %",
                f"{100 * np.median(d0):.1f}",
                f"{100 * (d0 - d50).mean():.1f}",
                f"{100 * contact[steps].mean():.0f} %",
                f"{1000 * toward[steps].mean():.2f}",
            ]
        )
    return out


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    head = [
        "run",
        "push goal",
        "sub-tasks",
        "reached",
        "object to goal at the start (cm)",
        "closed in 50 steps (cm)",
        "steps in contact",
        "object toward the goal (mm/step)",
    ]
    print_table(head, [r for run in sys.argv[1:] for r in rows(run)])
