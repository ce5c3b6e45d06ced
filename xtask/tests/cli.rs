//! End-to-end tests of `cargo xtask sweep` / `report` through the built
//! binary, with a shell-script stand-in for `eatc` (the real binary is not
//! needed).

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const FAKE_EATC: &str = r#"#!/bin/sh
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
if [ "$method" = "no-eg" ]; then
  echo "error: critic loss is NaN" >&2
  exit 1
fi
mkdir -p "$out/checkpoint"
: > "$out/checkpoint/COMPLETE"
s=$(( seed + 1 ))
printf '{"env_steps": 0, "charts/success_heldout_env": 0.0}\n{"env_steps": 100, "charts/success_heldout_env": 0.%s}\n' "$s" > "$out/metrics.jsonl"
printf '{"env_steps": 100, "wall_time": 1.0, "eval": {"heldout_env": {"success_rate": 0.%s}, "heldout_task": {"success_rate": 0.%s}}}\n' "$s" "$s" > "$out/summary.json"
"#;

const SWEEP: &str = r#"
description = "cli test"
preset = "smoke"
methods = ["eatc", "sac", "poet"]
benchmarks = ["gridworld-salad"]
seeds = [0, 1, 2]

[[report.table]]
id = "final"
title = "Final"
columns = [{ header = "New environments", summary = "eval.heldout_env.success_rate" }]
"#;

fn setup(tag: &str) -> (PathBuf, PathBuf, PathBuf) {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("cli-{tag}"));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    let fake = dir.join("eatc.sh");
    fs::write(&fake, FAKE_EATC).unwrap();
    use std::os::unix::fs::PermissionsExt;
    fs::set_permissions(&fake, fs::Permissions::from_mode(0o755)).unwrap();
    let sweep = dir.join("cli.toml");
    fs::write(&sweep, SWEEP).unwrap();
    (dir, fake, sweep)
}

fn xtask(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(args)
        .output()
        .unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn calls(dir: &Path) -> usize {
    fs::read_to_string(dir.join("calls.log"))
        .unwrap_or_default()
        .lines()
        .count()
}

#[test]
fn a_smoke_sweep_run_twice_does_the_work_once() {
    let (dir, fake, sweep) = setup("twice");
    let runs = dir.join("runs");
    let args = [
        "sweep",
        s(&sweep),
        "--eatc",
        s(&fake),
        "--runs-dir",
        s(&runs),
        "--jobs",
        "2",
    ];
    let o = xtask(&args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    // 6 real runs; poet is rejected: with 2 jobs, at most 2 attempts before skipping
    let first = calls(&dir);
    assert!((7..=8).contains(&first), "{first} calls\n{err}");
    assert!(
        err.contains("method `poet`: not implemented by this eatc build (3 runs)"),
        "{err}"
    );
    for seed in 0..3 {
        for m in ["eatc", "sac"] {
            let d = runs.join(format!("cli/{m}/gridworld-salad/seed-{seed}"));
            assert!(d.join("summary.json").is_file(), "{}", d.display());
        }
    }
    assert!(runs.join("cli/sweep.toml").is_file());
    assert!(runs
        .join("cli/logs/eatc--gridworld-salad--seed-0.log")
        .is_file());
    // second invocation: the finished runs are skipped, only poet is retried once
    let o = xtask(&args);
    assert!(o.status.success());
    let again = calls(&dir) - first;
    assert!(
        (1..=2).contains(&again),
        "{again} calls on the second sweep"
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("6 already finished"), "{err}");

    // the report of that sweep: seeds give 0.1, 0.2, 0.3 → 0.200 ± 0.100
    let o = xtask(&["report", s(&runs.join("cli"))]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = fs::read_to_string(runs.join("cli/report/final.md")).unwrap();
    assert!(md.contains("| EAT-C | 0.200 ± 0.100 |"), "{md}");
    assert!(md.contains("| POET | — |"), "{md}");
    assert!(runs.join("cli/report/README.md").is_file());
}

#[test]
fn a_failing_run_is_reported_with_its_log_and_the_others_finish() {
    let (dir, fake, sweep) = setup("fail");
    fs::write(&sweep, SWEEP.replace("\"poet\"", "\"no-eg\"")).unwrap();
    let runs = dir.join("runs");
    let o = xtask(&[
        "sweep",
        s(&sweep),
        "--eatc",
        s(&fake),
        "--runs-dir",
        s(&runs),
        "--jobs",
        "1",
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("3 failed"), "{err}");
    assert!(
        err.contains("failed: no-eg/gridworld-salad/seed-0 (exit code 1); log: "),
        "{err}"
    );
    assert!(
        err.contains("logs/no-eg--gridworld-salad--seed-0.log"),
        "{err}"
    );
    assert!(runs
        .join("cli/sac/gridworld-salad/seed-2/summary.json")
        .is_file());
    let log = fs::read_to_string(runs.join("cli/logs/no-eg--gridworld-salad--seed-0.log")).unwrap();
    assert!(log.contains("critic loss is NaN"), "{log}");
}

#[test]
fn a_bad_sweep_file_is_an_error_before_anything_runs() {
    let (dir, fake, sweep) = setup("bad");
    let runs = dir.join("runs");
    for (bad, expect) in [
        (
            SWEEP.replace("\"poet\"]", "\"poet\", \"ppo\"]"),
            "methods[3] = \"ppo\": unknown",
        ),
        (
            SWEEP.replace("seeds = [0, 1, 2]", "seeds = []"),
            "seeds: the seed list is empty",
        ),
        (
            SWEEP.replace(
                "[[report.table]]",
                "[overrides]\nagent.lr = {}\n\n[[report.table]]",
            ),
            "",
        ),
        (
            SWEEP.replace(
                "[[report.table]]",
                "[overrides]\n\"a..b\" = 1\n\n[[report.table]]",
            ),
            "bad override key \"a..b\"",
        ),
        (
            SWEEP.replace("\"gridworld-salad\"", "\"gridworld\""),
            "benchmarks[0] = \"gridworld\": unknown",
        ),
    ] {
        fs::write(&sweep, &bad).unwrap();
        let o = xtask(&[
            "sweep",
            s(&sweep),
            "--eatc",
            s(&fake),
            "--runs-dir",
            s(&runs),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        if expect.is_empty() {
            // an empty override table sets nothing: valid
            assert!(o.status.success(), "{err}");
            let _ = fs::remove_dir_all(&runs);
            let _ = fs::remove_file(dir.join("calls.log"));
            continue;
        }
        assert!(!o.status.success(), "{bad}");
        assert!(err.contains("cli.toml"), "error names the file: {err}");
        assert!(err.contains(expect), "expected {expect:?} in {err}");
        assert_eq!(calls(&dir), 0, "nothing ran");
        assert!(!runs.exists(), "no run folder was created");
    }
}

#[test]
fn dry_run_and_slurm_emission() {
    let (dir, fake, sweep) = setup("slurm");
    let runs = dir.join("runs");
    let o = xtask(&[
        "sweep",
        s(&sweep),
        "--eatc",
        s(&fake),
        "--runs-dir",
        s(&runs),
        "--dry-run",
    ]);
    assert!(o.status.success());
    let plan = String::from_utf8_lossy(&o.stdout);
    assert_eq!(plan.lines().count(), 9);
    assert!(plan.lines().next().unwrap().starts_with("new       eatc/gridworld-salad/seed-0  eatc train --env gridworld-salad --method eatc --preset smoke --seed 0 --out "), "{plan}");
    assert_eq!(calls(&dir), 0);
    let o = xtask(&[
        "sweep",
        s(&sweep),
        "--eatc",
        s(&fake),
        "--runs-dir",
        s(&runs),
        "--emit",
        "slurm",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let script = runs.join("cli/slurm/cli.sbatch");
    let text = fs::read_to_string(&script).unwrap();
    assert!(text.contains("#SBATCH --array=0-8\n"), "{text}");
    assert_eq!(calls(&dir), 0, "emitting runs nothing");
    // array task 4 = seed 1, sac
    let o = Command::new("bash").arg(&script).arg("4").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(runs
        .join("cli/sac/gridworld-salad/seed-1/summary.json")
        .is_file());
    assert_eq!(calls(&dir), 1);
}
