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

/// Set `path` (dotted, e.g. `planner.depth`) in `root` to `value`. The key
/// must exist already: the defaults name every key, so a missing key is a typo.
pub fn set_path(root: &mut toml::Value, path: &str, value: &str) -> Result<()> {
    let mut cur = root;
    let parts: Vec<&str> = path.split('.').collect();
    for (i, part) in parts.iter().enumerate() {
        let table = cur
            .as_table_mut()
            .ok_or_else(|| anyhow!("`{}` is not a table", parts[..i].join(".")))?;
        if !table.contains_key(*part) {
            let mut known: Vec<&String> = table.keys().collect();
            known.sort();
            let known: Vec<&str> = known.iter().map(|s| s.as_str()).collect();
            bail!(
                "unknown config key `{path}` (no `{part}` here; known: {})",
                known.join(", ")
            );
        }
        if i + 1 == parts.len() {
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
        cur = table.get_mut(*part).expect("checked above");
    }
    Ok(())
}

/// Merge `overlay` into `base` key by key; a key absent from `base` is an error
/// naming it (with `source` for the message).
pub fn merge(
    base: &mut toml::Value,
    overlay: &toml::Value,
    prefix: &str,
    source: &str,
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
                let mut known: Vec<&str> = b.keys().map(|s| s.as_str()).collect();
                known.sort();
                bail!(
                    "{source}: unknown config key `{key}` (known here: {})",
                    known.join(", ")
                );
            }
            Some(slot) if slot.is_table() => merge(slot, v, &key, source)?,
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
    let mut value = toml::Value::try_from(base).context("serialising the default config")?;
    if let Some(path) = file {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading config file {}", path.display()))?;
        let overlay: toml::Value =
            toml::from_str(&text).map_err(|e| anyhow!("{}: {e}", path.display()))?;
        merge(&mut value, &overlay, "", &path.display().to_string())?;
    }
    for s in sets {
        let (k, v) = s
            .split_once('=')
            .ok_or_else(|| anyhow!("--set `{s}`: expected key=value"))?;
        set_path(&mut value, k.trim(), v.trim()).with_context(|| format!("--set {s}"))?;
    }
    let text = toml::to_string(&value).context("re-serialising the config")?;
    toml::from_str(&text).map_err(|e| anyhow!("invalid config: {e}"))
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
}
