"""Grid steps per second from Python: the Rust vector env vs MiniGrid.

Measures, in one run on the same machine:
  * eatc: gymnasium.make_vec("eatc/gridworld-hunting-v0", num_envs=N,
    vectorization_mode="vector_entry_point") with random actions, for each
    thread count given (copy=False: the returned buffers are reused);
  * the single eatc Gymnasium env (gymnasium.make, with its wrappers);
  * MiniGrid (MiniGrid-Empty-8x8-v0 by default) as a plain Python env and as
    gymnasium's SyncVectorEnv of N copies, when `minigrid` is installed.

Actions are drawn before timing; resets (autoresets) are inside the timing.
Usage:
    python crates/eatc-py/bench/bench_vec.py [--num-envs 256] [--seconds 3] [--threads 1 2]
"""

import argparse
import json
import platform
import time

import gymnasium as gym
import numpy as np

import eatc  # noqa: F401  (registers the ids)


def rate(step, n_per_call, seconds):
    """Calls `step(k)` for about `seconds`; returns environment steps per second."""
    k = 0
    t0 = time.perf_counter()
    deadline = t0 + seconds
    while True:
        for _ in range(16):
            step(k)
            k += 1
        now = time.perf_counter()
        if now >= deadline:
            return k * n_per_call / (now - t0)


def bench_eatc_vec(env_id, n, threads, seconds):
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                        num_threads=threads, copy=False)
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.integers(0, venv.single_action_space.n, size=(64, n), dtype=np.int64)
    return rate(lambda k: venv.step(acts[k % 64]), n, seconds)


def bench_single(env_id, seconds, **kw):
    env = gym.make(env_id, **kw)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.integers(0, env.action_space.n, size=4096)

    def step(k):
        _, _, te, tr, _ = env.step(int(acts[k % 4096]))
        if te or tr:
            env.reset()

    return rate(step, 1, seconds)


def bench_sync_vec(env_id, n, seconds):
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync")
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.integers(0, venv.single_action_space.n, size=(64, n))
    return rate(lambda k: venv.step(acts[k % 64]), n, seconds)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--num-envs", type=int, default=256)
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--env", default="eatc/gridworld-hunting-v0")
    ap.add_argument("--minigrid", default="MiniGrid-Empty-8x8-v0")
    ap.add_argument("--json", help="also write the results to this file")
    a = ap.parse_args()
    results = {"python": platform.python_version(), "machine": platform.machine(),
               "num_envs": a.num_envs, "seconds": a.seconds}
    for t in a.threads:
        r = bench_eatc_vec(a.env, a.num_envs, t, a.seconds)
        results[f"eatc_vector_{a.num_envs}_threads{t}"] = r
        print(f"eatc vector env   {a.env:<28} N={a.num_envs:<4} threads={t}: {r:>12,.0f} steps/s", flush=True)
    r = bench_single(a.env, a.seconds)
    results["eatc_single"] = r
    print(f"eatc single env   {a.env:<28}                : {r:>12,.0f} steps/s", flush=True)
    try:
        import minigrid  # noqa: F401  (registers MiniGrid ids)
    except ImportError:
        print("minigrid is not installed: `pip install minigrid` to compare")
    else:
        r = bench_single(a.minigrid, a.seconds)
        results["minigrid_single"] = r
        print(f"MiniGrid single   {a.minigrid:<28}                : {r:>12,.0f} steps/s", flush=True)
        r = bench_sync_vec(a.minigrid, a.num_envs, a.seconds)
        results[f"minigrid_sync_vector_{a.num_envs}"] = r
        print(f"MiniGrid SyncVec  {a.minigrid:<28} N={a.num_envs:<4}          : {r:>12,.0f} steps/s", flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(results, f, indent=2)


if __name__ == "__main__":
    main()
