//! A run folder: resolved config, metadata, metrics (JSON lines and CSV),
//! checkpoints (written atomically: a new one is complete before it replaces
//! the old), the final summary. A folder is never overwritten without `--force`.

use anyhow::{anyhow, bail, Context, Result};
use serde_json::{Map, Value};
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Files of a run folder.
pub struct RunDir {
    root: PathBuf,
}

/// Name of the checkpoint directory and its marker file.
const CKPT: &str = "checkpoint";
const CKPT_DONE: &str = "COMPLETE";

impl RunDir {
    /// Create a fresh run folder. An existing non-empty folder is an error
    /// unless `force`, in which case it is cleared.
    pub fn create(root: &Path, force: bool) -> Result<Self> {
        if root.exists() && fs::read_dir(root)?.next().is_some() {
            if !force {
                bail!(
                    "run folder {} already exists; pass --force to overwrite it or --resume {} to continue it",
                    root.display(),
                    root.display()
                );
            }
            fs::remove_dir_all(root).with_context(|| format!("clearing {}", root.display()))?;
        }
        fs::create_dir_all(root).with_context(|| format!("creating {}", root.display()))?;
        Ok(RunDir {
            root: root.to_path_buf(),
        })
    }

    /// Open an existing run folder (for `--resume` and `eval`).
    pub fn open(root: &Path) -> Result<Self> {
        if !root.join("config.toml").is_file() {
            bail!("{} is not a run folder (no config.toml)", root.display());
        }
        Ok(RunDir {
            root: root.to_path_buf(),
        })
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

    /// Append one metrics row to `metrics.jsonl` and rewrite `metrics.csv`.
    pub fn append_metrics(&self, row: &Map<String, Value>) -> Result<()> {
        let path = self.file("metrics.jsonl");
        let mut f = fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .with_context(|| format!("opening {}", path.display()))?;
        writeln!(f, "{}", Value::Object(row.clone()))?;
        f.sync_data().ok();
        self.write_csv()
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
        let rows = self.metrics()?;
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

    /// The latest complete checkpoint folder, if any.
    pub fn checkpoint(&self) -> Option<PathBuf> {
        let dir = self.file(CKPT);
        dir.join(CKPT_DONE).is_file().then_some(dir)
    }

    /// Write a checkpoint: `fill` writes into a fresh temporary folder, which
    /// then atomically replaces the previous checkpoint.
    pub fn save_checkpoint(&self, fill: impl FnOnce(&Path) -> Result<()>) -> Result<PathBuf> {
        let tmp = self.file(&format!("{CKPT}.tmp"));
        if tmp.exists() {
            fs::remove_dir_all(&tmp)?;
        }
        fs::create_dir_all(&tmp)?;
        fill(&tmp)?;
        fs::write(tmp.join(CKPT_DONE), b"ok\n")?;
        let dst = self.file(CKPT);
        let old = self.file(&format!("{CKPT}.old"));
        if old.exists() {
            fs::remove_dir_all(&old)?;
        }
        if dst.exists() {
            fs::rename(&dst, &old)?;
        }
        fs::rename(&tmp, &dst)
            .map_err(|e| anyhow!("installing checkpoint {}: {e}", dst.display()))?;
        if old.exists() {
            fs::remove_dir_all(&old)?;
        }
        Ok(dst)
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

    #[test]
    fn never_overwrites_without_force() {
        let p = tmp("force");
        let d = RunDir::create(&p, false).unwrap();
        d.write_atomic("config.toml", "x = 1\n").unwrap();
        let e = RunDir::create(&p, false).err().unwrap();
        assert!(e.to_string().contains("--force"), "{e}");
        assert!(p.join("config.toml").exists());
        RunDir::create(&p, true).unwrap();
        assert!(!p.join("config.toml").exists());
    }

    #[test]
    fn metrics_truncate_and_csv() {
        let p = tmp("metrics");
        let d = RunDir::create(&p, false).unwrap();
        for s in [10u64, 20, 30] {
            let mut m = Map::new();
            m.insert("env_steps".into(), s.into());
            m.insert("charts/success".into(), 0.5.into());
            d.append_metrics(&m).unwrap();
        }
        d.truncate_metrics(20).unwrap();
        assert_eq!(d.metrics().unwrap().len(), 2);
        let csv = fs::read_to_string(p.join("metrics.csv")).unwrap();
        assert_eq!(csv.lines().count(), 3);
        assert!(csv.starts_with("charts/success,env_steps") || csv.starts_with("env_steps"));
    }

    #[test]
    fn checkpoint_is_installed_only_when_complete() {
        let p = tmp("ckpt");
        let d = RunDir::create(&p, false).unwrap();
        assert!(d.checkpoint().is_none());
        let e = d.save_checkpoint(|_| bail!("disk full"));
        assert!(e.is_err());
        assert!(
            d.checkpoint().is_none(),
            "a failed write leaves no checkpoint"
        );
        d.save_checkpoint(|dir| Ok(fs::write(dir.join("a"), "1")?))
            .unwrap();
        d.save_checkpoint(|dir| Ok(fs::write(dir.join("a"), "2")?))
            .unwrap();
        let c = d.checkpoint().unwrap();
        assert_eq!(fs::read_to_string(c.join("a")).unwrap(), "2");
    }
}
