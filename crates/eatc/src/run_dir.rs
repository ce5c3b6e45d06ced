//! A run folder: resolved config, metadata, metrics (JSON lines and CSV),
//! checkpoints, the final summary — and the rules that keep it from being
//! lost or mixed up (docs/RUNS.md):
//!
//! - **Only eatc's folders are replaced.** `--force` replaces a folder only
//!   when every entry in it is one of the files eatc writes and it holds a
//!   `config.toml` or `meta.json`; anything else is refused, naming the
//!   folder and the entries that are not eatc's.
//! - **Nothing is touched before the run is known to start.** A fresh run is
//!   *prepared* ([`RunDir::create`]: checks, lock) and *committed* later
//!   ([`RunDir::commit`]: the old contents cleared, `config.toml` and
//!   `meta.json` written) once every component was built. A run rejected in
//!   between leaves the folder as it was.
//! - **One writer per folder.** A writer holds an exclusive OS lock on
//!   `.eatc.lock` (which holds its pid) for its whole life; a second writer
//!   gets an error naming that pid.
//! - **A complete checkpoint at every instant.** A checkpoint is written into
//!   `checkpoint.tmp/`, marked `COMPLETE`, then swapped in through
//!   `checkpoint.old/`; [`RunDir::checkpoint`] looks at all three, so a kill
//!   between any two filesystem steps leaves one that `--resume`, `eval`
//!   and `xtask sweep` find.

use anyhow::{anyhow, bail, Context, Result};
use serde_json::{Map, Value};
use std::cell::RefCell;
use std::fs;
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};

/// Name of the checkpoint directory and its marker file.
const CKPT: &str = "checkpoint";
const CKPT_DONE: &str = "COMPLETE";
/// The lock file of a run folder (holds the writer's pid).
pub const LOCK: &str = ".eatc.lock";
/// The checkpoint folders, in the order [`RunDir::checkpoint`] prefers them:
/// the installed one, a complete new one not yet installed, the previous one.
const CKPT_DIRS: [&str; 3] = ["checkpoint", "checkpoint.tmp", "checkpoint.old"];
/// Where a checkpoint folder goes to be deleted (never read).
const CKPT_TRASH: &str = "checkpoint.trash";
/// The files eatc writes in a run folder (each also as `.NAME.tmp` while
/// written).
const OWN_FILES: [&str; 5] = [
    "config.toml",
    "meta.json",
    "metrics.jsonl",
    "metrics.csv",
    "summary.json",
];

/// Whether `name` is an entry eatc writes in a run folder.
fn is_own_entry(name: &str) -> bool {
    name == LOCK
        || name == CKPT_TRASH
        || CKPT_DIRS.contains(&name)
        || OWN_FILES.contains(&name)
        || OWN_FILES.iter().any(|f| name == format!(".{f}.tmp"))
        || name.starts_with(crate::tensorboard::FILE_PREFIX)
}

/// The entries of `root` that eatc did not write (sorted), and whether
/// `root` holds eatc's `config.toml` or `meta.json`.
fn survey(root: &Path) -> Result<(Vec<String>, bool, usize)> {
    let mut foreign = Vec::new();
    let mut marker = false;
    let mut entries = 0;
    for e in fs::read_dir(root).with_context(|| format!("reading folder {}", root.display()))? {
        let e = e.with_context(|| format!("reading folder {}", root.display()))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if name == LOCK {
            continue;
        }
        entries += 1;
        if name == "config.toml" || name == "meta.json" {
            marker = true;
        }
        if !is_own_entry(&name) {
            foreign.push(name);
        }
    }
    foreign.sort();
    Ok((foreign, marker, entries))
}

/// The pid written in a run folder's lock file, if any.
pub fn lock_holder(root: &Path) -> Option<u32> {
    fs::read_to_string(root.join(LOCK))
        .ok()
        .and_then(|s| s.trim().parse().ok())
}

/// An exclusive OS lock on a run folder's `.eatc.lock`, released on drop
/// (and by the OS when the process dies).
struct RunLock {
    file: fs::File,
}

impl RunLock {
    /// Take the lock of `root` (which must exist), or fail naming the
    /// process holding it.
    fn take(root: &Path) -> Result<Self> {
        let path = root.join(LOCK);
        let mut file = fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .with_context(|| format!("opening the lock file {}", path.display()))?;
        match fs4::FileExt::try_lock(&file) {
            Ok(()) => {}
            Err(fs4::TryLockError::WouldBlock) => {
                let holder = match lock_holder(root) {
                    Some(pid) => format!("process {pid}"),
                    None => "another process".to_string(),
                };
                bail!(
                    "run folder {} is in use by {holder} (it holds the lock {}); \
                     wait for that run to end or stop it first",
                    root.display(),
                    path.display()
                );
            }
            Err(fs4::TryLockError::Error(e)) => {
                return Err(e).with_context(|| format!("locking {}", path.display()))
            }
        }
        file.set_len(0)
            .and_then(|()| file.rewind())
            .and_then(|()| writeln!(file, "{}", std::process::id()))
            .and_then(|()| file.sync_data())
            .with_context(|| format!("writing the lock file {}", path.display()))?;
        Ok(RunLock { file })
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        // flock belongs to the open file description: unlock explicitly so the
        // lock ends now, whatever else holds a copy of the descriptor
        let _ = fs4::FileExt::unlock(&self.file);
    }
}

/// A fresh run's folder work, done by [`RunDir::commit`].
#[derive(Debug, Default)]
struct Pending {
    /// Clear the folder's old (eatc) contents first (`--force`).
    clear: bool,
    /// The folder was created by [`RunDir::create`] (removed again when the
    /// run never starts).
    created: bool,
    /// Files to write, in order.
    files: Vec<(String, String)>,
}

/// The filesystem steps of a checkpoint write, in order; a test hook runs
/// after each (see [`RunDir::save_checkpoint_with`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CkStep {
    /// A half-installed earlier write was finished.
    Recovered,
    /// Leftover `checkpoint.tmp` / `checkpoint.old` removed.
    Cleaned,
    /// `checkpoint.tmp/` created.
    Created,
    /// The caller filled `checkpoint.tmp/` (and its files were synced).
    Filled,
    /// `checkpoint.tmp/COMPLETE` written.
    Marked,
    /// `checkpoint/` renamed to `checkpoint.old/`.
    Retired,
    /// `checkpoint.tmp/` renamed to `checkpoint/`.
    Installed,
    /// `checkpoint.old/` renamed to the trash.
    Trashed,
    /// The trash deleted.
    Deleted,
}

impl CkStep {
    /// Every step, in order.
    #[cfg(test)]
    pub const ALL: [CkStep; 9] = [
        CkStep::Recovered,
        CkStep::Cleaned,
        CkStep::Created,
        CkStep::Filled,
        CkStep::Marked,
        CkStep::Retired,
        CkStep::Installed,
        CkStep::Trashed,
        CkStep::Deleted,
    ];
}

/// Files of a run folder.
pub struct RunDir {
    root: PathBuf,
    /// Held by writers (train, resume); `None` for readers (eval, render).
    lock: Option<RunLock>,
    pending: RefCell<Option<Pending>>,
    /// The resolved config, written into every checkpoint (`config.toml`).
    snapshot: RefCell<Option<String>>,
}

/// Remove a directory tree by renaming it to the trash first, so that a kill
/// mid-way never leaves a half-deleted folder under a checkpoint name.
fn discard_dir(root: &Path, name: &str) -> Result<()> {
    let dir = root.join(name);
    if !dir.exists() {
        return Ok(());
    }
    let trash = root.join(CKPT_TRASH);
    if trash.exists() {
        fs::remove_dir_all(&trash).with_context(|| format!("removing {}", trash.display()))?;
    }
    fs::rename(&dir, &trash)
        .with_context(|| format!("renaming {} to {}", dir.display(), trash.display()))?;
    fs::remove_dir_all(&trash).with_context(|| format!("removing {}", trash.display()))
}

/// fsync every file below `dir`, then `dir` itself.
fn sync_tree(dir: &Path) -> Result<()> {
    for e in fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))? {
        let p = e?.path();
        if p.is_dir() {
            sync_tree(&p)?;
        } else {
            fs::File::open(&p)
                .and_then(|f| f.sync_all())
                .with_context(|| format!("syncing {}", p.display()))?;
        }
    }
    sync_dir(dir);
    Ok(())
}

/// fsync a directory (its entries); not every platform or filesystem can,
/// and a failure only weakens crash safety against power loss.
fn sync_dir(dir: &Path) {
    if let Ok(f) = fs::File::open(dir) {
        let _ = f.sync_all();
    }
}

/// Whether a metrics row is an evaluation row (it has the test protocol's
/// headline metric, `charts/success_heldout_env`); the others are
/// training-statistics rows (`trainer.log_every`).
pub fn is_eval_row(row: &Map<String, Value>) -> bool {
    row.contains_key("charts/success_heldout_env")
}

impl RunDir {
    /// Prepare a fresh run folder at `root`: nothing in an existing folder
    /// changes until [`RunDir::commit`]. An existing non-empty folder is an
    /// error unless `force`; with `force` it must be a folder eatc made
    /// (only eatc's files, with its `config.toml` or `meta.json`). The
    /// folder is created if missing and locked.
    pub fn create(root: &Path, force: bool) -> Result<Self> {
        let mut clear = false;
        let created = !root.exists();
        if !created {
            if !root.is_dir() {
                bail!("run folder {} exists and is not a folder", root.display());
            }
            let (foreign, marker, entries) = survey(root)?;
            if entries > 0 {
                if !force {
                    bail!(
                        "run folder {} already exists; pass --force to overwrite it or --resume {} to continue it",
                        root.display(),
                        root.display()
                    );
                }
                if !foreign.is_empty() || !marker {
                    let what = if foreign.is_empty() {
                        "it has neither config.toml nor meta.json".to_string()
                    } else {
                        format!(
                            "it holds {} that eatc did not write: {}",
                            if foreign.len() == 1 {
                                "an entry"
                            } else {
                                "entries"
                            },
                            list(&foreign)
                        )
                    };
                    bail!(
                        "refusing to replace {}: --force replaces only a run folder eatc made, and {what}; \
                         choose another --out or remove the folder yourself",
                        root.display()
                    );
                }
                clear = true;
            }
        }
        fs::create_dir_all(root).with_context(|| format!("creating {}", root.display()))?;
        let lock = match RunLock::take(root) {
            Ok(l) => l,
            Err(e) => {
                if created {
                    let _ = fs::remove_file(root.join(LOCK));
                    let _ = fs::remove_dir(root);
                }
                return Err(e);
            }
        };
        Ok(RunDir {
            root: root.to_path_buf(),
            lock: Some(lock),
            pending: RefCell::new(Some(Pending {
                clear,
                created,
                files: Vec::new(),
            })),
            snapshot: RefCell::new(None),
        })
    }

    /// Open an existing run folder to read it (`eval`, `render`): no lock.
    pub fn open(root: &Path) -> Result<Self> {
        if !root.join("config.toml").is_file() {
            bail!("{} is not a run folder (no config.toml)", root.display());
        }
        Ok(RunDir {
            root: root.to_path_buf(),
            lock: None,
            pending: RefCell::new(None),
            snapshot: RefCell::new(None),
        })
    }

    /// Open an existing run folder to continue writing it (`--resume`):
    /// locked, or an error naming the process that holds it.
    pub fn open_locked(root: &Path) -> Result<Self> {
        let mut d = Self::open(root)?;
        d.lock = Some(RunLock::take(root)?);
        Ok(d)
    }

    /// Queue a file for [`RunDir::commit`] (a fresh run's `config.toml`,
    /// `meta.json`); written at once if the folder is already committed.
    pub fn stage(&self, name: &str, text: String) -> Result<()> {
        if let Some(p) = self.pending.borrow_mut().as_mut() {
            p.files.push((name.to_string(), text));
            return Ok(());
        }
        self.write_atomic(name, &text)
    }

    /// Record the resolved config to write into every checkpoint.
    pub fn set_config_snapshot(&self, text: String) {
        *self.snapshot.borrow_mut() = Some(text);
    }

    /// Start using the folder: for a fresh run, clear its old contents (they
    /// were checked to be eatc's when it was prepared, and are checked again
    /// now) and write the staged files. Does nothing the second time.
    pub fn commit(&self) -> Result<()> {
        let Some(p) = self.pending.borrow_mut().take() else {
            return Ok(());
        };
        if p.clear {
            let (foreign, _, _) = survey(&self.root)?;
            if !foreign.is_empty() {
                bail!(
                    "refusing to replace {}: entries eatc did not write appeared in it: {}",
                    self.root.display(),
                    list(&foreign)
                );
            }
            for e in fs::read_dir(&self.root)? {
                let e = e?;
                if e.file_name() == LOCK {
                    continue;
                }
                let path = e.path();
                let r = if e.file_type()?.is_dir() {
                    fs::remove_dir_all(&path)
                } else {
                    fs::remove_file(&path)
                };
                r.with_context(|| format!("clearing {}", path.display()))?;
            }
        }
        for (name, text) in &p.files {
            self.write_atomic(name, text)?;
        }
        Ok(())
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.root
    }

    /// A file in the folder.
    pub fn file(&self, name: &str) -> PathBuf {
        self.root.join(name)
    }

    /// Write a text file atomically (write then rename).
    pub fn write_atomic(&self, name: &str, text: &str) -> Result<()> {
        let path = self.file(name);
        let tmp = self.file(&format!(".{name}.tmp"));
        fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
        fs::rename(&tmp, &path)
            .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))
    }

    /// Append one metrics row to `metrics.jsonl`; after an evaluation row,
    /// rewrite `metrics.csv` (which holds the evaluation rows only).
    pub fn append_metrics(&self, row: &Map<String, Value>) -> Result<()> {
        let path = self.file("metrics.jsonl");
        let mut f = fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .with_context(|| format!("opening {}", path.display()))?;
        writeln!(f, "{}", Value::Object(row.clone()))?;
        f.sync_data().ok();
        if is_eval_row(row) {
            self.write_csv()?;
        }
        Ok(())
    }

    /// All metrics rows.
    pub fn metrics(&self) -> Result<Vec<Map<String, Value>>> {
        let path = self.file("metrics.jsonl");
        if !path.exists() {
            return Ok(Vec::new());
        }
        let text =
            fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
        let mut rows = Vec::new();
        for (i, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            match serde_json::from_str::<Value>(line) {
                Ok(Value::Object(m)) => rows.push(m),
                // a torn last line from a killed run is dropped; anything else is corruption
                Err(_) if i + 1 == text.lines().count() => {}
                _ => bail!("{}: line {} is not a JSON object", path.display(), i + 1),
            }
        }
        Ok(rows)
    }

    /// Keep only the rows with `env_steps <= max_steps` (the rows a resumed run
    /// will recompute are dropped, so the file equals an uninterrupted run's).
    pub fn truncate_metrics(&self, max_steps: u64) -> Result<()> {
        let rows: Vec<_> = self
            .metrics()?
            .into_iter()
            .filter(|r| {
                r.get("env_steps")
                    .and_then(Value::as_u64)
                    .is_some_and(|s| s <= max_steps)
            })
            .collect();
        let text: String = rows
            .iter()
            .map(|r| format!("{}\n", Value::Object(r.clone())))
            .collect();
        self.write_atomic("metrics.jsonl", &text)?;
        self.write_csv()
    }

    fn write_csv(&self) -> Result<()> {
        let mut rows = self.metrics()?;
        rows.retain(is_eval_row);
        if rows.is_empty() {
            return Ok(());
        }
        // the union of all rows' keys: learner statistics appear once learning starts
        let keys: Vec<&String> = rows
            .iter()
            .flat_map(|r| r.keys())
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .collect();
        let mut out = keys
            .iter()
            .map(|k| k.as_str())
            .collect::<Vec<_>>()
            .join(",");
        out.push('\n');
        for r in &rows {
            let cells: Vec<String> = keys
                .iter()
                .map(|k| {
                    r.get(*k)
                        .map(|v| match v {
                            Value::String(s) => s.clone(),
                            v => v.to_string(),
                        })
                        .unwrap_or_default()
                })
                .collect();
            out.push_str(&cells.join(","));
            out.push('\n');
        }
        self.write_atomic("metrics.csv", &out)
    }

    /// The latest complete checkpoint folder, if any: `checkpoint/`, else a
    /// complete `checkpoint.tmp/` (a write killed before it was installed),
    /// else `checkpoint.old/` (the previous one).
    pub fn checkpoint(&self) -> Option<PathBuf> {
        find_checkpoint(&self.root)
    }

    /// Write a checkpoint: `fill` writes into a fresh temporary folder, which
    /// then replaces the previous checkpoint; the resolved config (see
    /// [`RunDir::set_config_snapshot`]) goes in as `config.toml`.
    pub fn save_checkpoint(&self, fill: impl FnOnce(&Path) -> Result<()>) -> Result<PathBuf> {
        self.save_checkpoint_with(fill, &mut |_| Ok(()))
    }

    /// [`RunDir::save_checkpoint`] with `after` run after every filesystem
    /// step: a test stops the writer there (as a kill would) by returning an
    /// error. At every one of these points [`RunDir::checkpoint`] finds a
    /// complete checkpoint (the previous or the new one) once one was ever
    /// written.
    pub fn save_checkpoint_with(
        &self,
        fill: impl FnOnce(&Path) -> Result<()>,
        after: &mut dyn FnMut(CkStep) -> Result<()>,
    ) -> Result<PathBuf> {
        let root = &self.root;
        let dst = self.file(CKPT);
        let tmp = self.file(&format!("{CKPT}.tmp"));
        let old = self.file(&format!("{CKPT}.old"));
        let complete = |d: &Path| d.join(CKPT_DONE).is_file();
        // 1. finish a write that was killed half-way: the newest complete
        //    copy becomes `checkpoint/`, so that removing the others is safe
        if !complete(&dst) {
            let newest = [&tmp, &old].into_iter().find(|d| complete(d));
            if let Some(src) = newest {
                discard_dir(root, CKPT)?;
                fs::rename(src, &dst).with_context(|| {
                    format!(
                        "installing checkpoint {} as {}",
                        src.display(),
                        dst.display()
                    )
                })?;
                sync_dir(root);
            }
        }
        after(CkStep::Recovered)?;
        // 2. no other copy is needed now
        discard_dir(root, &format!("{CKPT}.tmp"))?;
        discard_dir(root, &format!("{CKPT}.old"))?;
        after(CkStep::Cleaned)?;
        fs::create_dir_all(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        after(CkStep::Created)?;
        fill(&tmp)?;
        if let Some(cfg) = self.snapshot.borrow().as_deref() {
            fs::write(tmp.join("config.toml"), cfg)
                .with_context(|| format!("writing {}", tmp.join("config.toml").display()))?;
        }
        sync_tree(&tmp)?;
        after(CkStep::Filled)?;
        let mut f = fs::File::create(tmp.join(CKPT_DONE))
            .with_context(|| format!("writing {}", tmp.join(CKPT_DONE).display()))?;
        f.write_all(b"ok\n")?;
        f.sync_all()?;
        sync_dir(&tmp);
        after(CkStep::Marked)?;
        if dst.exists() {
            fs::rename(&dst, &old)
                .with_context(|| format!("renaming {} to {}", dst.display(), old.display()))?;
        }
        after(CkStep::Retired)?;
        fs::rename(&tmp, &dst)
            .map_err(|e| anyhow!("installing checkpoint {}: {e}", dst.display()))?;
        sync_dir(root);
        after(CkStep::Installed)?;
        if old.exists() {
            let trash = self.file(CKPT_TRASH);
            if trash.exists() {
                fs::remove_dir_all(&trash)?;
            }
            fs::rename(&old, &trash)
                .with_context(|| format!("renaming {} to {}", old.display(), trash.display()))?;
        }
        after(CkStep::Trashed)?;
        let trash = self.file(CKPT_TRASH);
        if trash.exists() {
            fs::remove_dir_all(&trash).with_context(|| format!("removing {}", trash.display()))?;
        }
        after(CkStep::Deleted)?;
        Ok(dst)
    }
}

/// The latest complete checkpoint folder of the run folder `root` (see
/// [`RunDir::checkpoint`]).
pub fn find_checkpoint(root: &Path) -> Option<PathBuf> {
    CKPT_DIRS
        .iter()
        .map(|d| root.join(d))
        .find(|d| d.join(CKPT_DONE).is_file())
}

/// `a`, `b` and 3 more (at most five names).
fn list(names: &[String]) -> String {
    let shown: Vec<String> = names.iter().take(5).map(|n| format!("`{n}`")).collect();
    if names.len() > 5 {
        format!("{} and {} more", shown.join(", "), names.len() - 5)
    } else {
        shown.join(", ")
    }
}

impl Drop for RunDir {
    fn drop(&mut self) {
        // a fresh run that never started: leave the folder as it was
        if let Some(p) = self.pending.get_mut().take() {
            if p.created {
                let _ = fs::remove_file(self.root.join(LOCK));
                let _ = fs::remove_dir(&self.root);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let p = std::env::temp_dir().join(format!("eatc-rundir-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&p);
        p
    }

    /// A committed run folder with a config and a metrics file.
    fn made(p: &Path) {
        let d = RunDir::create(p, false).unwrap();
        d.stage("config.toml", "x = 1\n".into()).unwrap();
        d.commit().unwrap();
        d.write_atomic("metrics.jsonl", "{}\n").unwrap();
    }

    #[test]
    fn never_overwrites_without_force() {
        let p = tmp("force");
        made(&p);
        let e = RunDir::create(&p, false).err().unwrap();
        assert!(e.to_string().contains("--force"), "{e}");
        assert!(p.join("config.toml").exists());
        let d = RunDir::create(&p, true).unwrap();
        // nothing changes until the run starts
        assert!(p.join("config.toml").exists());
        d.commit().unwrap();
        assert!(!p.join("config.toml").exists());
        assert!(!p.join("metrics.jsonl").exists());
    }

    #[test]
    fn force_replaces_only_folders_eatc_made() {
        // a user's folder: refused, naming the folder and the file
        let p = tmp("foreign");
        fs::create_dir_all(&p).unwrap();
        fs::write(p.join("thesis.tex"), "\\documentclass").unwrap();
        let e = RunDir::create(&p, true).err().unwrap().to_string();
        assert!(e.contains("refusing") && e.contains("thesis.tex"), "{e}");
        assert!(e.contains(&p.display().to_string()), "{e}");
        assert!(p.join("thesis.tex").exists());
        // a run folder with a user's file added: refused too
        let q = tmp("mixed");
        made(&q);
        fs::write(q.join("notes.txt"), "mine").unwrap();
        let e = RunDir::create(&q, true).err().unwrap().to_string();
        assert!(e.contains("notes.txt"), "{e}");
        assert!(q.join("notes.txt").exists() && q.join("config.toml").exists());
        // eatc's file names without its config or meta: not recognisably eatc's
        let r = tmp("nomarker");
        fs::create_dir_all(&r).unwrap();
        fs::write(r.join("metrics.csv"), "a\n").unwrap();
        let e = RunDir::create(&r, true).err().unwrap().to_string();
        assert!(e.contains("neither config.toml nor meta.json"), "{e}");
        // a file that appears after the checks is still not deleted
        let s = tmp("late");
        made(&s);
        let d = RunDir::create(&s, true).unwrap();
        fs::write(s.join("late.txt"), "mine").unwrap();
        assert!(d.commit().is_err());
        assert!(s.join("late.txt").exists());
    }

    #[test]
    fn a_run_that_never_starts_leaves_the_folder_as_it_was() {
        // a new folder: gone again, so the corrected command runs as is
        let p = tmp("never");
        let d = RunDir::create(&p, false).unwrap();
        d.stage("config.toml", "x = 1\n".into()).unwrap();
        d.stage("meta.json", "{}".into()).unwrap();
        drop(d);
        assert!(!p.exists());
        // an existing run with --force: untouched
        let q = tmp("never-force");
        made(&q);
        let d = RunDir::create(&q, true).unwrap();
        d.stage("config.toml", "x = 2\n".into()).unwrap();
        drop(d);
        assert_eq!(
            fs::read_to_string(q.join("config.toml")).unwrap(),
            "x = 1\n"
        );
        assert!(q.join("metrics.jsonl").exists());
        // and an existing empty folder stays usable without --force
        let r = tmp("never-empty");
        fs::create_dir_all(&r).unwrap();
        drop(RunDir::create(&r, false).unwrap());
        RunDir::create(&r, false).unwrap().commit().unwrap();
    }

    #[test]
    fn a_second_writer_is_refused_naming_the_holder() {
        let p = tmp("lock");
        made(&p);
        let a = RunDir::open_locked(&p).unwrap();
        let pid = std::process::id().to_string();
        for e in [
            RunDir::open_locked(&p).err().unwrap(),
            RunDir::create(&p, true).err().unwrap(),
        ] {
            let e = e.to_string();
            assert!(e.contains("in use") && e.contains(&pid), "{e}");
        }
        assert_eq!(lock_holder(&p), Some(std::process::id()));
        // readers need no lock
        RunDir::open(&p).unwrap();
        drop(a);
        RunDir::open_locked(&p).unwrap();
    }

    #[test]
    fn metrics_truncate_and_csv() {
        let p = tmp("metrics");
        let d = RunDir::create(&p, false).unwrap();
        d.commit().unwrap();
        for s in [10u64, 20, 30] {
            let mut m = Map::new();
            m.insert("env_steps".into(), s.into());
            m.insert("charts/success_heldout_env".into(), 0.5.into());
            d.append_metrics(&m).unwrap();
            // a training-statistics row between evaluations
            let mut t = Map::new();
            t.insert("env_steps".into(), (s + 5).into());
            t.insert("losses/agent_critic_loss".into(), 0.1.into());
            d.append_metrics(&t).unwrap();
        }
        d.truncate_metrics(20).unwrap();
        assert_eq!(d.metrics().unwrap().len(), 3);
        // the csv holds the evaluation rows only, with their columns only
        let csv = fs::read_to_string(p.join("metrics.csv")).unwrap();
        assert_eq!(csv.lines().count(), 3, "{csv}");
        assert!(
            csv.starts_with("charts/success_heldout_env,env_steps\n"),
            "{csv}"
        );
    }

    #[test]
    fn checkpoint_is_installed_only_when_complete() {
        let p = tmp("ckpt");
        let d = RunDir::create(&p, false).unwrap();
        d.commit().unwrap();
        assert!(d.checkpoint().is_none());
        let e = d.save_checkpoint(|_| bail!("disk full"));
        assert!(e.is_err());
        assert!(
            d.checkpoint().is_none(),
            "a failed write leaves no checkpoint"
        );
        d.set_config_snapshot("x = 1\n".into());
        d.save_checkpoint(|dir| Ok(fs::write(dir.join("a"), "1")?))
            .unwrap();
        d.save_checkpoint(|dir| Ok(fs::write(dir.join("a"), "2")?))
            .unwrap();
        let c = d.checkpoint().unwrap();
        assert_eq!(fs::read_to_string(c.join("a")).unwrap(), "2");
        assert_eq!(
            fs::read_to_string(c.join("config.toml")).unwrap(),
            "x = 1\n"
        );
    }

    fn stop_at(at: CkStep) -> impl FnMut(CkStep) -> Result<()> {
        move |s| {
            if s == at {
                bail!("killed after {s:?}")
            }
            Ok(())
        }
    }

    fn write(d: &RunDir, v: u32, hook: &mut dyn FnMut(CkStep) -> Result<()>) -> Result<PathBuf> {
        d.save_checkpoint_with(|dir| Ok(fs::write(dir.join("a"), v.to_string())?), hook)
    }

    fn found(d: &RunDir) -> u32 {
        let c = d.checkpoint().expect("a complete checkpoint");
        fs::read_to_string(c.join("a")).unwrap().parse().unwrap()
    }

    /// A kill after any filesystem step of a write — and after any step of
    /// the next write, which starts from what the first one left — leaves a
    /// complete checkpoint, never older than the last one installed.
    #[test]
    fn a_kill_at_any_step_of_a_checkpoint_write_leaves_a_complete_one() {
        for first in CkStep::ALL {
            for second in CkStep::ALL {
                let p = tmp("kill");
                let d = RunDir::create(&p, false).unwrap();
                d.commit().unwrap();
                write(&d, 1, &mut |_| Ok(())).unwrap();
                assert!(write(&d, 2, &mut stop_at(first)).is_err());
                let after_first = found(&d);
                assert!(
                    after_first == 1 || after_first == 2,
                    "stopped after {first:?}"
                );
                // the sweep's rule (xtask) sees the same
                assert!(find_checkpoint(&p).is_some());
                assert!(write(&d, 3, &mut stop_at(second)).is_err());
                let after_second = found(&d);
                assert!(
                    after_second >= after_first,
                    "stopped after {first:?}, then {second:?}: {after_second} < {after_first}"
                );
                write(&d, 4, &mut |_| Ok(())).unwrap();
                assert_eq!(found(&d), 4);
                let left: Vec<String> = fs::read_dir(&p)
                    .unwrap()
                    .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                    .filter(|n| n.starts_with("checkpoint"))
                    .collect();
                assert_eq!(left, ["checkpoint"], "{first:?} then {second:?}");
            }
        }
    }
}
