//! `cargo xtask sweep`: run every run of a sweep, N at a time, resumably.
//!
//! One `eatc train` process per run. A run folder is *finished* when it holds
//! `summary.json`, *interrupted* when it holds a complete checkpoint
//! (`COMPLETE` in `checkpoint/`, or in `checkpoint.tmp/` or
//! `checkpoint.old/` after a kill mid-write) but no summary (continued with
//! `eatc train --resume`), *busy* while another process holds its lock
//! (`.eatc.lock`; skipped), otherwise started fresh (with `--force` if the
//! folder exists). Each run's output goes to
//! `<sweep>/logs/<method>--<benchmark>--seed-<s>.log` (appended per attempt).
//! A failing run is reported with its log and does not stop the others; a
//! method the `eatc` build rejects is reported as not implemented and its
//! remaining runs on that benchmark are skipped.

use crate::spec::{RunSpec, Sweep};
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use std::collections::{BTreeSet, VecDeque};
use std::fs::{self, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// State of a run folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunState {
    /// `summary.json` exists: nothing to do.
    Finished,
    /// A complete checkpoint exists without a summary: resume.
    Interrupted,
    /// Another process (an `eatc train` of another sweep) holds the run
    /// folder's lock: leave it alone.
    Busy,
    /// The folder exists without a valid checkpoint: start over with `--force`.
    Stale,
    /// No folder yet.
    Absent,
}

/// The state of the run folder `dir`.
pub fn run_state(dir: &Path) -> RunState {
    if is_locked(dir) {
        RunState::Busy
    } else if dir.join("summary.json").is_file() {
        RunState::Finished
    } else if has_checkpoint(dir) {
        RunState::Interrupted
    } else if dir.exists() {
        RunState::Stale
    } else {
        RunState::Absent
    }
}

/// The checkpoint folders `eatc` leaves complete at every instant of a
/// checkpoint write (its `run_dir.rs`): any one with `COMPLETE` will do.
const CHECKPOINT_DIRS: [&str; 3] = ["checkpoint", "checkpoint.tmp", "checkpoint.old"];

/// Whether the run folder holds a complete checkpoint `eatc train --resume`
/// can continue from.
pub fn has_checkpoint(dir: &Path) -> bool {
    CHECKPOINT_DIRS
        .iter()
        .any(|d| dir.join(d).join("COMPLETE").is_file())
}

/// The lock file `eatc train` holds an exclusive OS lock on for a run's life.
const LOCK: &str = ".eatc.lock";

/// Whether another process holds the run folder's lock (tried without
/// waiting, and released at once).
pub fn is_locked(dir: &Path) -> bool {
    let Ok(f) = OpenOptions::new()
        .read(true)
        .write(true)
        .open(dir.join(LOCK))
    else {
        return false;
    };
    match fs4::FileExt::try_lock(&f) {
        Ok(()) => {
            let _ = fs4::FileExt::unlock(&f);
            false
        }
        Err(fs4::TryLockError::WouldBlock) => true,
        Err(fs4::TryLockError::Error(_)) => false,
    }
}

/// The pid in a run folder's lock file.
fn lock_holder(dir: &Path) -> Option<u32> {
    fs::read_to_string(dir.join(LOCK)).ok()?.trim().parse().ok()
}

/// How one attempt of a run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Exit {
    /// Exit status was success.
    pub success: bool,
    /// The exit code (None when killed by a signal).
    pub code: Option<i32>,
}

/// Starts `eatc` with arguments, output to a log file. A trait so tests can
/// run the sweep logic with a fake trainer.
pub trait Runner: Sync {
    /// Run `eatc <args>`, appending stdout and stderr to `log`, and wait.
    fn run(&self, args: &[String], log: &Path) -> Result<Exit>;
}

/// Runs a real executable (the `eatc` binary or a stand-in script).
#[derive(Debug, Clone)]
pub struct ProcessRunner {
    /// The executable.
    pub exe: PathBuf,
}

impl Runner for ProcessRunner {
    fn run(&self, args: &[String], log: &Path) -> Result<Exit> {
        let out = OpenOptions::new()
            .create(true)
            .append(true)
            .open(log)
            .with_context(|| format!("opening log {}", log.display()))?;
        let err = out.try_clone()?;
        let status = Command::new(&self.exe)
            .args(args)
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .status()
            .with_context(|| format!("starting {}", self.exe.display()))?;
        Ok(Exit {
            success: status.success(),
            code: status.code(),
        })
    }
}

/// What happened to one run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// Already finished before this sweep invocation.
    Skipped,
    /// Ran (fresh or resumed) and finished.
    Done {
        /// It continued from a checkpoint.
        resumed: bool,
    },
    /// The run failed; see its log.
    Failed {
        /// Exit code, if any.
        code: Option<i32>,
        /// Why (exit code, missing summary, ...).
        reason: String,
    },
    /// The `eatc` build does not implement the method.
    NotImplemented,
    /// Another process was writing the run folder: left alone.
    Busy {
        /// That process, if its lock file names it.
        pid: Option<u32>,
    },
}

/// Result of one run.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// The run.
    pub run: RunSpec,
    /// Its log.
    pub log: PathBuf,
    /// What happened.
    pub outcome: Outcome,
}

/// Options of [`execute`].
#[derive(Debug, Clone)]
pub struct ExecOptions {
    /// Runs at once.
    pub jobs: usize,
    /// Show a progress bar on stderr (when it is a terminal).
    pub progress: bool,
}

/// Results of a whole sweep.
#[derive(Debug, Clone)]
pub struct SweepResult {
    /// One per run, in sweep order.
    pub runs: Vec<RunResult>,
}

impl SweepResult {
    /// Runs with this outcome predicate.
    pub fn count(&self, f: impl Fn(&Outcome) -> bool) -> usize {
        self.runs.iter().filter(|r| f(&r.outcome)).count()
    }

    /// Runs that failed.
    pub fn failed(&self) -> Vec<&RunResult> {
        self.runs
            .iter()
            .filter(|r| matches!(r.outcome, Outcome::Failed { .. }))
            .collect()
    }

    /// Methods the build does not implement.
    pub fn not_implemented(&self) -> BTreeSet<String> {
        self.runs
            .iter()
            .filter(|r| r.outcome == Outcome::NotImplemented)
            .map(|r| r.run.method.clone())
            .collect()
    }
}

/// The sweep folder: `<root>/<name>`.
pub fn sweep_dir(root: &Path, sweep: &Sweep) -> PathBuf {
    root.join(&sweep.name)
}

/// Write `sweep.toml` (the sweep file as used) into the sweep folder, warning
/// when it differs from a previous invocation's copy.
pub fn record_spec(dir: &Path, sweep: &Sweep) -> Result<()> {
    fs::create_dir_all(dir.join("logs"))
        .with_context(|| format!("creating {}", dir.join("logs").display()))?;
    let path = dir.join("sweep.toml");
    let Ok(old) = fs::read_to_string(&path) else {
        return fs::write(&path, &sweep.source)
            .with_context(|| format!("writing {}", path.display()));
    };
    if old == sweep.source {
        return Ok(());
    }
    // sweep.toml keeps the settings the first runs were made with; each
    // different version of the file is kept beside it (sweep-2.toml, ...)
    let mut n = 2;
    let newer = loop {
        let p = dir.join(format!("sweep-{n}.toml"));
        match fs::read_to_string(&p) {
            Ok(t) if t == sweep.source => break None,
            Ok(_) => n += 1,
            Err(_) => break Some(p),
        }
    };
    if let Some(p) = &newer {
        fs::write(p, &sweep.source).with_context(|| format!("writing {}", p.display()))?;
    }
    eprintln!(
        "warning: {} differs from the sweep file; finished runs keep their old settings \
         (delete them or use a new sweep name to redo them); {} is left as it was and this \
         version is recorded as {}",
        path.display(),
        path.display(),
        newer
            .unwrap_or_else(|| dir.join(format!("sweep-{n}.toml")))
            .display()
    );
    Ok(())
}

/// Whether the log text of a failed attempt says the method is unknown to
/// this `eatc` build (a clap "invalid value" for `--method`, or the binary's
/// own "not implemented"/"unknown method" message).
pub fn says_not_implemented(log: &str, method: &str) -> bool {
    let l = log.to_ascii_lowercase();
    let mentions = l.contains(&method.to_ascii_lowercase());
    l.contains("not implemented")
        || l.contains("unimplemented")
        || (mentions
            && (l.contains("unknown method")
                || l.contains("unsupported method")
                || (l.contains("invalid value") && l.contains("--method"))))
}

fn read_from(path: &Path, offset: u64) -> String {
    let mut s = String::new();
    if let Ok(mut f) = fs::File::open(path) {
        if f.seek(SeekFrom::Start(offset)).is_ok() {
            let _ = f.read_to_string(&mut s);
        }
    }
    s
}

/// How far a running run is: the last `env_steps` of its `metrics.jsonl`
/// over `trainer.total_env_steps` of its `config.toml` (None before both exist).
pub fn run_progress(dir: &Path) -> Option<f64> {
    let cfg: toml::Table =
        toml::from_str(&fs::read_to_string(dir.join("config.toml")).ok()?).ok()?;
    let total = cfg.get("trainer")?.get("total_env_steps")?.as_integer()? as f64;
    let mut f = fs::File::open(dir.join("metrics.jsonl")).ok()?;
    let len = f.metadata().ok()?.len();
    f.seek(SeekFrom::Start(len.saturating_sub(8192))).ok()?;
    let mut tail = String::new();
    f.read_to_string(&mut tail).ok()?;
    let steps = tail.lines().rev().find_map(|l| {
        serde_json::from_str::<serde_json::Value>(l)
            .ok()?
            .get("env_steps")?
            .as_f64()
    })?;
    (total > 0.0).then(|| (steps / total).clamp(0.0, 1.0))
}

fn fmt_dur(d: Duration) -> String {
    let s = d.as_secs();
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, (s / 60) % 60)
    } else if s >= 60 {
        format!("{}m{:02}s", s / 60, s % 60)
    } else {
        format!("{:.1}s", d.as_secs_f64())
    }
}

struct Shared {
    queue: VecDeque<usize>,
    running: BTreeSet<usize>,
    finished: usize,
    /// (method, benchmark) pairs the build rejected.
    unsupported: BTreeSet<(String, String)>,
    results: Vec<Option<Outcome>>,
}

/// Run one run (fresh or resumed) to its end.
fn run_one(
    sweep: &Sweep,
    run: &RunSpec,
    dir: &Path,
    log: &Path,
    runner: &dyn Runner,
) -> Result<Outcome> {
    let state = run_state(dir);
    let (args, resumed) = match state {
        RunState::Finished => return Ok(Outcome::Skipped),
        RunState::Busy => {
            return Ok(Outcome::Busy {
                pid: lock_holder(dir),
            })
        }
        RunState::Interrupted => (sweep.resume_args(dir), true),
        RunState::Stale => (sweep.train_args(run, dir, true), false),
        RunState::Absent => (sweep.train_args(run, dir, false), false),
    };
    if let Some(parent) = dir.parent() {
        fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
    }
    {
        let mut f = OpenOptions::new()
            .create(true)
            .append(true)
            .open(log)
            .with_context(|| format!("opening log {}", log.display()))?;
        writeln!(
            f,
            "=== xtask sweep: {} ({}) — eatc {}",
            run.label(),
            if resumed { "resume" } else { "fresh" },
            args.join(" ")
        )?;
    }
    // the attempt's own output starts after the header
    let start = fs::metadata(log).map(|m| m.len()).unwrap_or(0);
    let exit = runner.run(&args, log)?;
    if exit.success {
        if run_state(dir) == RunState::Finished {
            return Ok(Outcome::Done { resumed });
        }
        return Ok(Outcome::Failed {
            code: exit.code,
            reason: "exited 0 but wrote no summary.json".into(),
        });
    }
    let text = read_from(log, start);
    if says_not_implemented(&text, &run.method) {
        return Ok(Outcome::NotImplemented);
    }
    Ok(Outcome::Failed {
        code: exit.code,
        reason: match exit.code {
            Some(c) => format!("exit code {c}"),
            None => "killed by a signal".into(),
        },
    })
}

/// Run the sweep's runs into `<root>/<sweep>/`, `opts.jobs` at a time.
pub fn execute(
    sweep: &Sweep,
    root: &Path,
    runner: &dyn Runner,
    opts: &ExecOptions,
) -> Result<SweepResult> {
    let dir = sweep_dir(root, sweep);
    record_spec(&dir, sweep)?;
    let runs = sweep.runs();
    let mut results: Vec<Option<Outcome>> = vec![None; runs.len()];
    let mut queue = VecDeque::new();
    for (i, r) in runs.iter().enumerate() {
        if run_state(&r.dir(&dir)) == RunState::Finished {
            results[i] = Some(Outcome::Skipped);
        } else {
            queue.push_back(i);
        }
    }
    let todo = queue.len();
    let done_before = runs.len() - todo;
    // the bar counts thousandths of runs, so running runs advance it
    let bar = if opts.progress {
        ProgressBar::new(todo as u64 * 1000)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix} [{elapsed_precise}] {bar:30} {percent:>3}% of {msg} (eta {eta})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_prefix(sweep.name.clone());
    let say = |line: String| {
        if bar.is_hidden() {
            eprintln!("{line}");
        } else {
            bar.println(line);
        }
    };
    say(format!(
        "sweep {}: {} runs ({} finished already, {} to run), {} at a time",
        sweep.name,
        runs.len(),
        done_before,
        todo,
        opts.jobs.max(1)
    ));
    let shared = Mutex::new(Shared {
        queue,
        running: BTreeSet::new(),
        finished: 0,
        unsupported: BTreeSet::new(),
        results,
    });
    let lock = || shared.lock().unwrap_or_else(|e| e.into_inner());
    let workers = opts.jobs.max(1).min(todo.max(1));
    let first_error: Mutex<Option<anyhow::Error>> = Mutex::new(None);
    let stop = AtomicBool::new(false);
    let refresh = || {
        let (finished, running): (usize, Vec<usize>) = {
            let g = lock();
            (g.finished, g.running.iter().copied().collect())
        };
        let mut pos = finished as f64;
        let mut parts = Vec::new();
        for i in running {
            let p = run_progress(&runs[i].dir(&dir));
            pos += p.unwrap_or(0.0);
            parts.push(match p {
                Some(p) => format!("{} {:.0}%", runs[i].label(), 100.0 * p),
                None => runs[i].label(),
            });
        }
        bar.set_position((pos * 1000.0) as u64);
        bar.set_message(format!(
            "{todo} runs, {finished} done; running: {}",
            if parts.is_empty() {
                "-".to_string()
            } else {
                parts.join(", ")
            }
        ));
    };
    std::thread::scope(|s| {
        if !bar.is_hidden() {
            s.spawn(|| {
                while !stop.load(Ordering::Relaxed) {
                    refresh();
                    std::thread::sleep(Duration::from_millis(500));
                }
            });
        }
        let mut handles = Vec::new();
        for _ in 0..workers {
            handles.push(s.spawn(|| loop {
                let (i, skip) = {
                    let mut g = lock();
                    let Some(i) = g.queue.pop_front() else { break };
                    let key = (runs[i].method.clone(), runs[i].benchmark.clone());
                    let skip = g.unsupported.contains(&key);
                    if !skip {
                        g.running.insert(i);
                    }
                    (i, skip)
                };
                let run = &runs[i];
                let rdir = run.dir(&dir);
                let log = run.log(&dir);
                let t0 = Instant::now();
                let outcome = if skip {
                    Outcome::NotImplemented
                } else {
                    match run_one(sweep, run, &rdir, &log, runner) {
                        Ok(o) => o,
                        Err(e) => {
                            let reason = format!("{e:#}");
                            let mut fe = first_error.lock().unwrap_or_else(|e| e.into_inner());
                            if fe.is_none() {
                                *fe = Some(e);
                            }
                            Outcome::Failed { code: None, reason }
                        }
                    }
                };
                let k = {
                    let mut g = lock();
                    g.running.remove(&i);
                    g.finished += 1;
                    if outcome == Outcome::NotImplemented {
                        g.unsupported
                            .insert((run.method.clone(), run.benchmark.clone()));
                    }
                    g.finished
                };
                let line = match &outcome {
                    Outcome::Done { resumed } => format!(
                        "[{k}/{todo}] ok   {} ({}{})",
                        run.label(),
                        fmt_dur(t0.elapsed()),
                        if *resumed { ", resumed" } else { "" }
                    ),
                    Outcome::Failed { reason, .. } => format!(
                        "[{k}/{todo}] FAIL {} ({reason}); log: {}",
                        run.label(),
                        log.display()
                    ),
                    Outcome::Busy { pid } => format!(
                        "[{k}/{todo}] busy {}: in use by {} (its .eatc.lock); skipped",
                        run.label(),
                        pid.map_or_else(
                            || "another process".to_string(),
                            |p| format!("process {p}")
                        )
                    ),
                    Outcome::NotImplemented if !skip => format!(
                        "[{k}/{todo}] n/a  {}: method `{}` is not implemented by this eatc build \
                         (for {}); skipping its other runs there (log: {})",
                        run.label(),
                        run.method,
                        run.benchmark,
                        log.display()
                    ),
                    _ => String::new(),
                };
                if !line.is_empty() {
                    say(line);
                }
                let mut g = lock();
                g.results[i] = Some(outcome);
            }));
        }
        for h in handles {
            let _ = h.join();
        }
        stop.store(true, Ordering::Relaxed);
    });
    bar.finish_and_clear();
    if let Some(e) = first_error.into_inner().unwrap_or_else(|e| e.into_inner()) {
        // an I/O problem of the sweep itself (not of a run): surface it
        eprintln!("warning: {e:#}");
    }
    let results = shared
        .into_inner()
        .unwrap_or_else(|e| e.into_inner())
        .results;
    Ok(SweepResult {
        runs: runs
            .into_iter()
            .zip(results)
            .map(|(run, o)| RunResult {
                log: run.log(&dir),
                outcome: o.unwrap_or(Outcome::Failed {
                    code: None,
                    reason: "not run".into(),
                }),
                run,
            })
            .collect(),
    })
}

/// A one-screen summary of a sweep result.
pub fn summary_text(sweep: &Sweep, res: &SweepResult) -> String {
    let mut s = String::new();
    let skipped = res.count(|o| *o == Outcome::Skipped);
    let done = res.count(|o| matches!(o, Outcome::Done { .. }));
    let resumed = res.count(|o| *o == Outcome::Done { resumed: true });
    let failed = res.failed();
    let na = res.count(|o| *o == Outcome::NotImplemented);
    let busy = res.count(|o| matches!(o, Outcome::Busy { .. }));
    s.push_str(&format!(
        "sweep {}: {} runs — {} ran ({} resumed), {} already finished, {} failed, {} not implemented{}\n",
        sweep.name,
        res.runs.len(),
        done,
        resumed,
        skipped,
        failed.len(),
        na,
        if busy > 0 {
            format!(", {busy} skipped as in use by another process")
        } else {
            String::new()
        }
    ));
    for f in &failed {
        if let Outcome::Failed { reason, .. } = &f.outcome {
            s.push_str(&format!(
                "  failed: {} ({reason}); log: {}\n",
                f.run.label(),
                f.log.display()
            ));
        }
    }
    for m in res.not_implemented() {
        s.push_str(&format!(
            "  method `{m}`: not implemented by this eatc build ({} runs)\n",
            res.runs
                .iter()
                .filter(|r| r.run.method == m && r.outcome == Outcome::NotImplemented)
                .count()
        ));
    }
    s
}

/// A plan listing (for `--dry-run`): each run, its state and its command.
pub fn plan_text(sweep: &Sweep, root: &Path) -> String {
    let dir = sweep_dir(root, sweep);
    let mut s = String::new();
    for r in sweep.runs() {
        let d = r.dir(&dir);
        let (state, args) = match run_state(&d) {
            RunState::Finished => ("finished", Vec::new()),
            RunState::Busy => ("busy", Vec::new()),
            RunState::Interrupted => ("resume", sweep.resume_args(&d)),
            RunState::Stale => ("restart", sweep.train_args(&r, &d, true)),
            RunState::Absent => ("new", sweep.train_args(&r, &d, false)),
        };
        s.push_str(&format!("{:9} {}", state, r.label()));
        if !args.is_empty() {
            s.push_str(&format!("  eatc {}", args.join(" ")));
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{fake_train, temp_dir, SMOKE};
    use std::sync::atomic::AtomicUsize;

    /// A stand-in for `eatc`: writes the run folder as `eatc train` would,
    /// counting invocations; `fail` names a method that exits 1, `reject` one
    /// rejected like an unknown clap value, `die_after` stops a fresh run
    /// after writing its checkpoint (as if killed).
    struct Fake {
        calls: AtomicUsize,
        resumes: AtomicUsize,
        fail: Option<&'static str>,
        reject: Option<&'static str>,
        die_after_checkpoint: bool,
    }

    impl Fake {
        fn new() -> Fake {
            Fake {
                calls: AtomicUsize::new(0),
                resumes: AtomicUsize::new(0),
                fail: None,
                reject: None,
                die_after_checkpoint: false,
            }
        }
    }

    impl Runner for Fake {
        fn run(&self, args: &[String], log: &Path) -> Result<Exit> {
            self.calls.fetch_add(1, Ordering::SeqCst);
            let get = |flag: &str| {
                args.iter()
                    .position(|a| a == flag)
                    .map(|i| args[i + 1].clone())
            };
            if let Some(dir) = get("--resume") {
                self.resumes.fetch_add(1, Ordering::SeqCst);
                let dir = PathBuf::from(dir);
                assert!(dir.join("checkpoint/COMPLETE").is_file());
                fake_train(&dir, 0, 1.0)?;
                return Ok(Exit {
                    success: true,
                    code: Some(0),
                });
            }
            let method = get("--method").unwrap();
            let mut f = OpenOptions::new().append(true).open(log)?;
            if Some(method.as_str()) == self.reject {
                writeln!(f, "error: invalid value '{method}' for '--method <METHOD>'")?;
                return Ok(Exit {
                    success: false,
                    code: Some(2),
                });
            }
            if Some(method.as_str()) == self.fail {
                writeln!(f, "error: the trainer diverged")?;
                return Ok(Exit {
                    success: false,
                    code: Some(1),
                });
            }
            let dir = PathBuf::from(get("--out").unwrap());
            if dir.exists() {
                assert!(
                    args.contains(&"--force".to_string()),
                    "existing folder needs --force"
                );
                fs::remove_dir_all(&dir)?;
            }
            let seed: u64 = get("--seed").unwrap().parse()?;
            fs::create_dir_all(dir.join("checkpoint"))?;
            fs::write(dir.join("checkpoint/COMPLETE"), "")?;
            if self.die_after_checkpoint {
                return Ok(Exit {
                    success: false,
                    code: None,
                });
            }
            fake_train(&dir, seed, 1.0)?;
            Ok(Exit {
                success: true,
                code: Some(0),
            })
        }
    }

    fn opts(jobs: usize) -> ExecOptions {
        ExecOptions {
            jobs,
            progress: false,
        }
    }

    #[test]
    fn a_sweep_run_twice_does_the_work_once() {
        let root = temp_dir("sweep-twice");
        let sweep = Sweep::parse(SMOKE, "smoke", Path::new(".")).unwrap();
        let fake = Fake::new();
        let r1 = execute(&sweep, &root, &fake, &opts(2)).unwrap();
        let n = sweep.runs().len();
        assert_eq!(n, 2 * 2 * 2);
        assert_eq!(fake.calls.load(Ordering::SeqCst), n);
        assert_eq!(
            r1.count(|o| matches!(o, Outcome::Done { resumed: false })),
            n
        );
        for r in sweep.runs() {
            let d = root
                .join("smoke")
                .join(&r.method)
                .join(&r.benchmark)
                .join(format!("seed-{}", r.seed));
            assert_eq!(run_state(&d), RunState::Finished, "{}", d.display());
        }
        assert!(root.join("smoke/sweep.toml").is_file());
        let r2 = execute(&sweep, &root, &fake, &opts(2)).unwrap();
        assert_eq!(
            fake.calls.load(Ordering::SeqCst),
            n,
            "second sweep ran nothing"
        );
        assert_eq!(r2.count(|o| *o == Outcome::Skipped), n);
    }

    #[test]
    fn a_checkpoint_write_killed_between_its_renames_is_resumed_not_restarted() {
        let root = temp_dir("sweep-renames");
        let d = root.join("run");
        // the state a kill leaves between `checkpoint` -> `checkpoint.old`
        // and `checkpoint.tmp` -> `checkpoint`: two complete copies, neither
        // under the installed name
        for name in ["checkpoint.old", "checkpoint.tmp"] {
            fs::create_dir_all(d.join(name)).unwrap();
            fs::write(d.join(name).join("COMPLETE"), "ok\n").unwrap();
        }
        assert_eq!(run_state(&d), RunState::Interrupted);
        fs::remove_file(d.join("checkpoint.tmp/COMPLETE")).unwrap();
        assert_eq!(run_state(&d), RunState::Interrupted);
        fs::remove_file(d.join("checkpoint.old/COMPLETE")).unwrap();
        assert_eq!(run_state(&d), RunState::Stale);
    }

    #[test]
    fn a_run_another_process_holds_is_skipped() {
        let root = temp_dir("sweep-busy");
        let sweep = Sweep::parse(SMOKE, "smoke", Path::new(".")).unwrap();
        let runs = sweep.runs();
        let sdir = root.join("smoke");
        let busy = runs[0].dir(&sdir);
        fs::create_dir_all(&busy).unwrap();
        let lock = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(true)
            .open(busy.join(LOCK))
            .unwrap();
        fs4::FileExt::try_lock(&lock).unwrap();
        fs::write(busy.join(LOCK), "4242\n").unwrap();
        // a lock held in this process still blocks another open of the file
        assert_eq!(run_state(&busy), RunState::Busy);
        assert!(plan_text(&sweep, &root).contains("busy"));
        let fake = Fake::new();
        let res = execute(&sweep, &root, &fake, &opts(2)).unwrap();
        assert_eq!(res.runs[0].outcome, Outcome::Busy { pid: Some(4242) });
        assert_eq!(fake.calls.load(Ordering::SeqCst), runs.len() - 1);
        assert!(summary_text(&sweep, &res).contains("1 skipped as in use"));
        // released: the next sweep runs it
        fs4::FileExt::unlock(&lock).unwrap();
        drop(lock);
        assert_eq!(run_state(&busy), RunState::Stale);
    }

    #[test]
    fn a_changed_sweep_file_keeps_the_recorded_one() {
        let root = temp_dir("sweep-spec");
        let a = Sweep::parse(SMOKE, "smoke", Path::new(".")).unwrap();
        let changed = SMOKE.replace("seeds = [0, 1]", "seeds = [0, 1, 2]");
        let b = Sweep::parse(&changed, "smoke", Path::new(".")).unwrap();
        let dir = root.join("smoke");
        record_spec(&dir, &a).unwrap();
        record_spec(&dir, &b).unwrap();
        record_spec(&dir, &b).unwrap();
        assert_eq!(
            fs::read_to_string(dir.join("sweep.toml")).unwrap(),
            a.source
        );
        assert_eq!(
            fs::read_to_string(dir.join("sweep-2.toml")).unwrap(),
            b.source
        );
        assert!(!dir.join("sweep-3.toml").exists());
    }

    #[test]
    fn interrupted_runs_resume_and_stale_ones_restart() {
        let root = temp_dir("sweep-resume");
        let sweep = Sweep::parse(SMOKE, "smoke", Path::new(".")).unwrap();
        let killed = Fake {
            die_after_checkpoint: true,
            ..Fake::new()
        };
        let r1 = execute(&sweep, &root, &killed, &opts(1)).unwrap();
        assert_eq!(r1.failed().len(), 8);
        let runs = sweep.runs();
        let sdir = root.join("smoke");
        // one run folder has no valid checkpoint: it restarts with --force
        fs::remove_file(runs[0].dir(&sdir).join("checkpoint/COMPLETE")).unwrap();
        assert_eq!(run_state(&runs[0].dir(&sdir)), RunState::Stale);
        let fake = Fake::new();
        let r2 = execute(&sweep, &root, &fake, &opts(2)).unwrap();
        assert_eq!(fake.resumes.load(Ordering::SeqCst), 7);
        assert_eq!(fake.calls.load(Ordering::SeqCst), 8);
        assert_eq!(r2.count(|o| *o == Outcome::Done { resumed: true }), 7);
        assert_eq!(r2.runs[0].outcome, Outcome::Done { resumed: false });
        let log = fs::read_to_string(runs[1].log(&sdir)).unwrap();
        assert_eq!(log.matches("=== xtask sweep").count(), 2, "{log}");
        assert!(log.contains("(resume)"));
    }

    #[test]
    fn a_failing_run_does_not_stop_the_others_and_names_its_log() {
        let root = temp_dir("sweep-fail");
        let sweep = Sweep::parse(SMOKE, "smoke", Path::new(".")).unwrap();
        let fake = Fake {
            fail: Some("sac"),
            ..Fake::new()
        };
        let res = execute(&sweep, &root, &fake, &opts(2)).unwrap();
        assert_eq!(res.failed().len(), 4);
        assert_eq!(res.count(|o| matches!(o, Outcome::Done { .. })), 4);
        let text = summary_text(&sweep, &res);
        assert!(text.contains("4 failed"), "{text}");
        assert!(
            text.contains("failed: sac/pusher/seed-0 (exit code 1); log: "),
            "{text}"
        );
        assert!(text.contains("logs/sac--pusher--seed-0.log"), "{text}");
        let log = fs::read_to_string(&res.failed()[0].log).unwrap();
        assert!(log.contains("the trainer diverged"));
    }

    #[test]
    fn a_method_the_build_rejects_is_reported_not_implemented() {
        let root = temp_dir("sweep-na");
        let sweep = Sweep::parse(SMOKE, "smoke", Path::new(".")).unwrap();
        let fake = Fake {
            reject: Some("sac"),
            ..Fake::new()
        };
        let res = execute(&sweep, &root, &fake, &opts(1)).unwrap();
        assert_eq!(res.failed().len(), 0);
        assert_eq!(res.count(|o| *o == Outcome::NotImplemented), 4);
        // with one job the first rejection per benchmark stops the
        // method's other runs there: 4 eatc runs + 1 sac per benchmark
        assert_eq!(fake.calls.load(Ordering::SeqCst), 6);
        let text = summary_text(&sweep, &res);
        assert!(
            text.contains("method `sac`: not implemented by this eatc build (4 runs)"),
            "{text}"
        );
    }

    #[test]
    fn progress_of_a_running_run() {
        let d = temp_dir("progress");
        assert_eq!(run_progress(&d), None);
        fs::write(
            d.join("config.toml"),
            "[run]\nseed = 1\n[trainer]\ntotal_env_steps = 400\n",
        )
        .unwrap();
        fs::write(
            d.join("metrics.jsonl"),
            "{\"env_steps\": 100}\n{\"env_steps\": 300, \"x\": 1}\n",
        )
        .unwrap();
        assert_eq!(run_progress(&d), Some(0.75));
    }

    #[test]
    fn not_implemented_detection() {
        assert!(says_not_implemented(
            "error: invalid value 'poet' for '--method <METHOD>'\n",
            "poet"
        ));
        assert!(says_not_implemented(
            "Error: method `hrl` is not implemented yet",
            "hrl"
        ));
        assert!(says_not_implemented(
            "Error: unknown method `vds`; known: eatc",
            "vds"
        ));
        assert!(!says_not_implemented("Error: NaN in critic loss", "eatc"));
        assert!(!says_not_implemented(
            "error: invalid value 'x' for '--seed <SEED>'",
            "eatc"
        ));
    }

    #[test]
    fn the_plan_lists_states_and_commands() {
        let root = temp_dir("sweep-plan");
        let sweep = Sweep::parse(SMOKE, "smoke", Path::new(".")).unwrap();
        let runs = sweep.runs();
        let sdir = root.join("smoke");
        fake_train(&runs[0].dir(&sdir), 0, 1.0).unwrap();
        fs::create_dir_all(runs[1].dir(&sdir).join("checkpoint")).unwrap();
        fs::write(runs[1].dir(&sdir).join("checkpoint/COMPLETE"), "").unwrap();
        let plan = plan_text(&sweep, &root);
        let lines: Vec<_> = plan.lines().collect();
        assert!(
            lines[0].starts_with("finished  eatc/pusher/seed-0"),
            "{plan}"
        );
        assert!(
            lines[1].starts_with("resume    sac/pusher/seed-0  eatc train --resume"),
            "{plan}"
        );
        assert!(
            lines[2].starts_with(
                "new       eatc/gridworld-salad/seed-0  eatc train --env gridworld-salad"
            ),
            "{plan}"
        );
    }
}
