#!/usr/bin/env python3
"""How much reward signal the environment generator gets, per run of a sweep folder or archive.

Each generator update is one generator episode (one executed layer) and logs `eg/steps` (its
proposals) and `eg/mean_reward`. Under `time-cost` and `completion` every reward is <= 0, so an
episode whose mean is exactly 0 is one in which no proposal earned anything: the agent completed
none of the sub-tasks the proposals perturbed (under `counterfactual` an exact 0 also means no
proposal changed what the agent did). The metrics log the last update of each logging
window, so these are a sample of the updates. For each quarter of the run this prints the share of
the sampled updates' proposals that were in such silent episodes (a lower bound on the share of
proposals that earned nothing), then the generator's Gaussian entropy at the start and the end and
the mean `eg/probe_advantage` over the second half of the run, as Markdown rows.

Usage: python3 experiments/eg_signal.py runs/<sweep> | docs/runs/<sweep>
"""
import glob
import gzip
import json
import os
import sys


def rows(run):
    path = os.path.join(run, "metrics.jsonl")
    fh = open(path) if os.path.exists(path) else gzip.open(path + ".gz", "rt")
    with fh:
        for line in fh:
            yield json.loads(line)


def main():
    root = sys.argv[1]
    print("| method | benchmark | seed | sampled updates | silent proposals by quarter (%) | entropy start → end | probe advantage, 2nd half |")
    print("|---|---|---|---|---|---|---|")
    for run in sorted(glob.glob(f"{root}/*/*/seed-*")):
        method, bench, seed = run.split("/")[-3:]
        updates, probes, total = [], [], 0.0
        for r in rows(run):
            step = r.get("env_steps", 0.0)
            if r.get("eg/steps") is not None and r.get("eg/mean_reward") is not None:
                updates.append((step, r["eg/steps"], r["eg/mean_reward"] == 0.0, r.get("eg/entropy")))
            if r.get("eg/probe_advantage") is not None:
                probes.append((step, r["eg/probe_advantage"]))
            total = max(total, step)
        if not updates:
            continue
        proposals, silent = [0.0] * 4, [0.0] * 4
        for t, s, zero, _ in updates:
            q = min(3, int(4 * t / total)) if total else 0  # the run's last step is in the 4th
            proposals[q] += s
            silent[q] += s if zero else 0.0
        quarters = [f"{100 * z / n:.0f}" if n else "—" for n, z in zip(proposals, silent)]
        late = [a for t, a in probes if t >= total / 2]
        adv = f"{sum(late) / len(late):+.3f}" if late else "—"
        ents = [e for _, _, _, e in updates if e is not None]
        ent = f"{ents[0]:.2f} → {ents[-1]:.2f}" if ents else "—"
        print(f"| {method} | {bench} | {seed.removeprefix('seed-')} | {len(updates)} | {' / '.join(quarters)} | {ent} | {adv} |")


if __name__ == "__main__":
    main()
