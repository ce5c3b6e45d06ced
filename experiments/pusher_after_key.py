#!/usr/bin/env python3
"""What a pusher run's agent did right after its key steps in training, and what its networks say
there: read each run folder's checkpoint (`checkpoint/agent/replay.safetensors`, the last
`sac.buffer_capacity` transitions in the order they were taken, and the actor and critics) and
print one markdown row per run.

- key steps: stored transitions from the reaching phase into the push phase;
- end effector to object (cm, median) and object moved since the key step (cm, median) 10, 50 and
  100 steps after it, over the key steps whose push phase lasted that long in the buffer;
- the critics (minimum of the two) at the state after each key step, with the goal the agent
  pursued next: for the actor's mean action, for standing still, and for the base driven at full
  speed toward the pursued goal with the joints held (means), and the actor's base velocity
  along the push direction (median, -1..1).

Layouts: the pusher's observation (crates/eatc-pusher/src/observation.rs) with the trainer's
shared goal slot appended (goal, goal - achieved); the SAC networks are two hidden ReLU layers,
the actor's mean squashed by tanh (crates/eatc-rl). Needs numpy.

Usage: python3 experiments/pusher_after_key.py RUN_DIR...
"""
import sys

import numpy as np

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from pusher_replay import SCALE, SLOT, check_width, load, print_table, unit  # noqa: E402

OFFSETS = (10, 50, 100)


def relu(x):
    return np.maximum(x, 0.0)


def mlp(w, prefix, x, layers):
    for i in layers[:-1]:
        x = relu(x @ w[f"{prefix}.{i}.weight"].T + w[f"{prefix}.{i}.bias"])
    i = layers[-1]
    return x @ w[f"{prefix}.{i}.weight"].T + w[f"{prefix}.{i}.bias"]


def networks(run):
    agent = f"{run}/checkpoint/agent"
    a = load(f"{agent}/actor.safetensors")
    qs = [load(f"{agent}/critic_qf{i}.safetensors") for i in (0, 1)]

    def actor(x):
        h = x
        for i in (0, 2):
            h = relu(h @ a[f"actor.latent_pi.{i}.weight"].T + a[f"actor.latent_pi.{i}.bias"])
        return np.tanh(h @ a["actor.mu.weight"].T + a["actor.mu.bias"])

    def critic(x, u):
        z = np.concatenate([x, u], 1)
        return np.minimum(*[mlp(q, f"critic.qf{i}", z, (0, 2, 4))[:, 0] for i, q in enumerate(qs)])

    return actor, critic


def row(run):
    d = load(f"{run}/checkpoint/agent/replay.safetensors")
    o, no = d["obs"], d["next_obs"]
    check_width(o, run)
    push = o[:, 24] > 0.5
    ee, obj = o[:, 16:18] * SCALE, o[:, 18:20] * SCALE
    gap = np.linalg.norm(ee - obj, axis=1)
    keys = np.where(~push & (no[:, 24] > 0.5))[0]
    n = len(push)
    cells = []
    for k in OFFSETS:
        gaps, moved = [], []
        for i in keys:
            j = i + k
            if j < n and push[i + 1 : j + 1].all():
                gaps.append(gap[j])
                moved.append(np.linalg.norm(obj[j] - obj[i + 1]))
        cells.append(
            f"{100 * np.median(gaps):.1f} / {100 * np.median(moved):.1f}" if gaps else "-"
        )
    s = no[keys]
    actor, critic = networks(run)
    act = actor(s)
    toward = unit(s[:, SLOT] - s[:, 18:20] * SCALE)
    drive = np.zeros_like(act)
    drive[:, :2] = toward
    q = [critic(s, u).mean() for u in (act, np.zeros_like(act), drive)]
    along = np.median((act[:, :2] * toward).sum(1))
    return [run, str(len(keys))] + cells + [f"{v:.3f}" for v in q] + [f"{along:.2f}"]


def main(runs):
    head = ["run", "key steps"]
    head += [f"+{k} steps: end effector to object / object moved (cm)" for k in OFFSETS]
    head += ["Q(actor)", "Q(stand still)", "Q(drive at the goal)", "actor along the push"]
    print_table(head, (row(r) for r in runs))


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
