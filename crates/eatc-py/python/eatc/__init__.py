"""EAT-C in Python: the Rust simulators as Gymnasium environments.

``import eatc`` registers five Gymnasium ids::

    eatc/gridworld-hunting-v0  eatc/gridworld-scavenging-v0  eatc/gridworld-salad-v0
    eatc/pusher-v0             eatc/arm-v0

``gymnasium.make(id)`` gives a :class:`eatc.envs.EatcEnv`;
``gymnasium.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")``
gives a :class:`eatc.vector.EatcVectorEnv` that steps all N inside Rust.
``eatc.train(...)`` runs the Rust trainer; ``eatc.load_policy(run_dir)`` loads
the trained agent. See docs/PYTHON.md.
"""

import gymnasium

from . import _eatc
from .envs import EatcEnv
from .vector import EatcVectorEnv
from .train import train, load_policy, Policy

NAMES = tuple(_eatc.NAMES)
IDS = tuple(f"eatc/{n}-v0" for n in NAMES)

__all__ = ["EatcEnv", "EatcVectorEnv", "train", "load_policy", "Policy", "NAMES", "IDS"]


def _register() -> None:
    for name, env_id in zip(NAMES, IDS):
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point="eatc.envs:EatcEnv",
            vector_entry_point="eatc.vector:EatcVectorEnv",
            kwargs={"name": name},
            # the simulators truncate at their own horizon (info["horizon"])
            max_episode_steps=None,
            disable_env_checker=False,
        )


_register()
