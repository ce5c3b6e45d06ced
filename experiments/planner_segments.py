#!/usr/bin/env python3
"""The planner's training segments of a run, by layer and length.

Reads `RUN/checkpoint/trainer.json` (the planner's segment records D_p: start,
end, measured cost, success, layer; the last `trainer.planner_data_capacity`
of the run) and prints, per tree layer, how many segments fell in each length
band (goal-space units: metres on the pusher and the arm, cells on the grid),
their success rate and mean cost. A planner whose splits stay balanced keeps
its segments in the middle bands; one that places sub-goals where the agent
already is (or far off the path) makes more very short and more long ones.

Usage: python3 experiments/planner_segments.py RUN [RUN ...]
"""

import json
import math
import statistics
import sys

BANDS = [(0.0, 0.05), (0.05, 0.15), (0.15, 0.3), (0.3, math.inf)]


def main(runs):
    for run in runs:
        with open(f"{run}/checkpoint/trainer.json") as f:
            segments = json.load(f)["segments"]
        print(f"{run}: {len(segments)} segments")
        for k in sorted({s["layer"] for s in segments}):
            layer = [s for s in segments if s["layer"] == k]
            cells = []
            for lo, hi in BANDS:
                band = [s for s in layer if lo <= math.dist(s["start"], s["end"]) < hi]
                if not band:
                    continue
                succ = sum(s["success"] for s in band) / len(band)
                cost = statistics.mean(s["cost"] for s in band)
                cells.append(f"[{lo}, {hi}): {len(band)} ({succ:.0%} reached, cost {cost:.0f})")
            print(f"  layer {k}: {len(layer)}; " + "; ".join(cells))


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
