//! `cargo xtask archive`: keep a sweep's results without its run folders.
//!
//! A run folder holds checkpoints (megabytes of weights and replay) next to
//! the few files a report reads. The archive copies only those —
//! `config.toml`, `meta.json`, `summary.json` and `metrics.jsonl`, gzipped
//! as `metrics.jsonl.gz` — into the same `<method>/<benchmark>/seed-<s>/`
//! layout, so `cargo xtask report <archive>` reads it like the sweep folder.
//! Archiving into an existing archive adds and replaces runs: a sweep run in
//! parts on different machines is reported as one.

use crate::report::sorted_dirs;
use anyhow::{bail, Context, Result};
use flate2::write::GzEncoder;
use flate2::Compression;
use std::fs;
use std::io::Write as _;
use std::path::Path;

/// The files of a run folder an archive keeps as they are.
const KEPT: [&str; 3] = ["config.toml", "meta.json", "summary.json"];

/// What [`archive`] did.
#[derive(Debug, Default, PartialEq, Eq)]
pub struct Archived {
    /// Runs copied (`method/benchmark/seed-s`).
    pub runs: Vec<String>,
    /// Runs left out because they have not finished.
    pub unfinished: Vec<String>,
}

/// Copy the finished runs of the sweep folder `src` (and unfinished ones
/// with `include_unfinished`) into the archive `out`. The archive's
/// `sweep.toml` is `spec` when given (e.g. the experiments file, when `src`
/// ran only part of it), else the one already in `out`, else `src`'s.
pub fn archive(
    src: &Path,
    out: &Path,
    spec: Option<&Path>,
    include_unfinished: bool,
) -> Result<Archived> {
    if !src.is_dir() {
        bail!("{}: not a sweep folder", src.display());
    }
    fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let spec_out = out.join("sweep.toml");
    match spec {
        Some(p) => {
            let text = fs::read_to_string(p)
                .with_context(|| format!("reading sweep file {}", p.display()))?;
            crate::spec::Sweep::parse(&text, &crate::report::dir_name(out), out)
                .with_context(|| format!("invalid sweep file {}", p.display()))?;
            fs::write(&spec_out, text)
                .with_context(|| format!("writing {}", spec_out.display()))?;
        }
        None if spec_out.is_file() => {}
        None => {
            let from = src.join("sweep.toml");
            if from.is_file() {
                fs::copy(&from, &spec_out).with_context(|| {
                    format!("copying {} to {}", from.display(), spec_out.display())
                })?;
            }
        }
    }
    let mut done = Archived::default();
    for (label, dir) in run_dirs(src)? {
        if !dir.join("metrics.jsonl").is_file() {
            continue;
        }
        if !dir.join("summary.json").is_file() && !include_unfinished {
            done.unfinished.push(label);
            continue;
        }
        let to = out.join(&label);
        if to.exists() {
            fs::remove_dir_all(&to).with_context(|| format!("replacing {}", to.display()))?;
        }
        fs::create_dir_all(&to).with_context(|| format!("creating {}", to.display()))?;
        for name in KEPT {
            let f = dir.join(name);
            if f.is_file() {
                fs::copy(&f, to.join(name)).with_context(|| format!("copying {}", f.display()))?;
            }
        }
        let m = dir.join("metrics.jsonl");
        let text = fs::read(&m).with_context(|| format!("reading {}", m.display()))?;
        let gz = to.join("metrics.jsonl.gz");
        let mut enc = GzEncoder::new(
            fs::File::create(&gz).with_context(|| format!("creating {}", gz.display()))?,
            Compression::best(),
        );
        enc.write_all(&text)
            .and_then(|()| enc.finish().map(drop))
            .with_context(|| format!("writing {}", gz.display()))?;
        done.runs.push(label);
    }
    Ok(done)
}

/// `(method/benchmark/seed-s, folder)` of every run folder under `src`.
fn run_dirs(src: &Path) -> Result<Vec<(String, std::path::PathBuf)>> {
    let mut out = Vec::new();
    for m in sorted_dirs(src)? {
        for b in sorted_dirs(&m)? {
            for s in sorted_dirs(&b)? {
                let name = |p: &Path| p.file_name().map(|n| n.to_string_lossy().to_string());
                let (Some(mn), Some(bn), Some(sn)) = (name(&m), name(&b), name(&s)) else {
                    continue;
                };
                if sn
                    .strip_prefix("seed-")
                    .is_some_and(|n| n.parse::<u64>().is_ok())
                {
                    out.push((format!("{mn}/{bn}/{sn}"), s));
                }
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{fake_train, temp_dir};

    /// An archive reports like the sweep folder it came from, keeps no
    /// checkpoint, merges a second part of the sweep, and leaves out an
    /// unfinished run unless asked.
    #[test]
    fn an_archive_reports_like_its_sweep_folder_and_merges_parts() {
        let src = temp_dir("archive-src");
        let out = temp_dir("archive-out");
        let sweep = "description = \"d\"\npreset = \"smoke\"\nmethods = [\"eatc\", \"sac\"]\n\
                     benchmarks = [\"gridworld-salad\"]\nseeds = [0, 1]\n";
        fs::write(src.join("sweep.toml"), sweep).unwrap();
        fake_train(&src.join("eatc/gridworld-salad/seed-0"), 0, 0.8).unwrap();
        fake_train(&src.join("sac/gridworld-salad/seed-0"), 0, 0.4).unwrap();
        let unfinished = src.join("sac/gridworld-salad/seed-1");
        fake_train(&unfinished, 1, 0.4).unwrap();
        fs::remove_file(unfinished.join("summary.json")).unwrap();

        let a = archive(&src, &out, None, false).unwrap();
        assert_eq!(
            a.runs,
            ["eatc/gridworld-salad/seed-0", "sac/gridworld-salad/seed-0"]
        );
        assert_eq!(a.unfinished, ["sac/gridworld-salad/seed-1"]);
        assert!(!out.join("eatc/gridworld-salad/seed-0/checkpoint").exists());
        assert!(!out
            .join("eatc/gridworld-salad/seed-0/metrics.jsonl")
            .exists());

        let from_runs = crate::report::load(&src, false).unwrap();
        let from_archive = crate::report::load(&out, false).unwrap();
        assert_eq!(from_archive.runs.len(), 2);
        for (r, s) in from_runs.runs.iter().zip(&from_archive.runs) {
            assert_eq!((&r.method, r.seed), (&s.method, s.seed));
            assert_eq!(r.metrics, s.metrics);
            assert_eq!(r.summary, s.summary);
        }
        assert_eq!(from_runs.missing, from_archive.missing);

        // a second part, run elsewhere: seed 1 of eatc
        let part = temp_dir("archive-part");
        fake_train(&part.join("eatc/gridworld-salad/seed-1"), 1, 0.8).unwrap();
        archive(&part, &out, None, false).unwrap();
        let merged = crate::report::load(&out, false).unwrap();
        assert_eq!(merged.runs.len(), 3);
        assert_eq!(merged.missing, ["sac/gridworld-salad/seed-1"]);

        // a bad spec is refused, naming the file
        let bad = part.join("bad.toml");
        fs::write(&bad, "methods = 3\n").unwrap();
        let err = archive(&part, &out, Some(&bad), false).unwrap_err();
        assert!(format!("{err:#}").contains("bad.toml"), "{err:#}");
        assert!(archive(&part.join("none"), &out, None, false).is_err());
    }
}
