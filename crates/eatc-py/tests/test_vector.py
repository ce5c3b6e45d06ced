"""The Rust vector environment: make_vec, next-step autoreset, equality with
N single environments, buffers, threads, bad input."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import eatc
from conftest import SMALL


def single_rollout(name, config, n, seed, actions):
    """N single environments stepped by hand with next-step autoreset."""
    envs = [gym.make(f"eatc/{name}-v0", config=config).unwrapped for _ in range(n)]
    obs = [e.reset(seed=seed + i)[0] for i, e in enumerate(envs)]
    done = [False] * n
    out = [np.stack(obs)]
    rews, terms, truncs = [], [], []
    for a in actions:
        step_obs, r, te, tr = [], [], [], []
        for i, e in enumerate(envs):
            if done[i]:
                o, _ = e.reset()
                ri, tei, tri = 0.0, False, False
            else:
                o, ri, tei, tri, _ = e.step(a[i])
            done[i] = tei or tri
            step_obs.append(o)
            r.append(ri)
            te.append(tei)
            tr.append(tri)
        out.append(np.stack(step_obs))
        rews.append(r)
        terms.append(te)
        truncs.append(tr)
    return np.stack(out), np.array(rews, np.float32), np.array(terms), np.array(truncs)


def vector_rollout(name, config, n, seed, actions, **kw):
    venv = gym.make_vec(
        f"eatc/{name}-v0", num_envs=n, vectorization_mode="vector_entry_point", config=config, **kw
    )
    obs, _ = venv.reset(seed=seed)
    out = [obs.copy()]
    rews, terms, truncs = [], [], []
    for a in actions:
        o, r, te, tr, info = venv.step(a)
        assert set(info) >= {"success", "_success", "phase", "_phase"}
        out.append(o.copy())
        rews.append(r.copy())
        terms.append(te.copy())
        truncs.append(tr.copy())
    return np.stack(out), np.array(rews), np.array(terms), np.array(truncs)


@pytest.mark.parametrize("name", ["gridworld-scavenging", "pusher"])
@pytest.mark.parametrize("threads", [1, 2])
def test_vector_equals_single_envs(name, threads):
    n, steps = 4, 60
    config = {**SMALL[name], "horizon": 9}
    probe = gym.make(f"eatc/{name}-v0", config=config)
    space = probe.action_space
    space.seed(11)
    actions = [np.stack([space.sample() for _ in range(n)]) for _ in range(steps)]
    s = single_rollout(name, config, n, 100, actions)
    v = vector_rollout(name, config, n, 100, actions, num_threads=threads)
    for a, b, what in zip(s, v, ("obs", "reward", "terminated", "truncated")):
        assert np.array_equal(a, b), what
    # the horizon made every environment autoreset at least once
    assert (s[3].sum(axis=0) >= 1).all()


def test_make_vec_returns_rust_vector_env_with_next_step_autoreset():
    venv = gym.make_vec("eatc/gridworld-hunting-v0", num_envs=8, vectorization_mode="vector_entry_point",
                        config=SMALL["gridworld-hunting"])
    assert isinstance(venv.unwrapped, eatc.EatcVectorEnv)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (8,) + venv.single_observation_space.shape
    assert obs.dtype == np.float32
    assert venv.observation_space.contains(obs)
    o, r, te, tr, _ = venv.step(venv.action_space.sample())
    assert r.dtype == np.float32 and te.dtype == np.bool_ and tr.dtype == np.bool_


def test_no_copy_mode_reuses_buffers():
    venv = eatc.EatcVectorEnv(4, "gridworld-salad", config=SMALL["gridworld-salad"], copy=False)
    o1, _ = venv.reset(seed=0)
    o2, *_ = venv.step(np.zeros(4, dtype=np.int64))
    assert o1 is o2  # one buffer, written in place


def test_vector_bad_input():
    with pytest.raises(ValueError, match="num_envs"):
        eatc.EatcVectorEnv(0, "gridworld-salad")
    venv = eatc.EatcVectorEnv(3, "gridworld-salad", config=SMALL["gridworld-salad"])
    with pytest.raises(RuntimeError, match="reset"):
        venv.step(np.zeros(3, dtype=np.int64))
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="Discrete"):
        venv.step(np.array([0, 1, 7]))
    with pytest.raises(ValueError):
        venv.step(np.zeros(5, dtype=np.int64))
    pv = eatc.EatcVectorEnv(2, "pusher", config=SMALL["pusher"])
    pv.reset(seed=0)
    bad = np.zeros((2,) + pv.single_action_space.shape, np.float32)
    bad[1, 0] = np.inf
    with pytest.raises(ValueError, match="not finite"):
        pv.step(bad)


def test_vector_render():
    venv = eatc.EatcVectorEnv(2, "gridworld-hunting", render_mode="rgb_array",
                              config=SMALL["gridworld-hunting"], render_width=64)
    venv.reset(seed=0)
    frames = venv.render()
    assert len(frames) == 2 and frames[0].shape[1] == 64 and frames[0].dtype == np.uint8
