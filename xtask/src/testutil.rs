//! Test helpers: temporary folders, a fake trainer, a smoke sweep.

use anyhow::Result;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// A tiny sweep: 2 methods × 2 benchmarks × 2 seeds.
pub const SMOKE: &str = r#"
description = "smoke sweep of the tests"
preset = "smoke"
methods = ["eatc", "sac"]
benchmarks = ["pusher", "gridworld-salad"]
seeds = [0, 1]

[overrides]
trainer.total_env_steps = 400

[report]
"#;

/// A temporary folder, removed when dropped.
pub struct TempDir(PathBuf);

impl std::ops::Deref for TempDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

/// A fresh, empty folder under the system temp dir, unique per call.
pub fn temp_dir(tag: &str) -> TempDir {
    static N: AtomicUsize = AtomicUsize::new(0);
    let d = std::env::temp_dir().join(format!(
        "xtask-test-{}-{}-{}",
        std::process::id(),
        tag,
        N.fetch_add(1, Ordering::SeqCst)
    ));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).expect("creating a temp dir");
    TempDir(d)
}

/// Write a finished run folder as `eatc train` does: five evaluation points
/// at env steps 0, 100, …, 400 with success `(i / 4) · quality` (+0.05 per
/// seed, capped at 1), a checkpoint and a summary.
pub fn fake_train(dir: &Path, seed: u64, quality: f64) -> Result<()> {
    fs::create_dir_all(dir.join("checkpoint"))?;
    fs::write(dir.join("checkpoint/COMPLETE"), "")?;
    fs::write(dir.join("config.toml"), format!("seed = {seed}\n"))?;
    fs::write(dir.join("meta.json"), "{}\n")?;
    let mut lines = String::new();
    let mut last = 0.0;
    for i in 0..5 {
        let s = ((i as f64 / 4.0) * quality + 0.05 * seed as f64).min(1.0);
        last = s;
        lines.push_str(&format!(
            "{{\"env_steps\": {}, \"wall_time\": {}, \"charts/success_heldout_env\": {s}, \"charts/success_heldout_task\": {s}}}\n",
            i * 100,
            i as f64 * 0.5
        ));
    }
    fs::write(dir.join("metrics.jsonl"), lines)?;
    fs::write(
        dir.join("summary.json"),
        format!(
            "{{\"env_steps\": 400, \"wall_time\": 2.0, \"eval\": {{\"heldout_env\": {{\"success_rate\": {last}, \"collision_rate\": 0.1}}, \"heldout_task\": {{\"success_rate\": {last}}}}}}}\n"
        ),
    )?;
    Ok(())
}

/// A shell-script stand-in for `eatc` in `dir`: appends its arguments to
/// `dir/calls.log`, rejects `--method poet` like clap rejects an unknown
/// value, and otherwise writes a finished run folder.
pub fn fake_eatc_script(dir: &Path) -> PathBuf {
    let path = dir.join("fake-eatc.sh");
    fs::write(&path, FAKE_EATC).expect("writing the fake eatc");
    let mut perm = fs::metadata(&path).expect("stat").permissions();
    use std::os::unix::fs::PermissionsExt;
    perm.set_mode(0o755);
    fs::set_permissions(&path, perm).expect("chmod");
    path
}

/// The fake `eatc` script (POSIX sh).
pub const FAKE_EATC: &str = r#"#!/bin/sh
# stand-in for `eatc train` in the xtask tests
echo "$*" >> "$(dirname "$0")/calls.log"
out=""; resume=""; method=""; seed=0
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out="$2"; shift ;;
    --resume) resume="$2"; shift ;;
    --method) method="$2"; shift ;;
    --seed) seed="$2"; shift ;;
  esac
  shift
done
if [ -n "$resume" ]; then out="$resume"; fi
if [ "$method" = "poet" ]; then
  echo "error: invalid value '$method' for '--method <METHOD>'" >&2
  exit 2
fi
mkdir -p "$out/checkpoint"
: > "$out/checkpoint/COMPLETE"
echo "training $method seed $seed"
printf '{"env_steps": 0, "charts/success_heldout_env": 0.0}\n{"env_steps": 100, "charts/success_heldout_env": 0.5}\n' > "$out/metrics.jsonl"
printf '{"env_steps": 100, "wall_time": 1.0, "eval": {"heldout_env": {"success_rate": 0.5}}}\n' > "$out/summary.json"
"#;
