//! Workspace-level integration tests of EAT-C in Rust (not published; no
//! API). The tests live beside this file:
//!
//! - `architecture.rs`: the dependency-direction invariants of
//!   `docs/ARCHITECTURE.md`, checked over `cargo metadata`;
//! - `planner_learning.rs`: the real planner learns on a real gridworld task
//!   under the real trainer (a scripted agent, so only the planner learns);
//! - `generator_learning.rs`: the real environment generator learns to slow
//!   the same scripted agent on a gridworld layout;
//! - `compose.rs`: the library crates composed through `eatc-core`'s traits
//!   without the `eatc` binary — the real SAC, planner and generator on the
//!   gridworld and the pusher — trained, checkpointed and resumed exactly.
//!
//! Run them with `cargo test -p eatc-tests`.
