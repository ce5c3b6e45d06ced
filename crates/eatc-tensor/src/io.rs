//! Save and load a [`ParamStore`] as safetensors.

use std::borrow::Cow;
use std::collections::HashMap;
use std::path::Path;

use safetensors::tensor::{Dtype, SafeTensors, View};

use crate::param::{Param, SaveLayout};
use crate::{ParamStore, TensorError};

/// One parameter prepared for serialisation (little-endian f32 bytes in the
/// file layout).
struct Blob {
    shape: Vec<usize>,
    bytes: Vec<u8>,
}

impl View for &Blob {
    fn dtype(&self) -> Dtype {
        Dtype::F32
    }
    fn shape(&self) -> &[usize] {
        &self.shape
    }
    fn data(&self) -> Cow<'_, [u8]> {
        Cow::Borrowed(&self.bytes)
    }
    fn data_len(&self) -> usize {
        self.bytes.len()
    }
}

fn to_file_layout(p: &Param) -> Vec<f32> {
    match p.layout {
        SaveLayout::AsIs | SaveLayout::Vector => p.value.clone(),
        SaveLayout::Transposed => {
            let mut out = vec![0.0; p.value.len()];
            for r in 0..p.rows {
                for c in 0..p.cols {
                    out[c * p.rows + r] = p.value[r * p.cols + c];
                }
            }
            out
        }
    }
}

fn from_file_layout(p: &Param, file: &[f32], dst: &mut [f32]) {
    match p.layout {
        SaveLayout::AsIs | SaveLayout::Vector => dst.copy_from_slice(file),
        SaveLayout::Transposed => {
            for r in 0..p.rows {
                for c in 0..p.cols {
                    dst[r * p.cols + c] = file[c * p.rows + r];
                }
            }
        }
    }
}

impl ParamStore {
    /// Serialise all parameters to safetensors bytes (F32, little-endian,
    /// shapes in each parameter's [`SaveLayout`]; linear weights as PyTorch's
    /// `[out_features, in_features]`). The header metadata holds
    /// `{"format": "pt"}` like PyTorch's `save_file`.
    pub fn to_safetensors_bytes(&self) -> Result<Vec<u8>, TensorError> {
        let blobs: Vec<(String, Blob)> = self
            .params
            .iter()
            .map(|p| {
                let vals = to_file_layout(p);
                let mut bytes = Vec::with_capacity(vals.len() * 4);
                for v in vals {
                    bytes.extend_from_slice(&v.to_le_bytes());
                }
                (
                    p.name.clone(),
                    Blob {
                        shape: p.saved_shape(),
                        bytes,
                    },
                )
            })
            .collect();
        let meta = HashMap::from([("format".to_string(), "pt".to_string())]);
        safetensors::serialize(blobs.iter().map(|(n, b)| (n.as_str(), b)), Some(meta)).map_err(
            |e| TensorError::Format {
                file: "<memory>".into(),
                message: e.to_string(),
            },
        )
    }

    /// Save all parameters to a safetensors file.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), TensorError> {
        let path = path.as_ref();
        let bytes = self.to_safetensors_bytes()?;
        std::fs::write(path, &bytes).map_err(|source| TensorError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        tracing::debug!(file = %path.display(), bytes = bytes.len(), "saved parameters");
        Ok(())
    }

    /// Load all parameter values from a safetensors file. The file must hold
    /// exactly this store's names with matching shapes and dtype F32;
    /// otherwise nothing is changed and the error names the tensor.
    /// Gradients are left absent.
    pub fn load(&mut self, path: impl AsRef<Path>) -> Result<(), TensorError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|source| TensorError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        self.load_safetensors_bytes(&bytes, &path.display().to_string())
    }

    /// Load from safetensors bytes; `file` names the source in errors.
    /// Validates everything before changing any value.
    pub fn load_safetensors_bytes(&mut self, bytes: &[u8], file: &str) -> Result<(), TensorError> {
        let st = SafeTensors::deserialize(bytes).map_err(|e| TensorError::Format {
            file: file.to_string(),
            message: e.to_string(),
        })?;
        // Unexpected tensors first (sorted for a deterministic message).
        let mut names: Vec<&str> = st.names();
        names.sort_unstable();
        for name in &names {
            if self.id(name).is_none() {
                return Err(TensorError::UnexpectedTensor {
                    file: file.to_string(),
                    name: (*name).to_string(),
                });
            }
        }
        let mut decoded: Vec<Vec<f32>> = Vec::with_capacity(self.params.len());
        for p in &self.params {
            let view = st.tensor(&p.name).map_err(|_| TensorError::MissingTensor {
                file: file.to_string(),
                name: p.name.clone(),
            })?;
            if view.dtype() != Dtype::F32 {
                return Err(TensorError::DtypeMismatch {
                    file: file.to_string(),
                    name: p.name.clone(),
                    found: format!("{:?}", view.dtype()),
                });
            }
            let expected = p.saved_shape();
            if view.shape() != expected.as_slice() {
                return Err(TensorError::ShapeMismatch {
                    file: file.to_string(),
                    name: p.name.clone(),
                    expected,
                    found: view.shape().to_vec(),
                });
            }
            let data = view.data();
            if data.len() != p.value.len() * 4 {
                return Err(TensorError::Format {
                    file: file.to_string(),
                    message: format!("tensor `{}` has {} bytes", p.name, data.len()),
                });
            }
            let vals: Vec<f32> = data
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect();
            decoded.push(vals);
        }
        self.version = crate::param::next_version();
        tracing::debug!(file, tensors = decoded.len(), "loaded parameters");
        for (p, vals) in self.params.iter_mut().zip(decoded) {
            let mut dst = std::mem::take(&mut p.value);
            from_file_layout(p, &vals, &mut dst);
            p.value = dst;
            p.grad_stale = true;
        }
        Ok(())
    }
}
