"""Stable-Baselines3 on the environments: its own env checker on every id, and
PPO learning a few thousand steps on one (skipped when SB3 is not installed)."""

import gymnasium as gym
import numpy as np
import pytest

import eatc  # noqa: F401  (registers the ids)
from conftest import SMALL

sb3 = pytest.importorskip("stable_baselines3")
from stable_baselines3.common.env_checker import check_env  # noqa: E402


@pytest.mark.parametrize("name", list(SMALL))
def test_sb3_check_env(name):
    env = gym.make(f"eatc/{name}-v0", config=SMALL[name]).unwrapped
    check_env(env, warn=True)


def test_ppo_trains_a_few_thousand_steps():
    from stable_baselines3 import PPO

    env = gym.make("eatc/gridworld-salad-v0", config=SMALL["gridworld-salad"])
    model = PPO("MlpPolicy", env, n_steps=512, batch_size=128, n_epochs=2, seed=0, device="cpu")
    model.learn(total_timesteps=3072)
    assert model.num_timesteps >= 3072
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(int(action))
    assert np.isfinite(model.logger.name_to_value.get("train/value_loss", 0.0))
