//! Sweep files (`experiments/*.toml`): parsing and validation.
//!
//! A sweep is methods × benchmarks × seeds at one preset, with `--set`
//! overrides for every run, per benchmark and per method. Every mistake is
//! reported with the file and the entry before anything runs.
//!
//! [`names`] holds the method, benchmark and preset names a sweep may use
//! and their display labels; [`sweep_file`] parses and validates the sweep
//! itself (runs, seeds, overrides, Slurm settings); [`report_schema`] parses
//! its `[report]` section (the tables and figures of `cargo xtask report`).

mod names;
mod report_schema;
mod sweep_file;

pub use names::{all_methods, benchmark_label, method_label};
pub use report_schema::{Column, CurveSpec, Source, StepPoints, TableKind, TableSpec};
pub use sweep_file::{RunSpec, Sweep};

#[cfg(test)]
mod tests;
