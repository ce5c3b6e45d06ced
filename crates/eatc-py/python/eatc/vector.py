"""The vector environment: N simulators stepped inside Rust in one call."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _eatc
from ._spaces import apply_options, check_seed, config_json, to_space


class EatcVectorEnv(VectorEnv):
    """``num_envs`` copies of one simulator, stepped in Rust.

    Created by ``gymnasium.make_vec(id, num_envs=N,
    vectorization_mode="vector_entry_point")``. Observations, rewards and
    flags are written into numpy buffers allocated once; with
    ``copy=False`` ``step``/``reset`` return those buffers themselves (valid
    until the next call), with ``copy=True`` (default) copies.
    ``num_threads > 1`` steps the environments on a Rust thread pool with the
    GIL released.

    Autoreset is Gymnasium's default ``AutoresetMode.NEXT_STEP``: after an
    episode ends, the next ``step`` resets that environment (its action is
    ignored) and returns the new first observation with reward 0.
    ``reset(seed=s)`` seeds environment ``i`` with ``s + i``, the seeds
    single ``EatcEnv``s reset with ``seed=s + i`` use, so both step alike.
    ``info`` holds ``success`` and ``phase`` arrays (with ``_success``,
    ``_phase`` masks).
    """

    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": 10,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int,
        name: str,
        render_mode: str | None = None,
        config: dict[str, Any] | None = None,
        num_threads: int = 1,
        copy: bool = True,
        render_width: int = 400,
    ):
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs = {num_envs!r} must be a positive int")
        if not isinstance(num_threads, int) or num_threads < 1:
            raise ValueError(f"num_threads = {num_threads!r} must be a positive int")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode = {render_mode!r}; supported: None, 'rgb_array'")
        self.name = name
        self.num_envs = num_envs
        self.render_mode = render_mode
        self.render_width = render_width
        self.copy = bool(copy)
        self._raw = _eatc.VecEnv(name, num_envs, config_json(config), num_threads)
        spec = self._raw.spec()
        self.eatc_spec = spec
        self.single_observation_space = to_space(spec["observation"])
        self.single_action_space = to_space(spec["action"])
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._discrete = isinstance(self.single_action_space, gym.spaces.Discrete)
        self._mask = np.ones(num_envs, dtype=np.bool_)
        self._seeded = False

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        seed = check_seed(seed)
        if seed is None and not self._seeded:
            seed = int(self.np_random.integers(0, 2**62))
        self._seeded = True
        apply_options(self._raw, options)
        obs, _r, _te, _tr, success, phase = self._raw.reset(seed)
        return self._out(obs), self._infos(success, phase)

    def step(self, actions):
        if self._discrete:
            a = np.ascontiguousarray(actions, dtype=np.int64).reshape(self.num_envs)
            out = self._raw.step_discrete(a)
        else:
            dim = self.single_action_space.shape[0]
            a = np.ascontiguousarray(actions, dtype=np.float32).reshape(self.num_envs, dim)
            out = self._raw.step_box(a)
        obs, rewards, terminated, truncated, success, phase = out
        return (
            self._out(obs),
            self._out(rewards),
            self._out(terminated),
            self._out(truncated),
            self._infos(success, phase),
        )

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return tuple(self._raw.render(i, self.render_width) for i in range(self.num_envs))

    def _out(self, a: np.ndarray) -> np.ndarray:
        return a.copy() if self.copy else a

    def _infos(self, success, phase) -> dict[str, Any]:
        return {
            "success": self._out(success),
            "_success": self._mask,
            "phase": self._out(phase),
            "_phase": self._mask,
        }
