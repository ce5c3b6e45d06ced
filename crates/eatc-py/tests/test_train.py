"""eatc.train (the Rust trainer through the `eatc` binary), the run folder's
TensorBoard event file read by TensorBoard's own reader, and load_policy.
Skipped when no `eatc` binary is available (EATC_BIN or PATH)."""

import json
import os
import shutil

import numpy as np
import pytest

import eatc

BIN = os.environ.get("EATC_BIN") or shutil.which("eatc")
pytestmark = pytest.mark.skipif(not BIN, reason="no eatc binary (set EATC_BIN)")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "smoke"
    # evaluations at 0 and 1200 steps only, so that the training-statistics
    # rows (trainer.log_every, 100 at the smoke preset) fall between them
    return eatc.train(env="eatc/gridworld-salad-v0", method="sac", preset="smoke", out=out, seed=1,
                      threads=1, binary=BIN, overrides={"trainer.eval_every": 1200})


def test_train_writes_a_run_folder(run_dir):
    assert (run_dir / "config.toml").is_file()
    assert (run_dir / "metrics.jsonl").is_file()
    assert (run_dir / "summary.json").is_file()


def test_tensorboard_event_file_has_the_metrics(run_dir):
    ea_mod = pytest.importorskip("tensorboard.backend.event_processing.event_accumulator")
    rows = [json.loads(l) for l in (run_dir / "metrics.jsonl").read_text().splitlines()]
    steps = [r["env_steps"] for r in rows]
    acc = ea_mod.EventAccumulator(str(run_dir))
    acc.Reload()
    tags = acc.Tags()["scalars"]
    success = [e for e in acc.Scalars("charts/success_heldout_env")]
    assert [e.step for e in success] == [s for s, r in zip(steps, rows)
                                         if r.get("charts/success_heldout_env") is not None]
    want = [r["charts/success_heldout_env"] for r in rows if r.get("charts/success_heldout_env") is not None]
    assert np.allclose([e.value for e in success], want)
    losses = [t for t in tags if t.startswith("losses/agent_")]
    assert losses, f"no agent loss scalar among {tags}"
    loss_rows = [r for r in rows if r.get(losses[0]) is not None]
    assert [e.step for e in acc.Scalars(losses[0])] == [r["env_steps"] for r in loss_rows]
    assert "perf/sps" in tags
    assert [e.step for e in acc.Scalars("perf/sps")] == steps
    # training-statistics rows (trainer.log_every, 100 at the smoke preset)
    # lie between the evaluation rows and carry no evaluation metric
    evals = [r["env_steps"] for r in rows if "charts/success_heldout_env" in r]
    training = [r for r in rows if "charts/success_heldout_env" not in r]
    assert any(evals[0] < r["env_steps"] < evals[-1] for r in training), steps
    assert any(losses[0] in r for r in training)


def test_load_policy_gives_pytorch_layout_weights(run_dir):
    pol = eatc.load_policy(run_dir)
    assert "agent/actor" in pol.networks, list(pol.networks)
    for name, w in pol.networks["agent/actor"].items():
        assert w.dtype == np.float32 and np.isfinite(w).all(), name
    assert any(w.ndim == 2 for w in pol.networks["agent/actor"].values())


def test_train_and_load_errors(tmp_path):
    with pytest.raises(ValueError, match="preset"):
        eatc.train(env="pusher", preset="huge", binary=BIN)
    with pytest.raises(RuntimeError, match="unknown"):
        eatc.train(env="gridworld-fishing", preset="smoke", out=tmp_path / "x", binary=BIN)
    with pytest.raises(FileNotFoundError, match="run folder"):
        eatc.load_policy(tmp_path)
