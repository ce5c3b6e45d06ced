"""Gymnasium spaces and options from the Rust environment's description."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
from gymnasium import spaces

SPLITS = ("train", "test", "heldout-task")


def to_space(desc) -> spaces.Space:
    """``("box", low, high)`` -> float32 Box, ``("discrete", n)`` -> Discrete."""
    kind = desc[0]
    if kind == "box":
        low = np.asarray(desc[1], dtype=np.float32)
        high = np.asarray(desc[2], dtype=np.float32)
        return spaces.Box(low=low, high=high, dtype=np.float32)
    if kind == "discrete":
        return spaces.Discrete(int(desc[1]))
    raise ValueError(f"unknown space kind {kind!r}")


def config_json(config: dict[str, Any] | None) -> str:
    """The simulator config fields as JSON (the Rust config struct's fields)."""
    if config is None:
        return "{}"
    if not isinstance(config, dict):
        raise TypeError(f"config must be a dict of config fields, got {type(config).__name__}")
    return json.dumps(config)


def apply_options(raw, options: dict[str, Any] | None) -> None:
    """Apply reset ``options`` to a Rust ``Env``/``VecEnv``.

    ``{"split": "train" | "test" | "heldout-task"}`` draws a task of that split
    at every reset; adding ``"env": i`` (and ``"task": j``) loads that task.
    Without options the previous selection stays (initially: training tasks).
    """
    if options is None:
        return
    if not isinstance(options, dict):
        raise TypeError(f"options must be a dict, got {type(options).__name__}")
    unknown = set(options) - {"split", "env", "task"}
    if unknown:
        raise ValueError(
            f"unknown reset options {sorted(unknown)}; known: 'split', 'env', 'task'"
        )
    if not options:
        return
    split = options.get("split", "train")
    if split not in SPLITS:
        raise ValueError(f"options['split'] = {split!r}; use one of {SPLITS}")
    env = options.get("env")
    task = options.get("task")
    for key, val in (("env", env), ("task", task)):
        if val is not None and (not isinstance(val, (int, np.integer)) or val < 0):
            raise ValueError(f"options[{key!r}] = {val!r} must be a non-negative int")
    raw.select(split, None if env is None else int(env), None if task is None else int(task))


def check_seed(seed) -> int | None:
    if seed is None:
        return None
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed = {seed!r} must be a non-negative int or None")
    return int(seed)
