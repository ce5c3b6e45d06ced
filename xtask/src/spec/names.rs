//! The names a sweep file may use — methods, benchmarks, presets — with
//! their display labels, and the check that a list uses only known names.

use anyhow::{bail, Result};
use eatc_baselines::Method;

/// Benchmarks the `eatc` binary knows (`eatc train --env`).
pub const BENCHMARKS: &[&str] = &[
    "gridworld-hunting",
    "gridworld-scavenging",
    "gridworld-salad",
    "pusher",
    "arm",
];

/// Presets of `eatc train --preset`.
pub const PRESETS: &[&str] = &["smoke", "small", "medium", "paper"];

/// Whether `m` is a method name a sweep file may use: one of
/// `eatc_baselines::Method::ALL`, the list `eatc train --method` accepts.
pub fn known_method(m: &str) -> bool {
    m.parse::<Method>().is_ok()
}

/// The paper's display name of a method (`m` itself when unknown).
pub fn method_label(m: &str) -> String {
    let Ok(method) = m.parse::<Method>() else {
        return m.to_string();
    };
    match method {
        Method::Eatc => "EAT-C",
        Method::NoEg => "EAT-C (no EG)",
        Method::NoPlanner => "EAT-C (no Planner)",
        Method::Sac => "SAC",
        Method::AlpGmm => "ALP-GMM",
        Method::Poet => "POET",
        Method::Ecological => "Ecological RL",
        Method::Hrl => "Hierarchical RL",
        Method::Vds => "VDS",
        Method::SgtPg => "SGT-PG",
        Method::EatcEgPoet => "EAT-C (EG → POET)",
        Method::AlpGmmAll => "ALP-GMM (control all)",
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

/// Every method name, in `Method::ALL`'s order.
pub fn all_methods() -> Vec<&'static str> {
    Method::ALL.iter().map(|m| m.name()).collect()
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
