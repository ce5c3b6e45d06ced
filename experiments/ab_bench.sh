#!/usr/bin/env bash
# Side-by-side comparison of builds of the SAC update benchmark on a noisy host:
# runs each binary N times, by turns, and prints the median updates/s per binary.
# usage: experiments/ab_bench.sh VARIANT THREADS N BINARY [BINARY ...]
#   BINARY: a built bench_sac_update, e.g. target/release/examples/bench_sac_update
#   (copy it aside before building the other tree)
set -euo pipefail
var=$1; thr=$2; n=$3; shift 3
out=$(mktemp)
for _ in $(seq "$n"); do
  for b in "$@"; do
    v=$("$b" --variant "$var" --threads "$thr" 2>&1 | tail -1 |
      python3 -c "import json,sys; print(json.loads(sys.stdin.read())['value'])")
    echo "$b $v" >> "$out"
  done
done
python3 - "$var" "$thr" "$out" <<'PY'
import collections, statistics, sys
runs = collections.defaultdict(list)
for line in open(sys.argv[3]):
    b, v = line.split()
    runs[b].append(float(v))
for b, vs in runs.items():
    print(f"{sys.argv[1]} threads {sys.argv[2]} {b}: median {statistics.median(vs):.1f} updates/s, runs {vs}")
PY
rm -f "$out"
