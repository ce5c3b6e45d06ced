//! The dependency-direction invariants of docs/ARCHITECTURE.md, checked over
//! `cargo metadata` so they cannot rot.

use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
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
