//! The names a sweep file may use — methods, benchmarks, presets — with
//! their display labels, and the check that a list uses only known names.

use anyhow::{bail, Result};

/// Benchmarks the `eatc` binary knows (`eatc train --env`).
pub const BENCHMARKS: &[&str] = &[
    "gridworld-hunting",
    "gridworld-scavenging",
    "gridworld-salad",
    "pusher",
    "arm",
];

/// EAT-C and its ablations of paper Table 2 (switches of `eatc-core`'s
/// trainer).
pub const CORE_METHODS: &[&str] = &["eatc", "no-eg", "no-planner", "sac"];

/// The paper's baselines and the EAT-C variants built with a baseline's part
/// (`eatc-baselines`); with [`CORE_METHODS`], every `eatc train --method`.
pub const BASELINE_METHODS: &[&str] = &[
    "alp-gmm",
    "poet",
    "ecological",
    "hrl",
    "vds",
    "sgt-pg",
    "eatc-eg-poet",
    "alp-gmm-all",
];

/// Presets of `eatc train --preset`.
pub const PRESETS: &[&str] = &["smoke", "small", "medium", "paper"];

/// Whether `m` is a method name a sweep file may use.
pub fn known_method(m: &str) -> bool {
    CORE_METHODS.contains(&m) || BASELINE_METHODS.contains(&m)
}

/// The paper's display name of a method.
pub fn method_label(m: &str) -> String {
    match m {
        "eatc" => "EAT-C",
        "no-eg" => "EAT-C (no EG)",
        "no-planner" => "EAT-C (no Planner)",
        "sac" => "SAC",
        "alp-gmm" => "ALP-GMM",
        "poet" => "POET",
        "ecological" => "Ecological RL",
        "hrl" => "Hierarchical RL",
        "vds" => "VDS",
        "sgt-pg" => "SGT-PG",
        "eatc-eg-poet" => "EAT-C (EG → POET)",
        "alp-gmm-all" => "ALP-GMM (control all)",
        other => other,
    }
    .to_string()
}

/// The display name of a benchmark.
pub fn benchmark_label(b: &str) -> String {
    match b {
        "gridworld-hunting" => "Hunting",
        "gridworld-scavenging" => "Scavenging",
        "gridworld-salad" => "Salad-making",
        "pusher" => "2D Pusher",
        "arm" => "7DoF Arm",
        other => other,
    }
    .to_string()
}

pub(super) fn all_methods() -> Vec<&'static str> {
    CORE_METHODS
        .iter()
        .chain(BASELINE_METHODS)
        .copied()
        .collect()
}

pub(super) fn check_names(
    field: &str,
    names: &[String],
    known: impl Fn(&str) -> bool,
    all: &[&str],
) -> Result<()> {
    if names.is_empty() {
        bail!("{field} = []: the list is empty");
    }
    for (i, n) in names.iter().enumerate() {
        if !known(n) {
            bail!("{field}[{i}] = {n:?}: unknown; known: {}", all.join(", "));
        }
        if names[..i].contains(n) {
            bail!("{field}[{i}] = {n:?}: listed twice");
        }
    }
    Ok(())
}
