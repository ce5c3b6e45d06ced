//! Layered configuration: defaults ← preset ← TOML file ← `--set key=value`.
//! Unknown keys and ill-typed values are errors naming the key (and the file).

use anyhow::{anyhow, bail, Context, Result};
use serde::{de::DeserializeOwned, Serialize};
use std::path::Path;

/// Parse `value` as a TOML value (number, bool, array, quoted string); a bare
/// word that is not valid TOML is taken as a string (`--set trainer.method=no-eg`).
fn parse_value(value: &str) -> toml::Value {
    let doc = format!("v = {value}");
    match toml::from_str::<toml::Table>(&doc) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or(toml::Value::String(value.to_string())),
        Err(_) => toml::Value::String(value.to_string()),
    }
}

/// A key that the serialised defaults do not show: an `Option` field that is
/// `None` by default (TOML has no null, so it is left out), or a typo. It is
/// inserted, then checked against the config type once everything is merged.
#[derive(Debug)]
struct Absent {
    path: String,
    source: String,
}

/// Set `path` (dotted, e.g. `planner.depth`) in `root` to `value`. A key the
/// defaults show keeps its type; one they do not show is recorded in `absent`
/// and checked by [`resolve`] (unknown key or wrong type: an error naming it).
fn set_path(
    root: &mut toml::Value,
    path: &str,
    value: &str,
    absent: &mut Vec<Absent>,
    source: &str,
) -> Result<()> {
    let mut cur = root;
    let parts: Vec<&str> = path.split('.').collect();
    for (i, part) in parts.iter().enumerate() {
        let last = i + 1 == parts.len();
        let table = cur
            .as_table_mut()
            .ok_or_else(|| anyhow!("`{}` is not a table", parts[..i].join(".")))?;
        if !table.contains_key(*part) {
            absent.push(Absent {
                path: path.to_string(),
                source: source.to_string(),
            });
            let new = if last {
                parse_value(value)
            } else {
                toml::Value::Table(Default::default())
            };
            table.insert(part.to_string(), new);
            if last {
                return Ok(());
            }
        } else if last {
            let old = &table[*part];
            let new = parse_value(value);
            // an integer where a float is expected is fine
            let new = match (old, new) {
                (toml::Value::Float(_), toml::Value::Integer(n)) => toml::Value::Float(n as f64),
                (_, v) => v,
            };
            if old.is_table() {
                bail!("config key `{path}` is a table; set one of its fields");
            }
            if std::mem::discriminant(old) != std::mem::discriminant(&new) {
                bail!(
                    "config key `{path}`: `{value}` is a {}, expected a {}",
                    new.type_str(),
                    old.type_str()
                );
            }
            table.insert(part.to_string(), new);
            return Ok(());
        }
        cur = table.get_mut(*part).expect("present or inserted above");
    }
    Ok(())
}

/// Merge `overlay` into `base` key by key; a key absent from `base` is
/// inserted and recorded in `absent` (`source` names the file in messages).
fn merge(
    base: &mut toml::Value,
    overlay: &toml::Value,
    prefix: &str,
    source: &str,
    absent: &mut Vec<Absent>,
) -> Result<()> {
    let (Some(b), Some(o)) = (base.as_table_mut(), overlay.as_table()) else {
        bail!("{source}: `{prefix}` must be a table");
    };
    for (k, v) in o {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match b.get_mut(k) {
            None => {
                absent.push(Absent {
                    path: key,
                    source: format!("{source}: "),
                });
                b.insert(k.clone(), v.clone());
            }
            Some(slot) if slot.is_table() => merge(slot, v, &key, source, absent)?,
            Some(slot) => {
                let v = match (&*slot, v) {
                    (toml::Value::Float(_), toml::Value::Integer(n)) => {
                        toml::Value::Float(*n as f64)
                    }
                    _ => v.clone(),
                };
                if std::mem::discriminant(slot) != std::mem::discriminant(&v) {
                    bail!(
                        "{source}: config key `{key}` is a {}, expected a {}",
                        v.type_str(),
                        slot.type_str()
                    );
                }
                *slot = v;
            }
        }
    }
    Ok(())
}

/// Resolve a config: `base` (defaults with the preset applied), then the TOML
/// file, then the `key=value` overrides; deserialised back into `T`, whose
/// own validation (`deny_unknown_fields`, enums) names the key on error.
pub fn resolve<T: Serialize + DeserializeOwned>(
    base: &T,
    file: Option<&Path>,
    sets: &[String],
) -> Result<T> {
    let defaults = toml::Value::try_from(base).context("serialising the default config")?;
    let mut value = defaults.clone();
    let mut absent = Vec::new();
    if let Some(path) = file {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading config file {}", path.display()))?;
        let overlay: toml::Value =
            toml::from_str(&text).map_err(|e| anyhow!("{}: {e}", path.display()))?;
        merge(
            &mut value,
            &overlay,
            "",
            &path.display().to_string(),
            &mut absent,
        )?;
    }
    for s in sets {
        let (k, v) = s
            .split_once('=')
            .ok_or_else(|| anyhow!("--set `{s}`: expected key=value"))?;
        set_path(
            &mut value,
            k.trim(),
            v.trim(),
            &mut absent,
            &format!("--set {s}: "),
        )
        .with_context(|| format!("--set {s}"))?;
    }
    for a in &absent {
        check_absent::<T>(&defaults, &value, a)?;
    }
    let text = toml::to_string(&value).context("re-serialising the config")?;
    toml::from_str(&text).map_err(|e| anyhow!("invalid config: {e}"))
}

/// Check one key the defaults do not show: the defaults with just that key
/// (at its merged value) must deserialise into `T`. serde names the fields
/// it expected, `Option` fields included.
fn check_absent<T: DeserializeOwned>(
    defaults: &toml::Value,
    merged: &toml::Value,
    a: &Absent,
) -> Result<()> {
    let parts: Vec<&str> = a.path.split('.').collect();
    let mut from = merged;
    for p in &parts {
        from = &from[*p];
    }
    let mut probe = defaults.clone();
    let mut cur = &mut probe;
    for (i, p) in parts.iter().enumerate() {
        let t = cur
            .as_table_mut()
            .expect("tables along the path were merged");
        if i + 1 == parts.len() {
            t.insert(p.to_string(), from.clone());
            break;
        }
        cur = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(Default::default()));
    }
    let text = toml::to_string(&probe).context("re-serialising the config")?;
    let Err(e) = toml::from_str::<T>(&text) else {
        return Ok(());
    };
    let msg = e.to_string();
    let line = msg
        .lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or(&msg)
        .trim();
    if line.contains("unknown field") {
        bail!("{}unknown config key `{}` ({line})", a.source, a.path);
    }
    bail!("{}config key `{}`: {line}", a.source, a.path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Serialize, Deserialize, PartialEq, Default)]
    #[serde(deny_unknown_fields, default)]
    struct Inner {
        depth: usize,
        lr: f64,
        name: String,
    }
    #[derive(Debug, Serialize, Deserialize, PartialEq, Default)]
    #[serde(deny_unknown_fields, default)]
    struct Outer {
        planner: Inner,
        on: bool,
    }

    #[test]
    fn set_overrides_and_names_bad_keys() {
        let base = Outer::default();
        let c: Outer = resolve(
            &base,
            None,
            &[
                "planner.depth=3".into(),
                "planner.lr=1".into(),
                "planner.name=x".into(),
                "on=true".into(),
            ],
        )
        .unwrap();
        assert_eq!(
            c.planner,
            Inner {
                depth: 3,
                lr: 1.0,
                name: "x".into()
            }
        );
        assert!(c.on);
        let e = resolve(&base, None, &["planner.deptj=3".into()]).unwrap_err();
        assert!(format!("{e:#}").contains("planner.deptj"), "{e:#}");
        let e = resolve(&base, None, &["planner.depth=deep".into()]).unwrap_err();
        assert!(format!("{e:#}").contains("planner.depth"), "{e:#}");
    }

    #[test]
    fn file_keys_are_checked() {
        let dir = std::env::temp_dir().join(format!("eatc-cfg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("c.toml");
        std::fs::write(&f, "[planner]\ndepth = 2\nwidth = 3\n").unwrap();
        let e = resolve(&Outer::default(), Some(&f), &[]).unwrap_err();
        let msg = format!("{e:#}");
        assert!(
            msg.contains("planner.width") && msg.contains("c.toml"),
            "{msg}"
        );
        std::fs::write(&f, "[planner]\ndepth = 2\n").unwrap();
        let c: Outer = resolve(&Outer::default(), Some(&f), &[]).unwrap();
        assert_eq!(c.planner.depth, 2);
    }

    #[derive(Debug, Serialize, Deserialize, PartialEq, Default)]
    #[serde(deny_unknown_fields, default)]
    struct WithOption {
        target: Option<f32>,
        steps: usize,
    }
    #[derive(Debug, Serialize, Deserialize, PartialEq, Default)]
    #[serde(deny_unknown_fields, default)]
    struct OuterOpt {
        sac: WithOption,
    }

    #[test]
    fn option_fields_that_default_to_none_can_be_set() {
        let c: OuterOpt = resolve(&OuterOpt::default(), None, &["sac.target=-1.5".into()]).unwrap();
        assert_eq!(c.sac.target, Some(-1.5));
        let c: OuterOpt = resolve(&OuterOpt::default(), None, &["sac.target=2".into()]).unwrap();
        assert_eq!(c.sac.target, Some(2.0));
        let dir = std::env::temp_dir().join(format!("eatc-cfg-opt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("o.toml");
        std::fs::write(&f, "[sac]\ntarget = 0.25\n").unwrap();
        let c: OuterOpt = resolve(&OuterOpt::default(), Some(&f), &[]).unwrap();
        assert_eq!(c.sac.target, Some(0.25));
        // a typo is still an unknown key, and serde lists the Option field too
        let e = resolve(&OuterOpt::default(), None, &["sac.targte=1".into()]).unwrap_err();
        let msg = format!("{e:#}");
        assert!(
            msg.contains("unknown config key `sac.targte`") && msg.contains("`target`"),
            "{msg}"
        );
        std::fs::write(&f, "[sac]\ntargte = 0.25\n").unwrap();
        let e = resolve(&OuterOpt::default(), Some(&f), &[]).unwrap_err();
        let msg = format!("{e:#}");
        assert!(
            msg.contains("sac.targte") && msg.contains("o.toml"),
            "{msg}"
        );
        // a wrong type for an Option field names the key
        let e = resolve(&OuterOpt::default(), None, &["sac.target=high".into()]).unwrap_err();
        let msg = format!("{e:#}");
        assert!(msg.contains("config key `sac.target`"), "{msg}");
        // a missing table along the path is an unknown key too
        let e = resolve(&OuterOpt::default(), None, &["sack.target=1".into()]).unwrap_err();
        assert!(format!("{e:#}").contains("unknown config key `sack.target`"));
    }
}

/// Random `--set` arguments and TOML files against the real run config: an
/// error naming the key, never a panic.
#[cfg(test)]
mod fuzz {
    use super::*;
    use crate::config::{Preset, RunConfig};
    use proptest::prelude::*;

    /// Keys of the real config, a few bad ones, and nested paths.
    fn key() -> impl Strategy<Value = String> {
        prop_oneof![
            Just("sac.hidden".to_string()),
            Just("discrete_sac.buffer_capacity".to_string()),
            Just("planner.lr".to_string()),
            Just("trainer.method".to_string()),
            Just("trainer.depth".to_string()),
            Just("run".to_string()),
            Just("sac.hidden.x".to_string()),
            Just("".to_string()),
            Just(".".to_string()),
            "[a-z_.]{0,20}",
        ]
    }

    fn value() -> impl Strategy<Value = String> {
        prop_oneof![
            Just("[]".to_string()),
            Just("nan".to_string()),
            Just("1e400".to_string()),
            Just("-1".to_string()),
            Just("{a = 1}".to_string()),
            Just("\"x".to_string()),
            Just("[1, [2]]".to_string()),
            any::<String>(),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

        #[test]
        fn any_set_is_an_error_or_a_config(sets in proptest::collection::vec((key(), value()), 1..4)) {
            let base = RunConfig::preset(Preset::Smoke);
            let sets: Vec<String> = sets.into_iter().map(|(k, v)| format!("{k}={v}")).collect();
            if let Ok(cfg) = resolve(&base, None, &sets) {
                let _ = cfg.validate();
            }
        }

        #[test]
        fn any_config_file_is_an_error_or_a_config(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
            let dir = std::env::temp_dir().join(format!("eatc-fuzz-cfg-{}", std::process::id()));
            std::fs::create_dir_all(&dir).unwrap();
            let f = dir.join("c.toml");
            // half random bytes, half random text under a real section
            let mut text = b"[planner]\n".to_vec();
            text.extend(&bytes);
            for content in [&bytes, &text] {
                std::fs::write(&f, content).unwrap();
                if let Ok(cfg) = resolve(&RunConfig::preset(Preset::Smoke), Some(&f), &[]) {
                    let _ = cfg.validate();
                }
            }
        }
    }
}
