"""The single-environment Gymnasium class over the Rust simulators."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from . import _eatc
from ._spaces import apply_options, check_seed, config_json, to_space


class EatcEnv(gym.Env):
    """One EAT-C simulator as a ``gymnasium.Env``.

    Args:
        name: the simulator (``"gridworld-hunting"``, ``"gridworld-scavenging"``,
            ``"gridworld-salad"``, ``"pusher"``, ``"arm"``).
        render_mode: ``None`` or ``"rgb_array"``.
        config: fields of the simulator's Rust config struct
            (``GridConfig``, ``PusherConfig``, ``ArmConfig``), e.g.
            ``{"seed": 3, "train_envs": 20}``; unknown fields are an error.
        render_width: width in pixels of rendered frames.
        dict_obs: ``True`` gives gymnasium-robotics' goal-conditioned
            observations: a dict ``{"observation", "achieved_goal",
            "desired_goal"}`` (the flat observation, and the goal-space
            points of ``info``) under a ``gymnasium.spaces.Dict`` (the two
            goals unbounded, as gymnasium-robotics has them; the sub-goal
            region is ``goal_space``); default ``False``, the flat
            observation. No ``compute_reward``: the simulators' rewards are
            shaped by their state, not a function of the two goals.

    ``reset(seed=s)`` reseeds the environment's RNG (task choice and the
    stochastic dynamics), so equal seeds give equal episodes. ``options``
    selects tasks: ``{"split": "train" | "test" | "heldout-task"}`` draws a
    task of that split at each reset, ``{"split": ..., "env": i, "task": j}``
    loads that one; the selection persists across resets.

    ``info`` holds ``success`` (the whole task solved), ``achieved_goal``,
    ``desired_goal`` (the current key step's target), ``phase`` and
    ``phases`` (key-step progress), ``task`` (``(split, env, task)``) and
    ``collided``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        name: str,
        render_mode: str | None = None,
        config: dict[str, Any] | None = None,
        render_width: int = 400,
        dict_obs: bool = False,
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode = {render_mode!r}; supported: None, 'rgb_array'")
        if not isinstance(render_width, int) or not 16 <= render_width <= 4096:
            raise ValueError(f"render_width = {render_width!r} must be an int in 16..=4096")
        if not isinstance(dict_obs, bool):
            raise ValueError(f"dict_obs = {dict_obs!r} must be True or False")
        self.name = name
        self.render_mode = render_mode
        self.render_width = render_width
        self._raw = _eatc.Env(name, config_json(config))
        spec = self._raw.spec()
        self.eatc_spec = spec
        self.action_space = to_space(spec["action"])
        self.goal_space = to_space(spec["goal"])
        self.dict_obs = dict_obs
        flat = to_space(spec["observation"])
        if dict_obs:
            # unbounded, as gymnasium-robotics' goal spaces: an achieved goal
            # may lie outside the sub-goal region (the arm's tip)
            goal = gym.spaces.Box(-np.inf, np.inf, self.goal_space.shape, np.float32)
            self.observation_space = gym.spaces.Dict(
                {"observation": flat, "achieved_goal": goal, "desired_goal": goal}
            )
        else:
            self.observation_space = flat
        self._discrete = isinstance(self.action_space, gym.spaces.Discrete)
        self._seeded = False

    # -- Gymnasium API -----------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        seed = check_seed(seed)
        if seed is None and not self._seeded:
            # an unseeded first reset draws the simulator seed from np_random
            seed = int(self.np_random.integers(0, 2**63 - 1))
        self._seeded = True
        apply_options(self._raw, options)
        obs = self._raw.reset(seed)
        info = self._info(False)
        return self._obs(obs, info), info

    def step(self, action):
        a = self._action_array(action)
        obs, reward, terminated, truncated, success = self._raw.step(a)
        info = self._info(success)
        return self._obs(obs, info), float(reward), bool(terminated), bool(truncated), info

    def _obs(self, obs: np.ndarray, info: dict[str, Any]):
        if not self.dict_obs:
            return obs
        return {
            "observation": obs,
            "achieved_goal": info["achieved_goal"].copy(),
            "desired_goal": info["desired_goal"].copy(),
        }

    def render(self):
        if self.render_mode == "rgb_array":
            return self._raw.render(self.render_width)
        return None

    # -- goal-conditioned access --------------------------------------------------

    def _info(self, success: bool) -> dict[str, Any]:
        info = self._raw.goal_info()
        info["success"] = bool(success)
        return info

    def phase_endpoints(self, phase: int):
        """Start and target of key step ``phase`` of the current task."""
        return self._raw.phase_endpoints(int(phase))

    def context(self) -> np.ndarray:
        """The planner's environment context (e.g. obstacle parameters)."""
        return self._raw.context()

    def observe(self) -> np.ndarray:
        """The current observation without stepping (e.g. after ``perturb``)."""
        return self._raw.observe()

    # -- the perturbation interface ------------------------------------------------

    @property
    def perturbation_space(self) -> gym.Space:
        """The environment generator's action space (paper Eq. 5)."""
        return to_space(self._raw.perturbation_space())

    def perturbation_obs(self) -> np.ndarray:
        """The generator's observation of the environment near the agent."""
        return self._raw.perturbation_obs()

    def perturb(self, b) -> bool:
        """Apply generator action ``b``; ``False`` if it made the environment
        infeasible (then it was reverted)."""
        return self._raw.perturb(self._space_array(self.perturbation_space, b, "b"))

    @property
    def param_space(self) -> gym.Space:
        """Bounds of the environment parameters theta (obstacles)."""
        return to_space(self._raw.param_space())

    def params(self) -> np.ndarray:
        """The current environment parameters theta."""
        return self._raw.params()

    def set_params(self, theta) -> bool:
        """Set theta (clipped into bounds); ``False`` if infeasible (then the
        environment is unchanged) — the feasibility check."""
        return self._raw.set_params(np.asarray(theta, dtype=np.float32).reshape(-1))

    @property
    def task_param_space(self) -> gym.Space | None:
        """Bounds of the task parameters (start, objects, goal), or ``None``."""
        desc = self._raw.task_param_space()
        return None if desc is None else to_space(desc)

    def task_params(self) -> np.ndarray:
        """The current task parameters."""
        return self._raw.task_params()

    def set_task_params(self, p) -> bool:
        """Set the task parameters after a reset; ``False`` if infeasible."""
        return self._raw.set_task_params(np.asarray(p, dtype=np.float32).reshape(-1))

    # -- helpers ---------------------------------------------------------------------

    def _action_array(self, action) -> np.ndarray:
        return self._space_array(self.action_space, action, "action")

    @staticmethod
    def _space_array(space: gym.Space, value, what: str) -> np.ndarray:
        if isinstance(space, gym.spaces.Discrete):
            a = np.asarray(value)
            if a.size != 1 or not np.issubdtype(a.dtype, np.integer):
                raise ValueError(f"{what} = {value!r} must be one int of Discrete({space.n})")
            return np.array([a.reshape(())], dtype=np.float32)
        a = np.asarray(value, dtype=np.float32).reshape(-1)
        if a.shape != space.shape:
            raise ValueError(f"{what} has shape {a.shape}, expected {space.shape}")
        return a
