//! The vector environment: N simulators stepped inside Rust in one call.
//!
//! Buffers (observations, rewards, terminated, truncated, success, phase)
//! are numpy arrays allocated once at construction; `step` writes into them
//! and returns them, so a step allocates nothing. With `num_threads > 1` the
//! environments are stepped on a rayon pool with the GIL released.
//!
//! Autoreset follows Gymnasium's default `AutoresetMode.NEXT_STEP`: the step
//! that ends an episode returns its final observation with `terminated` or
//! `truncated` set; the next `step` call resets that environment instead of
//! stepping it (ignoring its action) and returns the first observation of the
//! new episode with reward 0 and both flags false.

use crate::py::{space_to_py, spec_dict, value_err};
use crate::sim::{build_n, parse_split, Select, Slot};
use eatc_core::{StepOutcome, TaskRef};
use numpy::{
    PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;

/// What one environment's step wrote besides its observation.
#[derive(Clone, Copy, Default)]
struct Row {
    reward: f32,
    terminated: bool,
    truncated: bool,
    success: bool,
    phase: i64,
}

/// N simulators with Gymnasium next-step autoreset.
#[pyclass(name = "VecEnv", module = "eatc._eatc")]
pub struct PyVecEnv {
    slots: Vec<Slot>,
    obs_dim: usize,
    discrete: Option<usize>,
    action_dim: usize,
    pool: Option<rayon::ThreadPool>,
    rows: Vec<Row>,
    obs: Py<PyArray2<f32>>,
    rewards: Py<PyArray1<f32>>,
    terminated: Py<PyArray1<bool>>,
    truncated: Py<PyArray1<bool>>,
    success: Py<PyArray1<bool>>,
    phase: Py<PyArray1<i64>>,
    reset_done: bool,
}

/// Step (or autoreset) one slot.
fn advance(slot: &mut Slot, action: &[f32], obs: &mut [f32], row: &mut Row) {
    if slot.done {
        slot.reset(None, obs);
        *row = Row::default();
    } else {
        let StepOutcome {
            reward,
            terminated,
            truncated,
            success,
        } = slot.step(action, obs);
        *row = Row {
            reward,
            terminated,
            truncated,
            success,
            phase: 0,
        };
    }
    row.phase = slot.env.phase() as i64;
}

impl PyVecEnv {
    fn run<F>(&mut self, py: Python<'_>, f: F) -> PyResult<()>
    where
        F: Fn(usize, &mut Slot, &mut [f32], &mut Row) + Send + Sync,
    {
        let obs = self.obs.bind(py).clone();
        let mut obs = obs.readwrite();
        let obs = obs
            .as_slice_mut()
            .map_err(|e| PyRuntimeError::new_err(format!("observation buffer: {e}")))?;
        let d = self.obs_dim;
        let slots = &mut self.slots;
        let rows = &mut self.rows;
        let pool = &self.pool;
        py.detach(|| match pool {
            Some(pool) => pool.install(|| {
                let min_len = (slots.len() / (4 * pool.current_num_threads())).max(1);
                slots
                    .par_iter_mut()
                    .zip(obs.par_chunks_mut(d))
                    .zip(rows.par_iter_mut())
                    .enumerate()
                    .with_min_len(min_len)
                    .for_each(|(i, ((s, o), r))| f(i, s, o, r));
            }),
            None => {
                for (i, ((s, o), r)) in slots
                    .iter_mut()
                    .zip(obs.chunks_mut(d))
                    .zip(rows.iter_mut())
                    .enumerate()
                {
                    f(i, s, o, r);
                }
            }
        });
        Ok(())
    }

    /// Copy the per-env rows into the numpy outcome buffers.
    fn publish(&self, py: Python<'_>) -> PyResult<()> {
        let err = |e: numpy::NotContiguousError| PyRuntimeError::new_err(format!("buffer: {e}"));
        let mut r = self.rewards.bind(py).readwrite();
        let mut te = self.terminated.bind(py).readwrite();
        let mut tr = self.truncated.bind(py).readwrite();
        let mut su = self.success.bind(py).readwrite();
        let mut ph = self.phase.bind(py).readwrite();
        let (r, te, tr, su, ph) = (
            r.as_slice_mut().map_err(err)?,
            te.as_slice_mut().map_err(err)?,
            tr.as_slice_mut().map_err(err)?,
            su.as_slice_mut().map_err(err)?,
            ph.as_slice_mut().map_err(err)?,
        );
        for (i, row) in self.rows.iter().enumerate() {
            r[i] = row.reward;
            te[i] = row.terminated;
            tr[i] = row.truncated;
            su[i] = row.success;
            ph[i] = row.phase;
        }
        Ok(())
    }

    fn outcome<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.publish(py)?;
        Ok((
            self.obs.bind(py),
            self.rewards.bind(py),
            self.terminated.bind(py),
            self.truncated.bind(py),
            self.success.bind(py),
            self.phase.bind(py),
        )
            .into_pyobject(py)?
            .into_any())
    }

    fn need_reset(&self) -> PyResult<()> {
        if self.reset_done {
            Ok(())
        } else {
            Err(PyRuntimeError::new_err("call reset() before step()"))
        }
    }
}

#[pymethods]
impl PyVecEnv {
    /// `num_envs` copies of environment `name` built from `config_json`,
    /// stepped on `num_threads` threads (1: the calling thread).
    #[new]
    #[pyo3(signature = (name, num_envs, config_json = "{}", num_threads = 1))]
    fn new(
        py: Python<'_>,
        name: &str,
        num_envs: usize,
        config_json: &str,
        num_threads: usize,
    ) -> PyResult<Self> {
        if num_threads == 0 {
            return Err(value_err("num_threads must be at least 1".into()));
        }
        let envs = py
            .detach(|| build_n(name, config_json, num_envs))
            .map_err(value_err)?;
        let slots: Vec<Slot> = envs.into_iter().map(Slot::new).collect();
        let spec = slots[0].env.spec();
        let obs_dim = spec.observation.flat_dim();
        let action_dim = spec.action.flat_dim();
        let discrete = spec.action.discrete_n();
        let pool = if num_threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(num_threads)
                    .build()
                    .map_err(|e| PyRuntimeError::new_err(format!("thread pool: {e}")))?,
            )
        } else {
            None
        };
        let n = num_envs;
        Ok(PyVecEnv {
            slots,
            obs_dim,
            discrete,
            action_dim,
            pool,
            rows: vec![Row::default(); n],
            obs: PyArray2::zeros(py, [n, obs_dim], false).unbind(),
            rewards: PyArray1::zeros(py, n, false).unbind(),
            terminated: PyArray1::from_vec(py, vec![false; n]).unbind(),
            truncated: PyArray1::from_vec(py, vec![false; n]).unbind(),
            success: PyArray1::from_vec(py, vec![false; n]).unbind(),
            phase: PyArray1::zeros(py, n, false).unbind(),
            reset_done: false,
        })
    }

    /// Number of environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.slots.len()
    }

    /// The static description of one environment.
    fn spec<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        spec_dict(py, &self.slots[0])
    }

    /// The action space of one environment.
    fn action_space<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        space_to_py(py, &self.slots[0].env.spec().action)
    }

    /// Which tasks the resets of every environment load (see `Env.select`).
    #[pyo3(signature = (split, env = None, task = None))]
    fn select(&mut self, split: &str, env: Option<usize>, task: Option<usize>) -> PyResult<()> {
        let split = parse_split(split).map_err(value_err)?;
        let sel = match (env, task) {
            (None, None) => Select::Split(split),
            (e, t) => {
                let t = TaskRef {
                    split,
                    env: e.unwrap_or(0),
                    task: t.unwrap_or(0),
                };
                self.slots[0].check_task(t).map_err(value_err)?;
                Select::Task(t)
            }
        };
        for s in &mut self.slots {
            s.select = sel;
        }
        Ok(())
    }

    /// Reset every environment; with `seed`, environment i is reseeded with
    /// `seed + i` (Gymnasium's convention). Returns the tuple of buffers
    /// `(obs, rewards, terminated, truncated, success, phase)`.
    #[pyo3(signature = (seed = None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> PyResult<Bound<'py, PyAny>> {
        self.run(py, |i, slot, obs, row| {
            slot.reset(seed.map(|s| s.wrapping_add(i as u64)), obs);
            *row = Row {
                phase: slot.env.phase() as i64,
                ..Row::default()
            };
        })?;
        self.reset_done = true;
        self.outcome(py)
    }

    /// Step with integer actions of shape `(num_envs,)` (discrete spaces).
    fn step_discrete<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray1<'_, i64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.need_reset()?;
        let Some(n) = self.discrete else {
            return Err(PyValueError::new_err(
                "this environment has a box action space: use step_box",
            ));
        };
        let a = actions
            .as_slice()
            .map_err(|e| value_err(format!("actions: {e}")))?;
        if a.len() != self.slots.len() {
            return Err(value_err(format!(
                "actions has shape ({},), expected ({},)",
                a.len(),
                self.slots.len()
            )));
        }
        if let Some((i, bad)) = a.iter().enumerate().find(|&(_, &v)| v < 0 || v >= n as i64) {
            return Err(value_err(format!(
                "actions[{i}] = {bad} is not in Discrete({n})"
            )));
        }
        self.run(py, |i, slot, obs, row| {
            advance(slot, &[a[i] as f32], obs, row)
        })?;
        self.outcome(py)
    }

    /// Step with float actions of shape `(num_envs, action_dim)` (box spaces;
    /// values are clipped into the bounds).
    fn step_box<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'_, f32>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.need_reset()?;
        if self.discrete.is_some() {
            return Err(PyValueError::new_err(
                "this environment has a discrete action space: use step_discrete",
            ));
        }
        let shape = actions.shape().to_vec();
        if shape != [self.slots.len(), self.action_dim] {
            return Err(value_err(format!(
                "actions has shape {shape:?}, expected [{}, {}]",
                self.slots.len(),
                self.action_dim
            )));
        }
        let a = actions
            .as_slice()
            .map_err(|e| value_err(format!("actions: {e}")))?;
        if let Some(i) = a.iter().position(|v| !v.is_finite()) {
            return Err(value_err(format!(
                "actions[{}, {}] = {} is not finite",
                i / self.action_dim,
                i % self.action_dim,
                a[i]
            )));
        }
        let d = self.action_dim;
        self.run(py, |i, slot, obs, row| {
            advance(slot, &a[i * d..(i + 1) * d], obs, row)
        })?;
        self.outcome(py)
    }

    /// An RGB frame of environment `i` (see `Env.render`).
    #[pyo3(signature = (i, width = 400))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        i: usize,
        width: u32,
    ) -> PyResult<Bound<'py, numpy::PyArray3<u8>>> {
        self.need_reset()?;
        let Some(slot) = self.slots.get(i) else {
            return Err(value_err(format!(
                "environment index {i} out of range 0..{}",
                self.slots.len()
            )));
        };
        if !(16..=4096).contains(&width) {
            return Err(value_err(format!(
                "render width {width} out of range 16..=4096"
            )));
        }
        let scene = slot.env.render(&eatc_core::Overlay::default());
        let (px, w, h) = crate::raster::rasterise(&scene, width);
        PyArray1::from_vec(py, px)
            .reshape([h as usize, w as usize, 3])
            .map_err(|e| PyRuntimeError::new_err(format!("render: {e}")))
    }
}
