//! End-to-end tests of `eatc train` / `eatc eval` at the smoke preset: run
//! folders, config errors, the ablation switches, resume after SIGKILL and
//! corrupt checkpoints.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn eatc() -> Command {
    Command::new(env!("CARGO_BIN_EXE_eatc"))
}

fn tmp(name: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("eatc-train-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    p
}

fn run(cmd: &mut Command) -> Output {
    let out = cmd.output().expect("eatc runs");
    assert!(
        out.status.success(),
        "eatc failed: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn train_args(env: &str, out: &Path) -> Vec<String> {
    [
        "train",
        "--env",
        env,
        "--preset",
        "smoke",
        "--threads",
        "1",
        "--quiet",
        "--out",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([out.display().to_string()])
    .collect()
}

fn metrics(dir: &Path) -> Vec<serde_json::Map<String, Value>> {
    std::fs::read_to_string(dir.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| match serde_json::from_str(l).unwrap() {
            Value::Object(m) => m,
            _ => panic!("not an object"),
        })
        .collect()
}

/// `eatc render RUN_DIR --episode 0 --out OUT EXTRA…`; what it printed.
fn record_episode_0(dir: &Path, out: &Path, extra: &[&str]) -> String {
    let out = run(eatc()
        .args(["render", &dir.display().to_string(), "--episode", "0"])
        .args(extra)
        .args(["--out", &out.display().to_string()]));
    String::from_utf8_lossy(&out.stdout).to_string()
}

/// `eatc render RUN_DIR --episode 0 --out F.gif` animates the trained
/// agent's first test episode: a GIF of one frame per step plus the start
/// state, the same bytes when drawn again (deterministic test protocol).
fn test_episode_animates(dir: &Path) {
    let gif = dir.with_extension("gif");
    let draw = || {
        let said = record_episode_0(dir, &gif, &["--width", "160"]);
        (said, std::fs::read(&gif).unwrap())
    };
    let (said, bytes) = draw();
    assert!(bytes.starts_with(b"GIF89a"), "{said}");
    // "wrote F.gif (N frames; test episode 0: solved|not solved, S steps, …)"
    let number_before = |word: &str| -> usize {
        let head = &said[..said.find(word).unwrap_or_else(|| panic!("{said}"))];
        let digits: String = head
            .trim_end()
            .chars()
            .rev()
            .take_while(char::is_ascii_digit)
            .collect();
        digits.chars().rev().collect::<String>().parse().unwrap()
    };
    let (frames, steps) = (number_before(" frames"), number_before(" steps"));
    assert!(frames > 1, "{said}");
    assert_eq!(frames, steps + 1, "{said}");
    assert_eq!(draw().1, bytes, "a second drawing differs");
    // an episode the test protocol does not run is an error naming the range
    let out = eatc()
        .args(["render", &dir.display().to_string(), "--episode", "99"])
        .args(["--out", &gif.display().to_string()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("--episode 99"),
        "{err}"
    );
}

/// `eatc render RUN_DIR --episode 0 --out F.jsonl` writes the same test
/// episode as data: one JSON object per frame, steps 0..=S in order, the
/// environment's phase never falling, the observation at its full size, the
/// last row's phase saying whether the episode solved the task, the same
/// bytes when written again; a trace without `--episode` is an error.
fn test_episode_traces(dir: &Path, obs_dim: usize, phases: u64) {
    let jsonl = dir.with_extension("jsonl");
    let write = || {
        let said = record_episode_0(dir, &jsonl, &[]);
        (said, std::fs::read_to_string(&jsonl).unwrap())
    };
    let (said, text) = write();
    let rows: Vec<Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert!(rows.len() > 1, "{said}");
    assert!(said.contains(&format!("({} frames;", rows.len())), "{said}");
    let mut phase = 0;
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r["step"].as_u64(), Some(i as u64), "row {i}: {r}");
        let p = r["env_phase"].as_u64().unwrap();
        assert!(
            p >= phase && p <= phases,
            "row {i}: phase {p} after {phase}"
        );
        phase = p;
        assert_eq!(r["obs"].as_array().unwrap().len(), obs_dim, "row {i}");
        assert!(r["target_distance"].as_f64().unwrap() >= 0.0, "row {i}");
    }
    assert_eq!(phase == phases, said.contains(": solved"), "{said}");
    assert_eq!(write().1, text, "a second trace differs");
    // the same episode traced with a config key changed for the recording:
    // the flat protocol starts from the same state
    let said = record_episode_0(dir, &jsonl, &["--set", "trainer.depth=0"]);
    let flat = std::fs::read_to_string(&jsonl).unwrap();
    let first = |t: &str| serde_json::from_str::<Value>(t.lines().next().unwrap()).unwrap();
    assert_eq!(first(&flat)["obs"], first(&text)["obs"], "{said}");
    let out = eatc()
        .args(["render", &dir.display().to_string(), "--episode", "0"])
        .args([
            "--set",
            "trainer.deptj=0",
            "--out",
            &jsonl.display().to_string(),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("deptj"), "{err}");
    let out = eatc()
        .args(["render", &dir.display().to_string()])
        .args(["--out", &jsonl.display().to_string()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("--episode N"),
        "{err}"
    );
}

/// An evaluation row (the others are training-statistics rows).
fn is_eval(row: &serde_json::Map<String, Value>) -> bool {
    row.contains_key("charts/success_heldout_env")
}

/// The scalars of every TensorBoard event file in `dir`: (tag, step, value),
/// decoded from the TFRecord framing and the `Event`/`Summary` fields the
/// writer uses (step = field 2, summary = 5, value = 1 with tag = 1 and
/// simple_value = 2).
fn event_scalars(dir: &Path) -> Vec<(String, u64, f32)> {
    fn varint(b: &[u8], i: &mut usize) -> u64 {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let byte = b[*i];
            *i += 1;
            v |= u64::from(byte & 0x7f) << shift;
            if byte & 0x80 == 0 {
                break;
            }
        }
        v
    }
    // (field, wire type, payload) of a message
    fn fields(b: &[u8]) -> Vec<(u64, u64, &[u8], u64)> {
        let (mut i, mut out) = (0, Vec::new());
        while i < b.len() {
            let key = varint(b, &mut i);
            let (field, wire) = (key >> 3, key & 7);
            let (start, len, num) = match wire {
                0 => {
                    let v = varint(b, &mut i);
                    (i, 0, v)
                }
                1 => (i, 8, 0),
                2 => {
                    let n = varint(b, &mut i) as usize;
                    (i, n, 0)
                }
                5 => (i, 4, 0),
                w => panic!("wire type {w}"),
            };
            i = start + len;
            out.push((field, wire, &b[start..start + len], num));
        }
        out
    }
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if !path
            .file_name()
            .unwrap()
            .to_string_lossy()
            .starts_with("events.out.tfevents")
        {
            continue;
        }
        let bytes = std::fs::read(&path).unwrap();
        let mut i = 0;
        while i < bytes.len() {
            let len = u64::from_le_bytes(bytes[i..i + 8].try_into().unwrap()) as usize;
            let event = &bytes[i + 12..i + 12 + len];
            i += 12 + len + 4;
            let f = fields(event);
            let step = f.iter().find(|x| x.0 == 2).map_or(0, |x| x.3);
            for summary in f.iter().filter(|x| x.0 == 5) {
                for value in fields(summary.2).iter().filter(|x| x.0 == 1) {
                    let v = fields(value.2);
                    let tag = v.iter().find(|x| x.0 == 1).unwrap().2;
                    let val = v.iter().find(|x| x.0 == 2).unwrap().2;
                    out.push((
                        String::from_utf8(tag.to_vec()).unwrap(),
                        step,
                        f32::from_le_bytes(val.try_into().unwrap()),
                    ));
                }
            }
        }
    }
    out
}

/// A smoke run (`trainer.log_every = 100`) has training-statistics rows
/// between its evaluation rows: learner statistics and `perf/sps`, no
/// evaluation metrics or counters, one per 100-step interval crossed; each
/// row's values are TensorBoard scalars at its step. (Flat SAC: a task is at
/// most 2 episodes × 200 steps, so the 1200 steps between the two
/// evaluations take at least three tasks.)
#[test]
fn training_statistics_rows_lie_between_evaluations() {
    let dir = tmp("log-every");
    run(eatc().args(train_args("gridworld-hunting", &dir)).args([
        "--method",
        "sac",
        "--set",
        "trainer.eval_every=1200",
    ]));
    let rows = metrics(&dir);
    let dir = dir.as_path();
    let steps = |r: &serde_json::Map<String, Value>| r["env_steps"].as_u64().unwrap();
    let training: Vec<_> = rows.iter().filter(|r| !is_eval(r)).collect();
    assert!(training.len() >= 2, "{} training rows", training.len());
    for r in &training {
        assert!(r.contains_key("perf/sps"), "{r:?}");
        assert!(!r.contains_key("eg/infeasible_rate"), "{r:?}");
        assert!(r.keys().all(|k| !k.starts_with("charts/")), "{r:?}");
    }
    for w in rows.windows(2) {
        let (a, b) = (steps(&w[0]), steps(&w[1]));
        assert!(
            b / 100 > a / 100,
            "rows at {a} then {b}: not a new interval"
        );
    }
    // a training row strictly between two evaluation rows
    let evals: Vec<u64> = rows.iter().filter(|r| is_eval(r)).map(steps).collect();
    assert!(training
        .iter()
        .any(|r| evals.windows(2).any(|e| e[0] < steps(r) && steps(r) < e[1])));
    let loss = "losses/agent_critic_loss";
    let with_loss: Vec<(u64, f64)> = rows
        .iter()
        .filter_map(|r| Some((steps(r), r.get(loss)?.as_f64()?)))
        .collect();
    assert!(
        training.iter().any(|r| r.contains_key(loss)),
        "no training row has {loss}"
    );
    let scalars = event_scalars(dir);
    let logged: Vec<(u64, f64)> = scalars
        .iter()
        .filter(|(t, _, _)| t == loss)
        .map(|(_, s, v)| (*s, f64::from(*v)))
        .collect();
    assert_eq!(logged.len(), with_loss.len(), "{loss} scalars");
    for ((s, v), (ws, wv)) in logged.iter().zip(&with_loss) {
        assert_eq!(s, ws);
        assert!((v - wv).abs() <= 1e-6 * wv.abs().max(1.0), "{v} vs {wv}");
    }
    let sps_steps: Vec<u64> = scalars
        .iter()
        .filter(|(t, _, _)| t == "perf/sps")
        .map(|(_, s, _)| *s)
        .collect();
    assert_eq!(sps_steps, rows.iter().map(steps).collect::<Vec<_>>());
    // the csv holds the evaluation rows only
    let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    assert_eq!(csv.lines().count(), evals.len() + 1);
}

/// Metrics without the wall-clock ones, for run-to-run comparisons.
fn deterministic(rows: Vec<serde_json::Map<String, Value>>) -> Vec<serde_json::Map<String, Value>> {
    rows.into_iter()
        .map(|mut r| {
            r.retain(|k, _| k != "wall_time" && !k.starts_with("perf/"));
            r
        })
        .collect()
}

#[test]
fn smoke_run_writes_a_complete_run_folder() {
    let dir = tmp("folder");
    let out = run(eatc()
        .args(train_args("gridworld-hunting", &dir))
        .args(["--seed", "1"]));
    assert!(String::from_utf8_lossy(&out.stdout).contains("success on new environments"));
    for f in [
        "config.toml",
        "meta.json",
        "metrics.jsonl",
        "metrics.csv",
        "summary.json",
        "checkpoint/COMPLETE",
    ] {
        assert!(dir.join(f).exists(), "missing {f}");
    }
    let cfg = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    assert!(
        cfg.contains("method = \"eatc\"") && cfg.contains("[planner]") && cfg.contains("[sac]"),
        "resolved config: {cfg}"
    );
    // the revision the binary was built from (built inside this checkout)
    let meta: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("meta.json")).unwrap()).unwrap();
    let rev = meta["git_revision"].as_str().unwrap();
    let hex = rev.trim_end_matches("-dirty");
    assert!(
        rev == "unknown" || (hex.len() == 40 && hex.chars().all(|c| c.is_ascii_hexdigit())),
        "git_revision {rev}"
    );
    let rows = metrics(&dir);
    assert!(rows.len() >= 2, "an evaluation at step 0 and at the end");
    let last = rows.last().unwrap();
    for key in [
        "env_steps",
        "charts/success_heldout_env",
        "charts/success_heldout_task",
        "eg/infeasible_rate",
        "planner/replans",
        "planner/cost_measured_l0",
    ] {
        assert!(last.contains_key(key), "metrics lack {key}: {last:?}");
    }
    // the csv has a header and a line per evaluation row
    let evals = rows.iter().filter(|r| is_eval(r)).count();
    let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    assert_eq!(csv.lines().count(), evals + 1);
    // eval on the finished run prints a report
    let ev = run(eatc().args(["eval", &dir.display().to_string(), "--episodes", "2"]));
    let report: Value = serde_json::from_slice(&ev.stdout).unwrap();
    assert_eq!(report["heldout_env"]["tasks"], 2);
    // the same agent under the flat protocol (no sub-goals)
    let ev = run(eatc().args([
        "eval",
        &dir.display().to_string(),
        "--episodes",
        "2",
        "--depth",
        "0",
    ]));
    let flat: Value = serde_json::from_slice(&ev.stdout).unwrap();
    assert_eq!(flat["heldout_task"]["tasks"], 2);
    // a config key set for the evaluation only: the same flat protocol, and
    // the run's own config.toml is left as it was
    let before = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    let ev = run(eatc().args([
        "eval",
        &dir.display().to_string(),
        "--episodes",
        "2",
        "--set",
        "trainer.depth=0",
    ]));
    let set: Value = serde_json::from_slice(&ev.stdout).unwrap();
    assert_eq!(set, flat, "--set trainer.depth=0 is the flat protocol");
    assert_eq!(
        std::fs::read_to_string(dir.join("config.toml")).unwrap(),
        before
    );
    for (bad, named) in [
        ("trainer.deptj=0", "deptj"),
        ("trainer.depth=deep", "trainer.depth"),
        ("run.env=pusher", "--set run.env=pusher"),
    ] {
        let out = eatc()
            .args(["eval", &dir.display().to_string(), "--set", bad])
            .output()
            .unwrap();
        assert!(!out.status.success(), "--set {bad} was accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(named), "--set {bad}: {err}");
    }
    let deep = eatc()
        .args(["eval", &dir.display().to_string(), "--depth", "9"])
        .output()
        .unwrap();
    assert!(!deep.status.success());
    assert!(
        String::from_utf8_lossy(&deep.stderr).contains("trainer.depth = 9"),
        "{}",
        String::from_utf8_lossy(&deep.stderr)
    );
    // the last episode's sub-goal tree drawn over its environment, layer by
    // layer: where the generator changed E_0, its changes over E_0's layout
    // (which layers it changed is up to the run: a proposal may be a no-op or
    // reverted as infeasible)
    let state: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("checkpoint/trainer.json")).unwrap(),
    )
    .unwrap();
    let theta0 = &state["last_theta0"];
    let layers = state["last_theta"]
        .as_array()
        .expect("last_theta per layer");
    let png = dir.with_extension("png");
    let mut drew_changes = 0;
    for (k, theta) in layers.iter().enumerate() {
        let drawn = run(eatc().args([
            "render",
            &dir.display().to_string(),
            "--layer",
            &k.to_string(),
            "--out",
            &png.display().to_string(),
        ]));
        assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
        let said = String::from_utf8_lossy(&drawn.stdout);
        if theta.is_null() || theta == theta0 {
            assert!(
                said.contains("no generator changes recorded"),
                "layer {k}: {said}"
            );
        } else if said.contains(&format!("parameters in layer {k}; E_0 outlined")) {
            drew_changes += 1;
        } else {
            // changed, but not drawable from the task's start state
            assert!(
                said.contains("infeasible from the task's start"),
                "layer {k}: {said}"
            );
        }
    }
    assert!(drew_changes > 0, "no layer drew the generator's changes");
    // a run folder is never overwritten without --force
    let again = eatc()
        .args(train_args("gridworld-hunting", &dir))
        .output()
        .unwrap();
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
}

#[test]
fn config_errors_name_the_key() {
    let dir = tmp("cfg");
    let out = eatc()
        .args(train_args("gridworld-hunting", &dir))
        .args(["--set", "planner.deptj=3"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("planner.deptj"), "{err}");
    let out = eatc()
        .args(train_args("gridworld-hunting", &dir))
        .args(["--set", "trainer.depth=deep"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("trainer.depth"));
    let f = dir.with_extension("toml");
    std::fs::write(&f, "[trainer]\nepisodes = 3\n").unwrap();
    let out = eatc()
        .args(train_args("gridworld-hunting", &dir))
        .args(["--config", &f.display().to_string()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("trainer.episodes") && err.contains(&f.display().to_string()),
        "{err}"
    );
    let out = eatc()
        .args(train_args("gridworld-hunting", &dir))
        .args(["--method", "poet-ish"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("known: eatc, no-eg, no-planner, sac"));
    let out = eatc().args(train_args("maze", &dir)).output().unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("gridworld-hunting"));
}

/// The pusher's generator perturbs the push phase only
/// (`trainer.generator_phases = [1]`, its default), which an untrained
/// agent rarely reaches in a 400-step smoke run: these arguments let it
/// perturb the reach as well, so that the smoke runs show that it proposes.
fn reach_perturbed(env: &str) -> &'static [&'static str] {
    if env == "pusher" {
        &["--set", "trainer.generator_phases=[0,1]"]
    } else {
        &[]
    }
}

#[test]
fn every_benchmark_trains_at_the_smoke_preset_with_every_method() {
    for env in ["gridworld-scavenging", "pusher", "arm"] {
        for method in ["eatc", "sac"] {
            let dir = tmp(&format!("{env}-{method}"));
            run(eatc()
                .args(train_args(env, &dir))
                .args(["--method", method, "--set", "trainer.total_env_steps=400"])
                .args(reach_perturbed(env)));
            let last = metrics(&dir).pop().unwrap();
            let proposals = last["eg/proposals"].as_f64().unwrap();
            assert_eq!(
                proposals > 0.0,
                method == "eatc",
                "{env} {method}: generator proposals {proposals}"
            );
            if method == "eatc" {
                test_episode_animates(&dir);
                // (observation size, key steps) of the registered
                // environment, as `eatc envs` lists them
                let (obs_dim, phases) = match env {
                    "pusher" => (61, 2),
                    "arm" => (43, 1),
                    _ => (338, 2),
                };
                test_episode_traces(&dir, obs_dim, phases);
            }
            if method == "sac" && env == "arm" {
                // a flat method has no tree to test with another depth
                let out = eatc()
                    .args(["eval", &dir.display().to_string(), "--depth", "1"])
                    .output()
                    .unwrap();
                let err = String::from_utf8_lossy(&out.stderr);
                assert!(
                    !out.status.success() && err.contains("method `sac`"),
                    "{err}"
                );
            }
        }
    }
}

/// The baselines of paper §5 (issue 8) run through the same `eatc train` on
/// every benchmark and log the same metrics; the ones that change
/// environments count their proposals (paper Table 9).
#[test]
fn every_baseline_trains_on_every_benchmark_at_the_smoke_preset() {
    let methods = [
        ("sgt-pg", false),
        ("alp-gmm", true),
        ("alp-gmm-all", true),
        ("poet", true),
        ("eatc-eg-poet", true),
        ("ecological", true),
        ("hrl", false),
        ("vds", false),
    ];
    let mut jobs = Vec::new();
    for env in ["gridworld-hunting", "pusher", "arm"] {
        for (method, changes_envs) in methods {
            jobs.push((env, method, changes_envs));
        }
    }
    // two runs at a time (the CI machine has two cores)
    for pair in jobs.chunks(2) {
        let running: Vec<_> = pair
            .iter()
            .map(|(env, method, _)| {
                let dir = tmp(&format!("baseline-{env}-{method}"));
                // POET reproduces every iteration, from any score, so that a short run mutates
                let extra: &[&str] = if *method == "poet" {
                    &[
                        "--set",
                        "poet.n_mutation=1",
                        "--set",
                        "poet.reproduction_threshold=0",
                    ]
                } else {
                    &[]
                };
                let child = eatc()
                    .args(train_args(env, &dir))
                    .args(["--method", method, "--set", "trainer.total_env_steps=400"])
                    .args(extra)
                    .args(reach_perturbed(env))
                    .stdout(std::process::Stdio::piped())
                    .stderr(std::process::Stdio::piped())
                    .spawn()
                    .unwrap();
                (dir, child)
            })
            .collect();
        for ((env, method, changes_envs), (dir, child)) in pair.iter().zip(running) {
            let out = child.wait_with_output().unwrap();
            assert!(
                out.status.success(),
                "{env} {method}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            let rows = metrics(&dir);
            assert!(
                rows.len() >= 2,
                "{env} {method}: evaluations at 0 and the end"
            );
            let last = rows.last().unwrap();
            assert!(last["env_steps"].as_u64().unwrap() >= 400, "{env} {method}");
            for key in ["charts/success_heldout_env", "charts/success_heldout_task"] {
                assert!(last[key].is_number(), "{env} {method}: {key} in {last:?}");
            }
            let proposals: f64 = rows
                .iter()
                // training-statistics rows hold no counters
                .map(|r| {
                    r.get("eg/proposals")
                        .and_then(|v| v.as_f64())
                        .unwrap_or(0.0)
                })
                .sum();
            assert_eq!(
                proposals > 0.0,
                *changes_envs,
                "{env} {method}: environment changes proposed {proposals}"
            );
            assert!(dir.join("checkpoint/COMPLETE").exists(), "{env} {method}");
        }
    }
}

#[test]
fn a_killed_run_resumes_to_the_same_result() {
    // the uninterrupted reference
    let full = tmp("resume-full");
    let extra = [
        "--seed",
        "4",
        "--set",
        "trainer.total_env_steps=3000",
        "--set",
        "trainer.checkpoint_every=300",
    ];
    run(eatc()
        .args(train_args("gridworld-salad", &full))
        .args(extra));
    // the same run, killed with SIGKILL after its first checkpoint
    let killed = tmp("resume-killed");
    let mut child = eatc()
        .args(train_args("gridworld-salad", &killed))
        .args(extra)
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !killed.join("checkpoint/COMPLETE").exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no checkpoint appeared"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL on Unix
    child.wait().unwrap();
    assert!(
        !killed.join("summary.json").exists(),
        "the run was killed before it finished"
    );
    run(eatc().args([
        "train",
        "--quiet",
        "--resume",
        &killed.display().to_string(),
    ]));
    assert_eq!(
        deterministic(metrics(&killed)),
        deterministic(metrics(&full))
    );
    let s = |d: &Path| -> Value {
        serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap()
    };
    assert_eq!(s(&killed)["eval"], s(&full)["eval"]);
}

#[test]
fn a_truncated_checkpoint_is_a_clear_error_and_keeps_the_results() {
    let dir = tmp("corrupt");
    run(eatc()
        .args(train_args("gridworld-hunting", &dir))
        .args(["--set", "trainer.total_env_steps=400"]));
    let before = std::fs::read_to_string(dir.join("metrics.jsonl")).unwrap();
    let f = dir.join("checkpoint/agent/actor.safetensors");
    let f = if f.exists() {
        f
    } else {
        dir.join("checkpoint/trainer.json")
    };
    let bytes = std::fs::read(&f).unwrap();
    std::fs::write(&f, &bytes[..bytes.len() / 3]).unwrap();
    // a finished run is not resumed at all: give it more steps to train
    let cfg = dir.join("config.toml");
    let text = std::fs::read_to_string(&cfg).unwrap();
    std::fs::write(
        &cfg,
        text.replace("total_env_steps = 400", "total_env_steps = 800"),
    )
    .unwrap();
    let out = eatc()
        .args(["train", "--quiet", "--resume", &dir.display().to_string()])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("checkpoint") && !err.contains("panicked"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("metrics.jsonl")).unwrap(),
        before,
        "earlier results intact"
    );
    let out = eatc()
        .args(["eval", &dir.display().to_string()])
        .output()
        .unwrap();
    assert!(!out.status.success());
}
