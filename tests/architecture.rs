//! The dependency-direction invariants of docs/ARCHITECTURE.md, checked over
//! `cargo metadata` so they cannot rot.

use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

fn workspace_deps() -> BTreeMap<String, BTreeSet<String>> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo metadata runs");
    assert!(
        out.status.success(),
        "cargo metadata failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: Value = serde_json::from_slice(&out.stdout).expect("metadata is JSON");
    let mut deps = BTreeMap::new();
    for pkg in meta["packages"].as_array().expect("packages") {
        let name = pkg["name"].as_str().expect("name").to_string();
        // normal (non-dev, non-build) dependencies only
        let normal: BTreeSet<String> = pkg["dependencies"]
            .as_array()
            .expect("dependencies")
            .iter()
            .filter(|d| d["kind"].is_null())
            .map(|d| d["name"].as_str().expect("dep name").to_string())
            .collect();
        deps.insert(name, normal);
    }
    deps
}

const SIMULATORS: [&str; 3] = ["eatc-gridworld", "eatc-pusher", "eatc-arm"];
const LEARNERS: [&str; 5] = [
    "eatc-tensor",
    "eatc-rl",
    "eatc-planner",
    "eatc-envgen",
    "eatc-baselines",
];

#[test]
fn core_depends_on_no_workspace_crate_and_no_numerics() {
    let deps = workspace_deps();
    let core = &deps["eatc-core"];
    for bad in [
        "faer", "rapier2d", "parry3d", "parry2d", "clarabel", "glam", "urdf-rs", "anyhow", "clap",
    ] {
        assert!(!core.contains(bad), "eatc-core must not depend on {bad}");
    }
    assert!(
        core.iter().all(|d| !d.starts_with("eatc")),
        "eatc-core depends on {core:?}"
    );
}

#[test]
fn tensor_depends_on_no_workspace_crate() {
    let deps = workspace_deps();
    let tensor = &deps["eatc-tensor"];
    assert!(
        tensor.iter().all(|d| !d.starts_with("eatc")),
        "eatc-tensor is a leaf a tensor user can depend on alone; it depends on {tensor:?}"
    );
}

#[test]
fn simulators_never_depend_on_learners() {
    let deps = workspace_deps();
    for sim in SIMULATORS {
        let d = &deps[sim];
        assert!(
            d.contains("eatc-core"),
            "{sim} implements eatc-core's traits"
        );
        for l in LEARNERS.iter().chain(SIMULATORS.iter()) {
            assert!(!d.contains(*l), "{sim} must not depend on {l}");
        }
    }
}

#[test]
fn learners_never_depend_on_simulators() {
    let deps = workspace_deps();
    for l in LEARNERS {
        for sim in SIMULATORS {
            assert!(!deps[l].contains(sim), "{l} must not depend on {sim}");
        }
    }
}

#[test]
fn only_the_binaries_use_cli_crates() {
    let deps = workspace_deps();
    for (name, d) in &deps {
        if name == "eatc" || name == "xtask" {
            continue;
        }
        for cli in ["anyhow", "clap", "indicatif"] {
            assert!(!d.contains(cli), "library {name} must not depend on {cli}");
        }
    }
}

/// Every `.rs` file under `dir`.
fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("readable source folder") {
        let path = entry.expect("folder entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The trainer is switched by `Components`; the method names and their
/// switches live with the baselines (`eatc_baselines::Method`), so adding a
/// method leaves `eatc-core` alone. Its sources name no method: no `Method`
/// type and no method name as a string.
#[test]
fn core_names_no_method() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../crates/eatc-core/src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    assert!(files.len() > 5, "eatc-core's sources at {}", src.display());
    for f in files {
        let text = std::fs::read_to_string(&f).expect("readable source");
        for bad in ["enum Method", "Method::"] {
            assert!(!text.contains(bad), "{} contains `{bad}`", f.display());
        }
        for m in eatc_baselines::Method::ALL {
            let name = format!("\"{m}\"");
            assert!(
                !text.contains(&name),
                "{} names the method {name}",
                f.display()
            );
        }
    }
}

#[test]
fn the_binary_and_xtask_read_the_method_names_from_the_baselines() {
    let deps = workspace_deps();
    for user in ["eatc", "xtask"] {
        assert!(
            deps[user].contains("eatc-baselines"),
            "{user} takes `Method` from eatc-baselines"
        );
    }
}
