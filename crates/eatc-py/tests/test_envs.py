"""The Gymnasium environments: API conformance, seeding, options, info, render,
the perturbation interface and bad input."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import eatc
from conftest import SMALL


def make(name, **kw):
    return gym.make(f"eatc/{name}-v0", config=SMALL[name], **kw)


def test_ids_registered():
    for name in eatc.NAMES:
        assert f"eatc/{name}-v0" in gym.registry
    assert len(eatc.IDS) == 5


@pytest.mark.parametrize("name", list(SMALL))
def test_gymnasium_check_env(name):
    env = make(name, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)


@pytest.mark.parametrize("name", list(SMALL))
def test_spaces_match_observations(name):
    env = make(name)
    obs, info = env.reset(seed=1)
    assert env.observation_space.dtype == np.float32
    assert obs.dtype == np.float32 and obs.shape == env.observation_space.shape
    assert env.observation_space.contains(obs)
    if name.startswith("gridworld"):
        assert isinstance(env.action_space, gym.spaces.Discrete)
    else:
        assert isinstance(env.action_space, gym.spaces.Box)
        assert env.action_space.dtype == np.float32
    for key in ("achieved_goal", "desired_goal", "phase", "phases", "task", "success"):
        assert key in info, key
    assert info["achieved_goal"].shape == env.unwrapped.goal_space.shape
    assert 0 <= info["phase"] <= info["phases"]


@pytest.mark.parametrize("name", list(SMALL))
def test_reset_is_reproducible_per_seed(name):
    env = make(name)
    rollouts = []
    for _ in range(2):
        obs, _ = env.reset(seed=7)
        env.action_space.seed(3)
        traj = [obs]
        for _ in range(15):
            obs, r, term, trunc, _ = env.step(env.action_space.sample())
            traj.append(np.append(obs, r))
            if term or trunc:
                break
        rollouts.append(np.concatenate(traj))
    assert np.array_equal(rollouts[0], rollouts[1])
    # different seeds choose different tasks or starts somewhere among a few seeds
    firsts = {env.reset(seed=s)[0].tobytes() for s in range(6)}
    assert len(firsts) > 1


def test_terminated_and_truncated_are_apart():
    horizon = 12
    env = gym.make("eatc/gridworld-salad-v0", config={**SMALL["gridworld-salad"], "horizon": horizon})
    env.reset(seed=0)
    for t in range(horizon):
        # "place" with empty hands changes nothing: the episode only runs out of time
        _, _, term, trunc, _ = env.step(env.action_space.n - 1)
        assert not term
        assert trunc == (t == horizon - 1)


def test_options_select_split_and_task():
    env = make("gridworld-hunting")
    _, info = env.reset(seed=0, options={"split": "test", "env": 2})
    assert info["task"] == ("test", 2, 0)
    _, info = env.reset()  # the selection persists
    assert info["task"] == ("test", 2, 0)
    _, info = env.reset(options={"split": "heldout-task"})
    assert info["task"][0] == "heldout-task"
    with pytest.raises(ValueError, match="not in the suite"):
        env.reset(options={"split": "test", "env": 99})
    with pytest.raises(ValueError, match="options\\['split'\\]"):
        env.reset(options={"split": "validation"})
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"level": 3})


@pytest.mark.parametrize("name", list(SMALL))
def test_render_rgb_array(name):
    env = make(name, render_mode="rgb_array", render_width=120)
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[1] == 120 and frame.shape[2] == 3
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 2  # something is drawn


def test_bad_input_raises_clear_errors():
    with pytest.raises(ValueError, match="unknown environment"):
        eatc.EatcEnv("gridworld-fishing")
    with pytest.raises(ValueError, match="invalid config"):
        eatc.EatcEnv("pusher", config={"no_such_field": 1})
    env = make("gridworld-hunting")
    with pytest.raises(RuntimeError, match="reset"):
        env.unwrapped.step(0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="Discrete"):
        env.unwrapped.step(99)
    with pytest.raises(gym.error.Error, match="Seed must be greater or equal to zero"):
        env.reset(seed=-1)  # Gymnasium's own seed check
    pusher = make("pusher")
    pusher.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        pusher.unwrapped.step(np.zeros(2))
    with pytest.raises(ValueError, match="not finite"):
        pusher.unwrapped.step(np.full(pusher.action_space.shape, np.nan))


@pytest.mark.parametrize("name", ["gridworld-hunting", "pusher", "arm"])
def test_perturbation_interface(name):
    env = make(name).unwrapped
    env.reset(seed=0)
    space = env.perturbation_space
    assert env.perturbation_obs().ndim == 1
    rng = np.random.default_rng(0)
    applied = 0
    for _ in range(10):
        space.seed(int(rng.integers(1 << 30)))
        applied += env.perturb(space.sample())
    assert applied > 0
    theta = env.params()
    assert theta.shape == env.param_space.shape
    # setting the current parameters again is feasible and changes nothing
    assert env.set_params(theta)
    assert np.array_equal(env.params(), theta)
    tps = env.task_param_space
    if tps is not None:
        p = env.task_params()
        assert p.shape == tps.shape
        assert env.set_task_params(p)
    assert env.observe().shape == env.observation_space.shape


def test_infeasible_params_are_rejected():
    # walling the agent in is infeasible: filling every obstacle slot onto a
    # spot is checked by the feasibility test, which must refuse some setting
    env = make("pusher").unwrapped
    env.reset(seed=0)
    space = env.param_space
    before = env.params()
    refused = 0
    for s in range(40):
        space.seed(s)
        theta = space.sample()
        ok = env.set_params(theta)
        if not ok:
            refused += 1
            assert np.array_equal(env.params(), before)
        before = env.params()
    assert refused > 0


@pytest.mark.parametrize("name", list(SMALL))
def test_dict_observations_are_goal_conditioned(name):
    env = make(name, dict_obs=True)
    check_env(env.unwrapped)
    space = env.observation_space
    assert isinstance(space, gym.spaces.Dict)
    assert set(space.spaces) == {"observation", "achieved_goal", "desired_goal"}
    flat = make(name)
    obs, info = env.reset(seed=2)
    flat_obs, _ = flat.reset(seed=2)
    env.action_space.seed(5)
    for _ in range(10):
        assert space.contains(obs)
        np.testing.assert_array_equal(obs["observation"], flat_obs)
        np.testing.assert_array_equal(obs["achieved_goal"], info["achieved_goal"])
        np.testing.assert_array_equal(obs["desired_goal"], info["desired_goal"])
        a = env.action_space.sample()
        obs, _, term, trunc, info = env.step(a)
        flat_obs, *_ = flat.step(a)
        if term or trunc:
            break
    with pytest.raises(ValueError, match="dict_obs"):
        make(name, dict_obs="yes")
