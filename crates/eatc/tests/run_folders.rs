//! Run folders cannot be lost or mixed up: `--force` replaces only eatc's
//! folders, a rejected config touches nothing, one writer per folder, a
//! finished run is left alone, a resume keeps its config, Ctrl-C saves.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn eatc() -> Command {
    Command::new(env!("CARGO_BIN_EXE_eatc"))
}

fn tmp(name: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("eatc-runs-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    p
}

fn text(out: &Output) -> String {
    format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

fn ok(cmd: &mut Command) -> Output {
    let out = cmd.output().expect("eatc runs");
    assert!(out.status.success(), "eatc failed: {}", text(&out));
    out
}

fn failed(cmd: &mut Command) -> String {
    let out = cmd.output().expect("eatc runs");
    let t = text(&out);
    assert_eq!(out.status.code(), Some(1), "{t}");
    assert!(!t.contains("panicked"), "{t}");
    t
}

fn train(env: &str, out: &Path, extra: &[&str]) -> Command {
    let mut c = eatc();
    c.args([
        "train",
        "--env",
        env,
        "--preset",
        "smoke",
        "--threads",
        "1",
        "--quiet",
    ])
    .arg("--out")
    .arg(out)
    .args(extra);
    c
}

fn resume(dir: &Path) -> Command {
    let mut c = eatc();
    c.args(["train", "--quiet", "--resume"]).arg(dir);
    c
}

/// Every file below `dir` with its bytes.
fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.file_name().is_some_and(|n| n != ".eatc.lock") {
                // the lock file holds the pid of the last process that
                // locked the folder: a reader's lock rewrites it, nothing else
                out.push((p.clone(), std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn force_never_deletes_a_folder_eatc_did_not_make() {
    let dir = tmp("thesis");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("thesis.tex"), "\\documentclass{book}").unwrap();
    let t = failed(&mut train("gridworld-hunting", &dir, &["--force"]));
    assert!(t.contains("refusing") && t.contains("thesis.tex"), "{t}");
    assert!(dir.join("thesis.tex").exists());
}

#[test]
fn a_replay_buffer_too_large_for_memory_is_an_error_naming_its_key() {
    // a capacity the config accepts (<= 1e8) times the gridworld agent's
    // input width: over the replay limit, an error naming the key, value and
    // bytes (the continuous SAC's key: `wiring::tests`)
    let (env, key) = ("gridworld-hunting", "discrete_sac.buffer_capacity");
    let dir = tmp(&format!("replay-{env}"));
    let set = format!("{key}=100000000");
    let t = failed(&mut train(env, &dir, &["--set", &set]));
    assert!(t.contains(&format!("{key} = 100000000")), "{env}: {t}");
    assert!(t.contains("bytes") && t.contains("MAX_REPLAY_BYTES"), "{t}");
    assert!(!dir.exists(), "{env} left {}", dir.display());
}

#[test]
fn a_rejected_config_leaves_the_folder_as_it_was() {
    // a new folder: nothing is left behind, so the corrected command runs
    let dir = tmp("rejected");
    for bad in [
        "discrete_sac.batch_size=0",
        "planner.lr=nan",
        "planner.cost_batch=0",
        "sac.hidden=[]",
        "discrete_sac.buffer_capacity=1000000000000",
        "trainer.eval_tasks=0",
    ] {
        let t = failed(&mut train("gridworld-hunting", &dir, &["--set", bad]));
        let key = bad.split('=').next().unwrap();
        assert!(t.contains(key.rsplit('.').next().unwrap()), "{bad}: {t}");
        assert!(!dir.exists(), "{bad} left {}", dir.display());
    }
    // a finished run with --force and a bad setting: its results survive
    ok(&mut train(
        "gridworld-hunting",
        &dir,
        &["--set", "trainer.total_env_steps=400"],
    ));
    let before = snapshot(&dir);
    failed(&mut train(
        "gridworld-hunting",
        &dir,
        &["--force", "--set", "discrete_sac.batch_size=0"],
    ));
    assert_eq!(snapshot(&dir), before);
    // resuming the finished run changes nothing and says so
    let out = ok(&mut resume(&dir));
    assert!(text(&out).contains("is finished"), "{}", text(&out));
    assert_eq!(snapshot(&dir), before);
    // an edited config is refused, naming the keys; the step budget may grow
    let cfg = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    std::fs::write(
        dir.join("config.toml"),
        cfg.replace("env = \"gridworld-hunting\"", "env = \"gridworld-salad\""),
    )
    .unwrap();
    let t = failed(&mut resume(&dir));
    assert!(
        t.contains("run.env") && t.contains("gridworld-salad"),
        "{t}"
    );
    assert!(
        t.contains("trainer.total_env_steps"),
        "names the safe keys: {t}"
    );
    std::fs::write(
        dir.join("config.toml"),
        cfg.replace("total_env_steps = 400", "total_env_steps = 800"),
    )
    .unwrap();
    ok(&mut resume(&dir));
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert!(summary["env_steps"].as_u64().unwrap() >= 800);
}

#[test]
fn ctrl_c_saves_a_checkpoint_and_a_second_writer_is_refused() {
    let dir = tmp("sigint");
    let child = train(
        "gridworld-salad",
        &dir,
        &["--set", "trainer.total_env_steps=100000"],
    )
    .stdout(Stdio::piped())
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    let t0 = Instant::now();
    while !dir.join("metrics.jsonl").exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no metrics row appeared"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    // while it runs, nobody else may write the folder
    let pid = child.id().to_string();
    for cmd in [
        &mut resume(&dir),
        &mut train("gridworld-salad", &dir, &["--force"]),
    ] {
        let t = failed(cmd);
        assert!(t.contains("in use by process") && t.contains(&pid), "{t}");
    }
    let sent = Command::new("kill").args(["-INT", &pid]).status().unwrap();
    assert!(sent.success());
    let out = child.wait_with_output().unwrap();
    let t = text(&out);
    assert_eq!(out.status.code(), Some(130), "{t}");
    assert!(t.contains("interrupted: checkpoint saved"), "{t}");
    let ls: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("checkpoint/loop.json")).unwrap())
            .unwrap();
    assert!(ls["env_steps"].as_u64().unwrap() > 0, "{ls}");
    assert_eq!(ls["finished"], Value::Bool(false));
    assert!(!dir.join("summary.json").exists());
}
