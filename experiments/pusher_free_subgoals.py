#!/usr/bin/env python3
"""How many of a pusher run's reached push goals it reached by acting: read each run folder's
replay buffer (`checkpoint/agent/replay.safetensors`, the last `sac.buffer_capacity` transitions
in the order they were taken) and print one markdown row per run.

- phase-1 terminals: stored push-phase transitions that end their sub-task as a terminal (a
  reached interior push sub-goal, or the solved task);
- reached on the first step: of those, the ones that are the first transition of their sub-task
  (the previous stored transition had another goal in the slot or was itself a terminal), i.e.
  sub-goals the object was already within the goal tolerance of when the sub-task started.

Layouts as in experiments/pusher_replay.py. Needs numpy.

Usage: python3 experiments/pusher_free_subgoals.py RUN_DIR...
"""
import sys

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from pusher_replay import PHASE, check_width, load, print_table, subtask_starts  # noqa: E402


def row(run):
    d = load(f"{run}/checkpoint/agent/replay.safetensors")
    o, term = d["obs"], d["terminated"][:, 0] > 0.5
    check_width(o, run)
    push = o[:, PHASE] > 0.5
    first = subtask_starts(o, term)
    ends = push & term
    n = int(ends.sum())
    free = int((ends & first).sum())
    return [run, str(n), f"{100 * free / max(n, 1):.0f} %", str(n - free)]


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    head = ["run", "phase-1 terminals", "reached on the first step", "reached by acting"]
    print_table(head, [row(r) for r in sys.argv[1:]])
