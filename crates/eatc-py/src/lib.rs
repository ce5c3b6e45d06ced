//! # eatc-py
//!
//! Python bindings of the EAT-C simulators (the extension module
//! `eatc._eatc` of the Python package `eatc`): [`PyEnv`] is one simulator of
//! any registered kind, [`PyVecEnv`] steps N of them inside Rust in one call
//! (writing into numpy buffers allocated once, optionally on a thread pool)
//! with Gymnasium's next-step autoreset. The Gymnasium classes that wrap them
//! are Python (`python/eatc/`); see `docs/PYTHON.md`.
//!
//! Simulators are bound through their public constructors and the
//! `eatc-core` traits only; every space is read from the environment's
//! [`eatc_core::EnvSpec`] at run time.

//! Without the `python` feature the crate is the pure-Rust part (simulator
//! dispatch, task selection, rasteriser), so `cargo test --workspace` needs
//! no Python; maturin builds with `extension-module` (see `pyproject.toml`).

pub mod raster;
pub mod sim;

#[cfg(feature = "python")]
mod py;
#[cfg(feature = "python")]
mod vec_env;

#[cfg(feature = "python")]
pub use py::PyEnv;
#[cfg(feature = "python")]
pub use vec_env::PyVecEnv;
