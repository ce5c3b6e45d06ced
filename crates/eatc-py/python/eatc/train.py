"""Training from Python: run the Rust trainer, load what it learnt.

``train`` runs the ``eatc`` command-line binary (``eatc train``) as a
subprocess rather than linking the trainer into the extension module: the
trainer's wiring (which names every learner, planner and generator) lives in
the binary crate, a run is minutes to hours long so process start-up is
irrelevant, and the run folder it writes is exactly the one the command line
writes (config, metrics, checkpoints, summary) — ``eatc eval``/``eatc render``
work on it unchanged. The binary is found from ``binary=``, else the
``EATC_BIN`` environment variable, else ``eatc`` on ``PATH``
(``cargo install --path crates/eatc``).
"""

from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
from pathlib import Path
from typing import Any

import numpy as np

_PRESETS = ("smoke", "small", "paper")


def _binary(binary: str | os.PathLike | None) -> str:
    cand = binary or os.environ.get("EATC_BIN") or shutil.which("eatc")
    if not cand:
        raise FileNotFoundError(
            "the `eatc` binary was not found: pass binary=..., set EATC_BIN, or "
            "`cargo install --path crates/eatc` so that `eatc` is on PATH"
        )
    if not Path(cand).is_file():
        raise FileNotFoundError(f"the eatc binary {str(cand)!r} does not exist")
    return str(cand)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string literal is a TOML basic string
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"override value {v!r} of type {type(v).__name__} is not a TOML scalar or list")


def train(
    env: str,
    method: str = "eatc",
    preset: str = "small",
    out: str | os.PathLike | None = None,
    overrides: dict[str, Any] | None = None,
    seed: int | None = None,
    threads: int | None = None,
    force: bool = False,
    binary: str | os.PathLike | None = None,
    quiet: bool = True,
) -> Path:
    """Train ``method`` on ``env`` with the Rust trainer; returns the run folder.

    ``overrides`` maps config keys to values as ``--set key=value`` does,
    e.g. ``{"trainer.depth": 3, "sac.lr": 1e-3}``. A failed run raises
    ``RuntimeError`` carrying the trainer's error output.
    """
    if preset not in _PRESETS:
        raise ValueError(f"preset = {preset!r}; use one of {_PRESETS}")
    if not isinstance(env, str) or not env:
        raise ValueError(f"env = {env!r} must be a registered environment name")
    if env.startswith("eatc/"):
        env = env[len("eatc/"):].removesuffix("-v0")
    cmd = [_binary(binary), "train", "--env", env, "--method", method, "--preset", preset]
    if out is not None:
        cmd += ["--out", str(out)]
    if seed is not None:
        if not isinstance(seed, int) or seed < 0:
            raise ValueError(f"seed = {seed!r} must be a non-negative int")
        cmd += ["--seed", str(seed)]
    if threads is not None:
        cmd += ["--threads", str(int(threads))]
    for k, v in (overrides or {}).items():
        if not isinstance(k, str) or "=" in k:
            raise ValueError(f"override key {k!r} must be a dotted config key such as 'sac.lr'")
        cmd += ["--set", f"{k}={_toml_value(v)}"]
    if force:
        cmd.append("--force")
    if quiet:
        cmd.append("--quiet")
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"`{' '.join(cmd)}` failed ({proc.returncode}):\n{proc.stderr.strip()}")
    if out is None:
        s = 0 if seed is None else seed
        out = Path("runs") / env / method / f"seed-{s}"
    run = Path(out)
    if not (run / "config.toml").is_file():
        raise RuntimeError(f"the trainer finished but {run} holds no config.toml")
    return run


_DTYPES = {"F32": np.float32, "F64": np.float64, "I64": np.int64, "I32": np.int32, "U8": np.uint8}


def read_safetensors(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a ``.safetensors`` file into numpy arrays (the format is an
    8-byte little-endian header length, a JSON header, then the raw data)."""
    data = Path(path).read_bytes()
    if len(data) < 8:
        raise ValueError(f"{path}: too short for a safetensors file")
    (n,) = struct.unpack("<Q", data[:8])
    if 8 + n > len(data):
        raise ValueError(f"{path}: header length {n} exceeds the file")
    header = json.loads(data[8 : 8 + n])
    body = memoryview(data)[8 + n :]
    out = {}
    for name, meta in header.items():
        if name == "__metadata__":
            continue
        dtype = _DTYPES.get(meta["dtype"])
        if dtype is None:
            raise ValueError(f"{path}: tensor {name!r} has unsupported dtype {meta['dtype']}")
        start, end = meta["data_offsets"]
        arr = np.frombuffer(body[start:end], dtype=dtype).reshape(meta["shape"])
        out[name] = arr.copy()
    return out


class Policy:
    """A trained agent's networks as numpy arrays in PyTorch's layout
    (``[out, in]`` weights), one dict per network file of the checkpoint:
    ``policy.networks["agent/actor"]`` etc. (paths inside the checkpoint,
    without ``.safetensors``). ``policy.state_dict("agent/actor")`` gives
    ``torch.Tensor``s ready for ``nn.Module.load_state_dict`` when PyTorch is
    installed."""

    def __init__(self, run_dir: Path, checkpoint: Path, networks: dict[str, dict[str, np.ndarray]], config: str):
        self.run_dir = run_dir
        self.checkpoint = checkpoint
        self.networks = networks
        self.config_toml = config

    def state_dict(self, network: str = "actor"):
        if network not in self.networks:
            raise KeyError(f"no network {network!r}; the checkpoint has {sorted(self.networks)}")
        import torch  # optional: only this method needs it

        return {k: torch.from_numpy(v.copy()) for k, v in self.networks[network].items()}

    def __repr__(self) -> str:
        return f"Policy({self.run_dir}, networks={sorted(self.networks)})"


def load_policy(run_dir: str | os.PathLike) -> Policy:
    """Load the agent networks of a run folder's latest complete checkpoint."""
    run = Path(run_dir)
    if not (run / "config.toml").is_file():
        raise FileNotFoundError(f"{run} is not a run folder (no config.toml)")
    ckpt = run / "checkpoint"
    if not (ckpt / "COMPLETE").is_file():
        raise FileNotFoundError(f"{run} has no complete checkpoint ({ckpt}/COMPLETE missing)")
    skip = {"optim", "replay"}
    nets = {}
    for f in sorted(ckpt.rglob("*.safetensors")):
        rel = f.relative_to(ckpt).with_suffix("")
        if rel.name in skip:
            continue
        nets[str(rel)] = read_safetensors(f)
    if not nets:
        raise FileNotFoundError(f"{ckpt} holds no network weights")
    return Policy(run, ckpt, nets, (run / "config.toml").read_text())
