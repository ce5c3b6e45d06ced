//! What `--resume` checks before it touches a run folder: the run's config
//! must be the one its checkpoint was trained with (apart from a few keys
//! that are safe to change), and a finished run is left alone.

use crate::config::RunConfig;
use crate::run_dir::RunDir;
use crate::train::LoopState;
use anyhow::{anyhow, bail, Context, Result};
use std::collections::BTreeMap;
use std::path::Path;

/// Config keys a resume may change: the step budget, the checkpoint and
/// training-statistics intervals and the thread counts (`--threads`) decide
/// how long and how fast training runs and what is logged, not what it
/// trains.
pub const SAFE_KEYS: [&str; 6] = [
    "trainer.total_env_steps",
    "trainer.checkpoint_every",
    "trainer.log_every",
    "run.threads",
    "sac.threads",
    "discrete_sac.threads",
];

/// Read and parse a run folder's `config.toml`; errors name the file.
pub fn read_config(dir: &RunDir) -> Result<RunConfig> {
    let path = dir.file("config.toml");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("reading the run's config {}", path.display()))?;
    parse_config(&text, &path)
}

/// Parse a resolved config written by eatc (`path` names it in errors).
pub fn parse_config(text: &str, path: &Path) -> Result<RunConfig> {
    toml::from_str(text).map_err(|e| anyhow!("{}: {e}", path.display()))
}

/// Every leaf of a TOML document as `dotted.key = value`.
pub(crate) fn flatten(prefix: &str, v: &toml::Value, out: &mut BTreeMap<String, toml::Value>) {
    match v {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&key, v, out);
            }
        }
        v => {
            out.insert(prefix.to_string(), v.clone());
        }
    }
}

/// The keys whose values differ between two configs: `(key, a, b)` with
/// `-` for a key one of them lacks.
pub fn differences(a: &RunConfig, b: &RunConfig) -> Result<Vec<(String, String, String)>> {
    let (mut fa, mut fb) = (BTreeMap::new(), BTreeMap::new());
    flatten("", &toml::Value::try_from(a)?, &mut fa);
    flatten("", &toml::Value::try_from(b)?, &mut fb);
    let keys: std::collections::BTreeSet<&String> = fa.keys().chain(fb.keys()).collect();
    let show = |v: Option<&toml::Value>| v.map_or_else(|| "-".to_string(), |v| v.to_string());
    Ok(keys
        .into_iter()
        .filter(|k| fa.get(*k) != fb.get(*k))
        .map(|k| (k.clone(), show(fa.get(k)), show(fb.get(k))))
        .collect())
}

/// Refuse a resume whose config differs from the one the checkpoint at `ck`
/// was trained with in any key but [`SAFE_KEYS`]. A checkpoint without a
/// config (written before checkpoints carried one) is accepted with a
/// warning.
pub fn check_config(ck: &Path, cfg: &RunConfig, config_path: &Path) -> Result<()> {
    let path = ck.join("config.toml");
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            tracing::warn!(
                checkpoint = %ck.display(),
                "the checkpoint records no config (older eatc): config changes cannot be checked"
            );
            return Ok(());
        }
        Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
    };
    let trained = parse_config(&text, &path)?;
    let diff: Vec<_> = differences(&trained, cfg)?
        .into_iter()
        .filter(|(k, _, _)| !SAFE_KEYS.contains(&k.as_str()))
        .collect();
    if diff.is_empty() {
        return Ok(());
    }
    let lines: Vec<String> = diff
        .iter()
        .map(|(k, a, b)| format!("  {k}: {a} (checkpoint) -> {b} ({})", config_path.display()))
        .collect();
    bail!(
        "{} differs from the config the checkpoint was trained with in {} key{}:\n{}\n\
         a resume continues the same run, so only these keys may change: {}; \
         undo the edit, or start a new run with the new config",
        config_path.display(),
        diff.len(),
        if diff.len() == 1 { "" } else { "s" },
        lines.join("\n"),
        SAFE_KEYS.join(", ")
    )
}

/// Read the loop bookkeeping of the checkpoint at `ck`.
pub fn loop_state(ck: &Path) -> Result<LoopState> {
    let p = ck.join("loop.json");
    let text = std::fs::read_to_string(&p)
        .with_context(|| format!("reading checkpoint file {}", p.display()))?;
    serde_json::from_str(&text)
        .map_err(|e| anyhow!("checkpoint file {} is corrupt: {e}", p.display()))
}

/// The environment steps of a finished run whose budget `cfg` has not
/// raised, or `None` when there is training left to do.
pub fn finished(dir: &RunDir, ls: &LoopState, cfg: &RunConfig) -> Option<u64> {
    let budget = cfg.trainer.total_env_steps;
    if ls.finished && ls.env_steps >= budget {
        return Some(ls.env_steps);
    }
    // checkpoints written before `finished` existed: the summary tells
    if ls.env_steps == 0 && ls.rows > 0 {
        let text = std::fs::read_to_string(dir.file("summary.json")).ok()?;
        let v: serde_json::Value = serde_json::from_str(&text).ok()?;
        let steps = v.get("env_steps")?.as_u64()?;
        return (steps >= budget).then_some(steps);
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Preset;

    #[test]
    fn differences_name_the_keys() {
        let a = RunConfig::preset(Preset::Smoke);
        let mut b = a.clone();
        assert!(differences(&a, &b).unwrap().is_empty());
        b.run.env = "gridworld-salad".into();
        b.sac.hidden = vec![8];
        b.trainer.total_env_steps += 1;
        let d = differences(&a, &b).unwrap();
        let keys: Vec<&str> = d.iter().map(|(k, _, _)| k.as_str()).collect();
        assert_eq!(keys, ["run.env", "sac.hidden", "trainer.total_env_steps"]);
        assert_eq!(d[0].2, "\"gridworld-salad\"");
    }

    #[test]
    fn a_resume_with_a_changed_config_is_refused_but_the_budget_may_grow() {
        let dir = std::env::temp_dir().join(format!("eatc-resume-cfg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let a = RunConfig::preset(Preset::Smoke);
        std::fs::write(dir.join("config.toml"), toml::to_string(&a).unwrap()).unwrap();
        let here = Path::new("run/config.toml");
        let mut b = a.clone();
        b.trainer.total_env_steps *= 2;
        b.set_threads(2);
        check_config(&dir, &b, here).unwrap();
        b.trainer.set_method(eatc_baselines::Method::Sac);
        b.run.env = "gridworld-salad".into();
        let e = check_config(&dir, &b, here).unwrap_err().to_string();
        assert!(
            e.contains("run.env: \"gridworld-hunting\" (checkpoint) -> \"gridworld-salad\"")
                && e.contains("trainer.method")
                && e.contains("2 keys")
                && !e.contains("total_env_steps:")
                && e.contains("trainer.total_env_steps"),
            "{e}"
        );
    }
}

/// Random and mutated bytes in every run-folder file a user can hand
/// `--resume`, `eval` or `render`: an error, never a panic.
#[cfg(test)]
mod fuzz {
    use super::*;
    use crate::config::Preset;
    use proptest::prelude::*;

    fn mutate(base: &[u8], edits: &[(usize, u8)], cut: usize) -> Vec<u8> {
        let mut b = base.to_vec();
        for (i, v) in edits {
            if !b.is_empty() {
                let n = b.len();
                b[i % n] = *v;
            }
        }
        b.truncate(cut.min(b.len()));
        b
    }

    fn config_text() -> String {
        toml::to_string(&RunConfig::preset(Preset::Smoke)).unwrap()
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

        #[test]
        fn a_mutated_config_toml_is_an_error_or_a_config(
            edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..8),
            cut in any::<usize>(),
        ) {
            let bytes = mutate(config_text().as_bytes(), &edits, cut);
            let text = String::from_utf8_lossy(&bytes);
            if let Ok(cfg) = parse_config(&text, Path::new("config.toml")) {
                let _ = cfg.validate();
            }
        }

        #[test]
        fn random_bytes_as_run_files_are_errors(bytes in proptest::collection::vec(any::<u8>(), 0..256)) {
            let dir = std::env::temp_dir().join(format!("eatc-fuzz-run-{}", std::process::id()));
            let ck = dir.join("checkpoint");
            std::fs::create_dir_all(&ck).unwrap();
            std::fs::write(dir.join("config.toml"), &bytes).unwrap();
            std::fs::write(dir.join("summary.json"), &bytes).unwrap();
            std::fs::write(dir.join("metrics.jsonl"), &bytes).unwrap();
            std::fs::write(ck.join("loop.json"), &bytes).unwrap();
            std::fs::write(ck.join("config.toml"), &bytes).unwrap();
            let run = RunDir::open(&dir).unwrap();
            let _ = read_config(&run);
            let _ = run.metrics();
            let cfg = RunConfig::preset(Preset::Smoke);
            let _ = check_config(&ck, &cfg, Path::new("config.toml"));
            if let Ok(ls) = loop_state(&ck) {
                let _ = finished(&run, &ls, &cfg);
            }
        }

        #[test]
        fn a_mutated_loop_json_is_an_error_or_a_state(
            edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..6),
            cut in any::<usize>(),
        ) {
            let base = serde_json::to_string(&LoopState { rows: 3, env_steps: 400, ..LoopState::default() }).unwrap();
            let dir = std::env::temp_dir().join(format!("eatc-fuzz-loop-{}", std::process::id()));
            std::fs::create_dir_all(&dir).unwrap();
            std::fs::write(dir.join("loop.json"), mutate(base.as_bytes(), &edits, cut)).unwrap();
            let _ = loop_state(&dir);
        }
    }
}
