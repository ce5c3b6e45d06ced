#!/usr/bin/env python3
"""Paper Table 9 over whole runs: environment proposals and the share the feasibility check
rejected, per method and benchmark, mean +- std over seeds, as Markdown rows.

Usage: python3 experiments/infeasible_rate.py runs/<sweep>
"""
import json, glob, statistics, sys
root = sys.argv[1]
out = {}
for d in sorted(glob.glob(f"{root}/*/*/seed-*")):
    m, b, s = d.split("/")[-3:]
    P = I = 0.0
    for l in open(f"{d}/metrics.jsonl"):
        r = json.loads(l)
        p = r.get("eg/proposals") or 0.0
        rate = r.get("eg/infeasible_rate")
        if p and rate is not None:
            P += p; I += rate * p
    out.setdefault((m, b), []).append((P, I))
for (m, b), v in out.items():
    rates = [100 * i / p for p, i in v if p > 0]
    props = [p for p, _ in v]
    if rates:
        sd = statistics.stdev(rates) if len(rates) > 1 else 0.0
        print(f"| {m} | {b} | {statistics.mean(props):.0f} | {statistics.mean(rates):.1f} ± {sd:.1f} |")
    else:
        print(f"| {m} | {b} | 0 | — |")
