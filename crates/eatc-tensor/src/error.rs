//! The crate's error type.

use std::path::PathBuf;

/// Errors of `eatc-tensor`: all of them concern parameter files (shape and
/// dimension mismatches inside the library are contract violations and
/// panic, like faer's).
#[derive(Debug, thiserror::Error)]
pub enum TensorError {
    /// Reading or writing a parameter file failed.
    #[error("I/O error on `{path}`: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file is not a valid safetensors file (truncated, corrupt header,
    /// offsets out of range, ...).
    #[error("`{file}` is not a valid safetensors file: {message}")]
    Format {
        /// The file (or the name given to an in-memory buffer).
        file: String,
        /// What is wrong, from the safetensors parser.
        message: String,
    },
    /// A parameter of the store has no tensor in the file.
    #[error("`{file}` has no tensor `{name}`")]
    MissingTensor {
        /// The file.
        file: String,
        /// The parameter name.
        name: String,
    },
    /// The file holds a tensor that the store has no parameter for.
    #[error("`{file}` holds an unexpected tensor `{name}`")]
    UnexpectedTensor {
        /// The file.
        file: String,
        /// The tensor name.
        name: String,
    },
    /// A tensor has the wrong shape (shapes in the file's layout, i.e.
    /// PyTorch's `[out_features, in_features]` for linear weights).
    #[error("tensor `{name}` in `{file}` has shape {found:?}, expected {expected:?}")]
    ShapeMismatch {
        /// The file.
        file: String,
        /// The tensor name.
        name: String,
        /// The shape the store expects.
        expected: Vec<usize>,
        /// The shape in the file.
        found: Vec<usize>,
    },
    /// A tensor is not float32.
    #[error("tensor `{name}` in `{file}` has dtype {found}, expected F32")]
    DtypeMismatch {
        /// The file.
        file: String,
        /// The tensor name.
        name: String,
        /// The dtype in the file.
        found: String,
    },
}
