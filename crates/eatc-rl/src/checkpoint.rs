//! Checkpoint files: the on-disk layout shared by the learners.
//!
//! A checkpoint is a directory:
//!
//! | file | content |
//! |---|---|
//! | `meta.json` | format name and version, the learner's config, dimensions, counters (env steps, updates), α / `log α`, the caller's RNG state (ChaCha8, serde), the replay ring cursor |
//! | `<net>.safetensors` | each network's weights (the SACs: `actor`, `critic_qf0`, `critic_qf1`, `critic_target_qf0`, `critic_target_qf1`; A2C: `a2c`), PyTorch layout (`[out, in]` weights) |
//! | `optim.safetensors` | every Adam moment `"<opt>.m.<param>"`, `"<opt>.v.<param>"` |
//! | `replay.safetensors` | the valid rows of the replay buffer (`obs`, `actions`, `rewards`, `next_obs`, `terminated`, `truncated`, `goals`), unless skipped with [`ReplaySave::Skip`] |
//!
//! Everything a resumed run needs to continue bit-exactly (with one thread)
//! is in there; a missing, truncated or mismatched file is an
//! [`RlError::Checkpoint`] naming the file and tensor.

use crate::common::tensor_err;
use crate::replay::ReplayBuffer;
use crate::RlError;
use eatc_tensor::{Adam, ParamStore};
use safetensors::{Dtype, SafeTensors};
use serde::{de::DeserializeOwned, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The moments of `opt` (in `optim.safetensors`) as named arrays `"{prefix}.m.{param}"`,
/// `"{prefix}.v.{param}"`.
pub(crate) fn export_adam<'a>(
    opt: &'a Adam,
    store: &ParamStore,
    prefix: &str,
    out: &mut Vec<(String, Vec<usize>, &'a [f32])>,
) {
    for (k, id) in store.ids().enumerate() {
        let (m, v) = opt.moments(k);
        out.push((format!("{prefix}.m.{}", store.name(id)), vec![m.len()], m));
        out.push((format!("{prefix}.v.{}", store.name(id)), vec![v.len()], v));
    }
}

/// Restore the moments of `opt` (from `arrays`) and its step counts (from
/// `meta.json`, read by the caller).
pub(crate) fn import_adam(
    opt: &mut Adam,
    store: &ParamStore,
    prefix: &str,
    arrays: &mut Arrays,
    steps: &[u64],
    meta: &std::path::Path,
) -> Result<(), RlError> {
    if steps.len() != opt.steps().len() {
        return Err(RlError::ckpt(
            meta,
            format!(
                "`{prefix}` has {} step counts, expected {}",
                steps.len(),
                opt.steps().len()
            ),
        ));
    }
    let mut moments = Vec::with_capacity(steps.len());
    for (k, id) in store.ids().enumerate() {
        let n = opt.moments(k).0.len();
        let m = arrays.take(&format!("{prefix}.m.{}", store.name(id)), &[n])?;
        let v = arrays.take(&format!("{prefix}.v.{}", store.name(id)), &[n])?;
        moments.push((m, v));
    }
    opt.set_state(moments, steps.to_vec())
        .map_err(|e| RlError::ckpt(meta, format!("`{prefix}`: {e}")))
}

/// Whether a checkpoint includes the replay buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, serde::Deserialize)]
pub enum ReplaySave {
    /// Save the buffer (the default): a resumed SAC continues on the same data
    /// and does not dip.
    #[default]
    Include,
    /// Skip it (small checkpoints, e.g. for evaluation only); a resumed run
    /// starts with an empty buffer.
    Skip,
}

/// An `f32` array borrowed for writing: on a little-endian machine its
/// bytes are the file's bytes, so nothing is copied.
struct F32View<'a> {
    shape: &'a [usize],
    data: &'a [f32],
}

impl safetensors::View for &F32View<'_> {
    fn dtype(&self) -> Dtype {
        Dtype::F32
    }
    fn shape(&self) -> &[usize] {
        self.shape
    }
    fn data(&self) -> std::borrow::Cow<'_, [u8]> {
        if cfg!(target_endian = "little") {
            std::borrow::Cow::Borrowed(bytemuck::cast_slice(self.data))
        } else {
            std::borrow::Cow::Owned(self.data.iter().flat_map(|v| v.to_le_bytes()).collect())
        }
    }
    fn data_len(&self) -> usize {
        self.data.len() * 4
    }
}

/// Write named `f32` arrays (`name`, shape, data) to a safetensors file,
/// streaming each array from where it lies: a replay buffer of a gigabyte
/// is written without a copy of it in memory (assembling the file in memory
/// first would triple a run's footprint while it checkpoints;
/// docs/PERFORMANCE.md).
pub(crate) fn save_arrays(
    path: &Path,
    arrays: &[(String, Vec<usize>, &[f32])],
) -> Result<(), RlError> {
    let views: Vec<(&str, F32View<'_>)> = arrays
        .iter()
        .map(|(name, shape, data)| {
            assert_eq!(
                shape.iter().product::<usize>(),
                data.len(),
                "save_arrays: `{name}` shape"
            );
            (name.as_str(), F32View { shape, data })
        })
        .collect();
    safetensors::serialize_to_file(views.iter().map(|(n, v)| (*n, v)), None, path).map_err(|e| {
        match e {
            safetensors::SafeTensorError::IoError(e) => RlError::io(path, e),
            e => RlError::ckpt(path, e.to_string()),
        }
    })
}

/// Named arrays read from a safetensors file.
pub(crate) struct Arrays {
    path: PathBuf,
    map: HashMap<String, (Vec<usize>, Vec<f32>)>,
}

/// Parse a safetensors file's bytes (`path` names it in errors).
fn parse_safetensors<'a>(bytes: &'a [u8], path: &Path) -> Result<SafeTensors<'a>, RlError> {
    SafeTensors::deserialize(bytes)
        .map_err(|e| RlError::ckpt(path, format!("not a valid safetensors file: {e}")))
}

/// The tensor `name` of `st`, which must be F32 with shape `shape`.
fn f32_tensor<'a>(
    st: &SafeTensors<'a>,
    path: &Path,
    name: &str,
    shape: &[usize],
) -> Result<safetensors::tensor::TensorView<'a>, RlError> {
    let view = st
        .tensor(name)
        .map_err(|_| RlError::ckpt(path, format!("missing tensor `{name}`")))?;
    if view.dtype() != Dtype::F32 {
        return Err(RlError::ckpt(
            path,
            format!("tensor `{name}` has dtype {:?}, expected F32", view.dtype()),
        ));
    }
    if view.shape() != shape {
        return Err(RlError::ckpt(
            path,
            format!(
                "tensor `{name}` has shape {:?}, expected {shape:?}",
                view.shape()
            ),
        ));
    }
    Ok(view)
}

/// The little-endian f32 values of a tensor's bytes.
fn f32_values(data: &[u8]) -> impl Iterator<Item = f32> + '_ {
    data.chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
}

/// The first (in name order) of `names` that `expected` does not hold.
fn unexpected<'a>(names: impl IntoIterator<Item = &'a str>, expected: &[&str]) -> Option<String> {
    names
        .into_iter()
        .filter(|n| !expected.contains(n))
        .min()
        .map(str::to_string)
}

impl Arrays {
    /// Read and validate a file (all tensors must be F32).
    pub(crate) fn load(path: &Path) -> Result<Self, RlError> {
        let bytes = std::fs::read(path).map_err(|e| RlError::io(path, e))?;
        let st = parse_safetensors(&bytes, path)?;
        let mut map = HashMap::new();
        for (name, view) in st.tensors() {
            if view.dtype() != Dtype::F32 {
                return Err(RlError::ckpt(
                    path,
                    format!("tensor `{name}` has dtype {:?}, expected F32", view.dtype()),
                ));
            }
            let data = f32_values(view.data()).collect();
            map.insert(name, (view.shape().to_vec(), data));
        }
        Ok(Arrays {
            path: path.to_path_buf(),
            map,
        })
    }

    /// Take the tensor `name`, which must have shape `shape`.
    pub(crate) fn take(&mut self, name: &str, shape: &[usize]) -> Result<Vec<f32>, RlError> {
        let (s, data) = self
            .map
            .remove(name)
            .ok_or_else(|| RlError::ckpt(&self.path, format!("missing tensor `{name}`")))?;
        if s != shape {
            return Err(RlError::ckpt(
                &self.path,
                format!("tensor `{name}` has shape {s:?}, expected {shape:?}"),
            ));
        }
        Ok(data)
    }

    /// Error if tensors remain that nobody took.
    pub(crate) fn finish(self) -> Result<(), RlError> {
        match unexpected(self.map.keys().map(String::as_str), &[]) {
            None => Ok(()),
            Some(name) => Err(RlError::ckpt(
                &self.path,
                format!("unexpected tensor `{name}`"),
            )),
        }
    }
}

/// The weight files of an actor-critic checkpoint (both SACs), in the
/// order actor, critics, target critics.
pub(crate) const SAC_STORES: [&str; 5] = [
    "actor",
    "critic_qf0",
    "critic_qf1",
    "critic_target_qf0",
    "critic_target_qf1",
];

/// The optimiser prefixes in `optim.safetensors`: the actor's (for store 0),
/// then each critic's (stores 1 and 2).
const SAC_OPTIMS: [&str; 3] = ["actor", "critic0", "critic1"];

/// Save what both SACs share: the five stores ([`SAC_STORES`]), the
/// optimisers of the actor and the two critics (`opts`, in that order) and
/// the replay buffer (unless skipped); returns the ring cursor for
/// `meta.json`.
pub(crate) fn save_actor_critic(
    dir: &Path,
    stores: [&ParamStore; 5],
    opts: [&Adam; 3],
    replay: &ReplayBuffer,
    save: ReplaySave,
) -> Result<Option<ReplayCursor>, RlError> {
    create_dir(dir)?;
    for (name, store) in SAC_STORES.iter().zip(stores) {
        let p = dir.join(format!("{name}.safetensors"));
        store.save(&p).map_err(|e| tensor_err(&p, e))?;
    }
    let mut arrays = Vec::new();
    for ((prefix, opt), store) in SAC_OPTIMS.iter().zip(opts).zip(stores) {
        export_adam(opt, store, prefix, &mut arrays);
    }
    save_arrays(&dir.join("optim.safetensors"), &arrays)?;
    match save {
        ReplaySave::Include => Ok(Some(save_replay(&dir.join("replay.safetensors"), replay)?)),
        ReplaySave::Skip => Ok(None),
    }
}

/// Save a SAC learner's weights, optimiser moments and (per `$save`) replay
/// buffer into `$dir`, and evaluate to its `meta.json` record: the struct
/// literal `$meta { variant fields }` completed with the fields both variants
/// share (counters, α and its optimiser, Adam step counts, the caller's RNG,
/// the replay cursor). Both variants name these fields alike, in the learner
/// (`actor_opt`, `critic_opts`, `replay`, …) and in their metadata.
macro_rules! save_sac {
    ($sac:expr, $dir:expr, $rng:expr, $save:expr, $meta:ident { $($field:ident: $value:expr),* $(,)? }) => {{
        let sac = $sac;
        let [c0, c1] = &sac.critic_opts;
        let replay = $crate::checkpoint::save_actor_critic(
            $dir,
            sac.stores(),
            [&sac.actor_opt, c0, c1],
            &sac.replay,
            $save,
        )?;
        $meta {
            $($field: $value,)*
            env_steps: sac.env_steps,
            updates: sac.updates,
            log_alpha: sac.log_alpha,
            alpha_adam: sac.alpha_opt,
            actor_adam_steps: sac.actor_opt.steps().to_vec(),
            critic_adam_steps: [c0.steps().to_vec(), c1.steps().to_vec()],
            rng: $rng.clone(),
            replay,
        }
    }};
}
pub(crate) use save_sac;

/// Restore into a freshly built SAC learner `$sac` what [`save_sac`] wrote
/// into `$dir`, with `$meta` read from `meta.json` (errors name `$meta_path`).
macro_rules! restore_sac {
    ($sac:expr, $dir:expr, $meta_path:expr, $meta:expr) => {{
        let sac = $sac;
        let meta = $meta;
        let [c0, c1] = &mut sac.critics;
        let [t0, t1] = &mut sac.targets;
        let [o0, o1] = &mut sac.critic_opts;
        $crate::checkpoint::load_actor_critic(
            $dir,
            $meta_path,
            [
                &mut sac.actor.store,
                &mut c0.store,
                &mut c1.store,
                &mut t0.store,
                &mut t1.store,
            ],
            [&mut sac.actor_opt, o0, o1],
            [
                &meta.actor_adam_steps,
                &meta.critic_adam_steps[0],
                &meta.critic_adam_steps[1],
            ],
            meta.replay,
            &mut sac.replay,
        )?;
        sac.env_steps = meta.env_steps;
        sac.updates = meta.updates;
        sac.log_alpha = meta.log_alpha;
        sac.alpha_opt = meta.alpha_adam;
    }};
}
pub(crate) use restore_sac;

/// Load what [`save_actor_critic`] wrote into a freshly built learner's
/// stores, optimisers (with the step counts `steps` from `meta.json`, named
/// by `meta` in errors) and replay buffer.
pub(crate) fn load_actor_critic(
    dir: &Path,
    meta: &Path,
    stores: [&mut ParamStore; 5],
    opts: [&mut Adam; 3],
    steps: [&[u64]; 3],
    cursor: Option<ReplayCursor>,
    replay: &mut ReplayBuffer,
) -> Result<(), RlError> {
    let mut loaded = Vec::with_capacity(5);
    for (name, store) in SAC_STORES.iter().zip(stores) {
        let p = dir.join(format!("{name}.safetensors"));
        store.load(&p).map_err(|e| tensor_err(&p, e))?;
        loaded.push(&*store);
    }
    let mut arrays = Arrays::load(&dir.join("optim.safetensors"))?;
    for (((prefix, opt), store), steps) in SAC_OPTIMS.iter().zip(opts).zip(loaded).zip(steps) {
        import_adam(opt, store, prefix, &mut arrays, steps, meta)?;
    }
    arrays.finish()?;
    if let Some(cursor) = cursor {
        load_replay(&dir.join("replay.safetensors"), cursor, replay)?;
    }
    Ok(())
}

/// Write a JSON file.
pub(crate) fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), RlError> {
    let text =
        serde_json::to_string_pretty(value).map_err(|e| RlError::ckpt(path, e.to_string()))?;
    std::fs::write(path, text).map_err(|e| RlError::io(path, e))
}

/// Read a JSON file.
pub(crate) fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T, RlError> {
    let text = std::fs::read_to_string(path).map_err(|e| RlError::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| RlError::ckpt(path, format!("malformed JSON: {e}")))
}

/// Create the checkpoint directory.
pub(crate) fn create_dir(dir: &Path) -> Result<(), RlError> {
    std::fs::create_dir_all(dir).map_err(|e| RlError::io(dir, e))
}

/// The ring cursor of a saved replay buffer (kept in `meta.json`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
pub(crate) struct ReplayCursor {
    pub pos: usize,
    pub len: usize,
    pub pushed: u64,
}

/// Save the buffer's valid rows; returns the cursor for `meta.json`.
pub(crate) fn save_replay(path: &Path, buf: &ReplayBuffer) -> Result<ReplayCursor, RlError> {
    let (pos, len, pushed) = buf.cursor();
    let arrays: Vec<(String, Vec<usize>, &[f32])> = buf
        .arrays()
        .into_iter()
        .map(|(n, w, d)| (n.to_string(), vec![len, w], d))
        .collect();
    save_arrays(path, &arrays)?;
    Ok(ReplayCursor { pos, len, pushed })
}

/// Load rows saved by [`save_replay`] into `buf` (same dimensions, capacity
/// at least `cursor.len`).
pub(crate) fn load_replay(
    path: &Path,
    cursor: ReplayCursor,
    buf: &mut ReplayBuffer,
) -> Result<(), RlError> {
    // a ring that is not full has been written in order: `pos == len`
    let unfilled_out_of_order = cursor.len < buf.capacity() && cursor.pos != cursor.len;
    if cursor.len > buf.capacity() || cursor.pos >= buf.capacity().max(1) || unfilled_out_of_order {
        return Err(RlError::ckpt(
            path,
            format!(
                "replay cursor (pos {}, len {}) does not fit capacity {}",
                cursor.pos,
                cursor.len,
                buf.capacity()
            ),
        ));
    }
    // The file's bytes are decoded straight into the buffer's own storage,
    // one tensor at a time: at `medium` a replay file holds 200-300 MB, and
    // a decoded copy of every tensor beside the file and the buffer would
    // triple the memory a resume needs. Everything is checked before the
    // buffer is touched.
    let bytes = std::fs::read(path).map_err(|e| RlError::io(path, e))?;
    let st = parse_safetensors(&bytes, path)?;
    let widths: Vec<(&'static str, usize)> =
        buf.arrays().iter().map(|(n, w, _)| (*n, *w)).collect();
    for &(name, w) in &widths {
        f32_tensor(&st, path, name, &[cursor.len, w])?;
    }
    let names: Vec<&str> = widths.iter().map(|(n, _)| *n).collect();
    if let Some(name) = unexpected(st.names(), &names) {
        return Err(RlError::ckpt(path, format!("unexpected tensor `{name}`")));
    }
    buf.restore(cursor.pos, cursor.len, cursor.pushed, |name, out| {
        if let Ok(view) = st.tensor(name) {
            out.extend(f32_values(view.data()));
        }
    });
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optim::adam_step;
    use crate::Transition;
    use eatc_tensor::{AdamConfig, SaveLayout};

    #[test]
    fn replay_round_trips_and_bad_files_are_named_errors() {
        let dir = std::env::temp_dir().join(format!("eatc-rl-ckpt-{}", std::process::id()));
        create_dir(&dir).unwrap();
        let mut buf = ReplayBuffer::new(5, 2, 1, 1).unwrap();
        for k in 0..7 {
            let x = k as f32;
            buf.push(&Transition {
                obs: &[x, -x],
                action: &[0.5 * x],
                reward: x,
                next_obs: &[x + 1.0, 0.0],
                terminated: k == 3,
                truncated: k == 4,
                goal: &[2.0 * x],
            });
        }
        let path = dir.join("replay.safetensors");
        let cur = save_replay(&path, &buf).unwrap();
        let mut back = ReplayBuffer::new(5, 2, 1, 1).unwrap();
        load_replay(&path, cur, &mut back).unwrap();
        assert_eq!(back, buf);
        // Mismatched dimensions name the tensor.
        let mut other = ReplayBuffer::new(5, 3, 1, 1).unwrap();
        let e = load_replay(&path, cur, &mut other).unwrap_err().to_string();
        assert!(e.contains("obs") && e.contains("replay.safetensors"), "{e}");
        // A missing or an extra tensor is named, and the buffer is left as
        // it was (everything is checked before it is touched).
        let mut arrays: Vec<(String, Vec<usize>, &[f32])> = buf
            .arrays()
            .into_iter()
            .map(|(n, w, d)| (n.to_string(), vec![5, w], d))
            .collect();
        arrays.push(("extra".into(), vec![1], &[1.0]));
        save_arrays(&path, &arrays).unwrap();
        let e = load_replay(&path, cur, &mut back).unwrap_err().to_string();
        assert!(e.contains("unexpected tensor `extra`"), "{e}");
        arrays.retain(|(n, _, _)| n != "extra" && n != "goals");
        save_arrays(&path, &arrays).unwrap();
        let e = load_replay(&path, cur, &mut back).unwrap_err().to_string();
        assert!(e.contains("missing tensor `goals`"), "{e}");
        assert_eq!(back, buf);
        save_replay(&path, &buf).unwrap();
        // A truncated file is an error, not a panic.
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
        let e = load_replay(&path, cur, &mut back).unwrap_err().to_string();
        assert!(e.contains("replay.safetensors"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn moments_round_trip_through_the_checkpoint_arrays() {
        let dir = std::env::temp_dir().join(format!("eatc-rl-optim-{}", std::process::id()));
        create_dir(&dir).unwrap();
        let mut store = ParamStore::new();
        let w = store.add("w", 2, 2, SaveLayout::AsIs, &[0.1, -0.2, 0.3, 0.4]);
        store.add("unused", 1, 1, SaveLayout::Vector, &[1.0]);
        let mut opt = Adam::new(&store, AdamConfig::with_lr(1e-2));
        for k in 0..3 {
            store.zero_grad();
            store.grad_mut(w).fill(0.5 - k as f32);
            adam_step(&mut opt, &mut store);
        }
        let mut arrays = Vec::new();
        export_adam(&opt, &store, "opt", &mut arrays);
        let path = dir.join("optim.safetensors");
        save_arrays(&path, &arrays).unwrap();
        let mut back = Adam::new(&store, AdamConfig::with_lr(1e-2));
        let mut loaded = Arrays::load(&path).unwrap();
        import_adam(&mut back, &store, "opt", &mut loaded, opt.steps(), &path).unwrap();
        loaded.finish().unwrap();
        assert_eq!(back.steps(), &[3, 0]);
        assert_eq!(back.moments(0), opt.moments(0));
        // A wrong number of step counts names the optimiser.
        let mut loaded = Arrays::load(&path).unwrap();
        let e = import_adam(&mut back, &store, "opt", &mut loaded, &[1], &path)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`opt` has 1 step counts"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
