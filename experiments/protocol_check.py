#!/usr/bin/env python3
"""Test the same trained agents under four test protocols.

For every finished run of a method with a planner in a sweep folder
(runs/<sweep>/<method>/<benchmark>/seed-<s>/), evaluate the final checkpoint
three times with `eatc eval`: with the run's own sub-goal tree (the test
protocol of docs/DESIGN.md §2), with `--tree bisect` (geometric midpoints:
the tree of the untrained planner the run started from), with `--tree
cheaper` (at each midpoint the planner's mean or the geometric midpoint,
whichever the planner's cost model prices lower) and with `--depth 0`
(the flat protocol: the agent is given each phase's goal directly, as the
flat methods are). `tree` against `flat` separates what the agent learnt from
what the planner's sub-goals add at test time; `tree` against `bisect` tells
whether the trained planner beats its prior on the same agent.

Usage:
    python3 experiments/protocol_check.py runs/table2-all-small \
        [--eatc target/release/eatc] [--episodes 20] [--out FILE.md]

Prints (and with --out writes) a Markdown table: success, key steps
completed (progress) and mean return on new environments and on training
environments, mean +- std over seeds, for both protocols.
"""

import argparse
import json
import math
import pathlib
import subprocess
import sys

PLANNER_METHODS = {"eatc", "no-eg", "sgt-pg", "eatc-eg-poet"}
PROTOCOLS = (
    ("tree", []),
    ("bisect", ["--tree", "bisect"]),
    ("cheaper", ["--tree", "cheaper"]),
    ("flat", ["--depth", "0"]),
)


def evaluate(eatc, run, episodes, extra):
    cmd = [eatc, "eval", str(run), "--episodes", str(episodes)] + extra
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed: {out.stderr.strip()}")
    return json.loads(out.stdout)


def fmt(xs, scale, decimals):
    """Mean ± sample std over seeds, scaled; "—" without values."""
    if not xs:
        return "—"
    m = sum(xs) / len(xs)
    s = math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1)) if len(xs) > 1 else 0.0
    return f"{m * scale:.{decimals}f} ± {s * scale:.{decimals}f}"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sweep", type=pathlib.Path)
    ap.add_argument("--eatc", default="target/release/eatc")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--out", type=pathlib.Path)
    a = ap.parse_args()
    if not a.sweep.is_dir():
        sys.exit(f"error: {a.sweep} is not a sweep folder")
    # (method, benchmark) -> protocol -> split -> metric -> [values over seeds]
    table = {}
    for summary in sorted(a.sweep.glob("*/*/seed-*/summary.json")):
        run = summary.parent
        method, bench = run.parent.parent.name, run.parent.name
        if method not in PLANNER_METHODS:
            continue
        for proto, extra in PROTOCOLS:
            rep = evaluate(a.eatc, run, a.episodes, extra)
            cell = table.setdefault((method, bench), {}).setdefault(proto, {})
            for split in ("heldout_env", "heldout_task"):
                for metric in ("success_rate", "mean_progress", "mean_return"):
                    cell.setdefault(split, {}).setdefault(metric, []).append(rep[split][metric])
        print(f"evaluated {run}", file=sys.stderr)
    lines = [
        f"Same agents, four test protocols ({a.episodes} tasks per split, final checkpoints of `{a.sweep}`).",
        "`tree` = the run's own sub-goal tree (docs/DESIGN.md §2 test protocol); `bisect` = `eatc eval --tree bisect` "
        "(the untrained planner's tree, same agent); `cheaper` = `eatc eval --tree cheaper` (the planner's mean or the "
        "midpoint, whichever its cost model prices lower); `flat` = `eatc eval --depth 0`.",
        "",
        "| method | benchmark | protocol | success, new envs (%) | key steps, new envs (%) | return, new envs | success, training envs (%) | key steps, training envs (%) | return, training envs |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for (method, bench), protos in sorted(table.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        for proto, _ in PROTOCOLS:
            c = protos[proto]
            row = [method, bench, proto]
            for split in ("heldout_env", "heldout_task"):
                row.append(fmt(c[split]["success_rate"], 100, 1))
                row.append(fmt(c[split]["mean_progress"], 100, 1))
                row.append(fmt(c[split]["mean_return"], 1, 3))
            lines.append("| " + " | ".join(row) + " |")
    text = "\n".join(lines) + "\n"
    print(text)
    if a.out:
        a.out.write_text(text)


if __name__ == "__main__":
    main()
