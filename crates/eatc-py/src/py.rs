//! The pyo3 classes `eatc._eatc.Env` and the extension module.

use crate::raster;
use crate::sim::{build, parse_split, split_name, Select, Slot, NAMES};
use crate::vec_env::PyVecEnv;
use eatc_core::{Perturbation, Space, Split, TaskRef};
use numpy::{PyArray1, PyArray3, PyArrayMethods, PyReadonlyArray1};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

pub(crate) fn value_err(msg: String) -> PyErr {
    PyValueError::new_err(msg)
}

/// A space as Python sees it: `("box", low, high)` or `("discrete", n)`.
pub(crate) fn space_to_py<'py>(py: Python<'py>, s: &Space) -> PyResult<Bound<'py, PyAny>> {
    match s {
        Space::Box { low, high } => Ok((
            "box",
            PyArray1::from_slice(py, low),
            PyArray1::from_slice(py, high),
        )
            .into_pyobject(py)?
            .into_any()),
        Space::Discrete(n) => Ok(("discrete", *n).into_pyobject(py)?.into_any()),
    }
}

/// The static description of `slot`'s environment as a dict.
pub(crate) fn spec_dict<'py>(py: Python<'py>, slot: &Slot) -> PyResult<Bound<'py, PyDict>> {
    let spec = slot.env.spec();
    let d = PyDict::new(py);
    d.set_item("name", &spec.name)?;
    d.set_item("observation", space_to_py(py, &spec.observation)?)?;
    d.set_item("action", space_to_py(py, &spec.action)?)?;
    d.set_item("goal", space_to_py(py, &spec.goal)?)?;
    d.set_item("goal_tolerance", spec.goal_tolerance)?;
    d.set_item("context_dim", spec.context_dim)?;
    d.set_item("horizon", spec.horizon)?;
    d.set_item("subtask_budget", spec.subtask_budget)?;
    let s = spec.suite;
    let suite = PyDict::new(py);
    suite.set_item("train_envs", s.train_envs)?;
    suite.set_item("tasks_per_train_env", s.tasks_per_train_env)?;
    suite.set_item("test_envs", s.test_envs)?;
    suite.set_item("tasks_per_test_env", s.tasks_per_test_env)?;
    suite.set_item("heldout_tasks_per_train_env", s.heldout_tasks_per_train_env)?;
    d.set_item("suite", suite)?;
    Ok(d)
}

/// Task selection from Python arguments: a split alone (a task of it drawn
/// at each reset) or a split with `env` and `task` indices (that task).
fn parse_select(
    slot: &Slot,
    split: &str,
    env: Option<usize>,
    task: Option<usize>,
) -> PyResult<Select> {
    let split: Split = parse_split(split).map_err(value_err)?;
    match (env, task) {
        (None, None) => Ok(Select::Split(split)),
        (env, task) => {
            let t = TaskRef {
                split,
                env: env.unwrap_or(0),
                task: task.unwrap_or(0),
            };
            slot.check_task(t).map_err(value_err)?;
            Ok(Select::Task(t))
        }
    }
}

/// Read a flat f32 vector argument of a known length.
fn read_vec(name: &str, x: &PyReadonlyArray1<'_, f32>, len: usize) -> PyResult<Vec<f32>> {
    let v = x
        .as_slice()
        .map_err(|e| value_err(format!("{name}: {e}")))?;
    if v.len() != len {
        return Err(value_err(format!(
            "{name} has {} values, expected {len}",
            v.len()
        )));
    }
    if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
        return Err(value_err(format!("{name} holds a non-finite value {bad}")));
    }
    Ok(v.to_vec())
}

/// One simulator: reset, step, goals, rendering and the perturbation
/// interface (environment-generator actions, environment and task
/// parameters with their feasibility check).
#[pyclass(name = "Env", module = "eatc._eatc")]
pub struct PyEnv {
    slot: Slot,
    obs: Vec<f32>,
    reset_done: bool,
}

impl PyEnv {
    fn need_reset(&self) -> PyResult<()> {
        if self.reset_done {
            Ok(())
        } else {
            Err(PyRuntimeError::new_err("call reset() before this method"))
        }
    }
}

#[pymethods]
impl PyEnv {
    /// Build environment `name` (one of `eatc._eatc.NAMES`) from a JSON
    /// object of its config fields.
    #[new]
    #[pyo3(signature = (name, config_json = "{}"))]
    fn new(py: Python<'_>, name: &str, config_json: &str) -> PyResult<Self> {
        let env = py.detach(|| build(name, config_json)).map_err(value_err)?;
        let slot = Slot::new(env);
        let obs = vec![0.0; slot.obs_dim()];
        Ok(PyEnv {
            slot,
            obs,
            reset_done: false,
        })
    }

    /// The environment's static description (spaces, horizon, suite sizes).
    fn spec<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        spec_dict(py, &self.slot)
    }

    /// Which tasks later resets load: `split` alone draws a task of that
    /// split with the environment's RNG; with `env`/`task` that one task.
    #[pyo3(signature = (split, env = None, task = None))]
    fn select(&mut self, split: &str, env: Option<usize>, task: Option<usize>) -> PyResult<()> {
        self.slot.select = parse_select(&self.slot, split, env, task)?;
        Ok(())
    }

    /// Reset (reseeding the RNG when `seed` is given); returns the observation.
    #[pyo3(signature = (seed = None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> Bound<'py, PyArray1<f32>> {
        self.slot.reset(seed, &mut self.obs);
        self.reset_done = true;
        PyArray1::from_slice(py, &self.obs)
    }

    /// Step; returns `(obs, reward, terminated, truncated, success)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyReadonlyArray1<'_, f32>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, f32, bool, bool, bool)> {
        self.need_reset()?;
        let a = action
            .as_slice()
            .map_err(|e| value_err(format!("action: {e}")))?;
        Slot::check_action(&self.slot.env.spec().action, a).map_err(value_err)?;
        let out = self.slot.step(a, &mut self.obs);
        Ok((
            PyArray1::from_slice(py, &self.obs),
            out.reward,
            out.terminated,
            out.truncated,
            out.success,
        ))
    }

    /// The current observation (e.g. after a perturbation).
    fn observe<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        self.need_reset()?;
        self.slot.env.observe(&mut self.obs);
        Ok(PyArray1::from_slice(py, &self.obs))
    }

    /// Goal-conditioned state: `achieved_goal`, `desired_goal` (the current
    /// phase's target), `phase`, `phases` (key-step progress), `task`
    /// (`(split, env, task)`), `collided`.
    fn goal_info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.need_reset()?;
        let env = &self.slot.env;
        let gd = env.spec().goal.flat_dim();
        let mut achieved = vec![0.0; gd];
        env.achieved_goal(&mut achieved);
        let (phase, phases) = (env.phase(), env.phases());
        let mut start = vec![0.0; gd];
        let mut target = vec![0.0; gd];
        env.phase_endpoints(phase.min(phases.saturating_sub(1)), &mut start, &mut target);
        if phase < phases {
            env.track_target(&mut target);
        }
        let d = PyDict::new(py);
        d.set_item("achieved_goal", PyArray1::from_slice(py, &achieved))?;
        d.set_item("desired_goal", PyArray1::from_slice(py, &target))?;
        d.set_item("phase", phase)?;
        d.set_item("phases", phases)?;
        let t = self.slot.task;
        d.set_item("task", (split_name(t.split), t.env, t.task))?;
        d.set_item("collided", env.collided())?;
        Ok(d)
    }

    /// Start and target of phase `p` of the current task.
    #[allow(clippy::type_complexity)]
    fn phase_endpoints<'py>(
        &self,
        py: Python<'py>,
        p: usize,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>)> {
        self.need_reset()?;
        let env = &self.slot.env;
        if p >= env.phases() {
            return Err(value_err(format!(
                "phase {p} out of range: the task has phases 0..{}",
                env.phases()
            )));
        }
        let gd = env.spec().goal.flat_dim();
        let (mut s, mut t) = (vec![0.0; gd], vec![0.0; gd]);
        env.phase_endpoints(p, &mut s, &mut t);
        Ok((PyArray1::from_slice(py, &s), PyArray1::from_slice(py, &t)))
    }

    /// The planner's environment context (e.g. obstacle parameters).
    fn context<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        self.need_reset()?;
        let mut c = vec![0.0; self.slot.env.spec().context_dim];
        self.slot.env.context(&mut c);
        Ok(PyArray1::from_slice(py, &c))
    }

    /// An RGB frame `(height, width, 3)` of the current state, `width` pixels wide.
    #[pyo3(signature = (width = 400))]
    fn render<'py>(&self, py: Python<'py>, width: u32) -> PyResult<Bound<'py, PyArray3<u8>>> {
        self.need_reset()?;
        if !(16..=4096).contains(&width) {
            return Err(value_err(format!(
                "render width {width} out of range 16..=4096"
            )));
        }
        let scene = self.slot.env.render(&eatc_core::Overlay::default());
        let (px, w, h) = raster::rasterise(&scene, width);
        PyArray1::from_vec(py, px)
            .reshape([h as usize, w as usize, 3])
            .map_err(|e| PyRuntimeError::new_err(format!("render: {e}")))
    }

    // ---- the perturbation interface --------------------------------------

    /// The environment generator's action space.
    fn perturbation_space<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        space_to_py(py, self.slot.env.perturbation_space())
    }

    /// The generator's observation of the environment near the agent.
    fn perturbation_obs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        self.need_reset()?;
        let mut o = vec![0.0; self.slot.env.perturbation_obs_dim()];
        self.slot.env.perturbation_obs(&mut o);
        Ok(PyArray1::from_slice(py, &o))
    }

    /// Apply a generator action (clipped per the paper's Eq. 5) and check
    /// feasibility; returns `True` when applied, `False` when it made the
    /// environment infeasible and was reverted.
    fn perturb(&mut self, b: PyReadonlyArray1<'_, f32>) -> PyResult<bool> {
        self.need_reset()?;
        let space = self.slot.env.perturbation_space().clone();
        let v = read_vec("generator action", &b, space.flat_dim())?;
        Slot::check_action(&space, &v).map_err(value_err)?;
        Ok(self.slot.env.perturb(&v) == Perturbation::Accepted)
    }

    /// Bounds of the environment parameters θ.
    fn param_space<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        space_to_py(py, self.slot.env.param_space())
    }

    /// The current environment parameters θ.
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        self.need_reset()?;
        let mut o = vec![0.0; self.slot.env.param_space().flat_dim()];
        self.slot.env.params(&mut o);
        Ok(PyArray1::from_slice(py, &o))
    }

    /// Set θ (clipped into bounds); returns `False` and leaves the
    /// environment unchanged when θ is infeasible (the feasibility check).
    fn set_params(&mut self, theta: PyReadonlyArray1<'_, f32>) -> PyResult<bool> {
        self.need_reset()?;
        let n = self.slot.env.param_space().flat_dim();
        let v = read_vec("theta", &theta, n)?;
        Ok(self.slot.env.set_params(&v) == Perturbation::Accepted)
    }

    /// Bounds of the task parameters (start, object and goal positions), or
    /// `None` when the environment does not expose them.
    fn task_param_space<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.slot
            .env
            .task_param_space()
            .map(|s| space_to_py(py, s))
            .transpose()
    }

    /// The current task parameters.
    fn task_params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        self.need_reset()?;
        let n = self.slot.env.task_param_space().map_or(0, Space::flat_dim);
        let mut o = vec![0.0; n];
        self.slot.env.task_params(&mut o);
        Ok(PyArray1::from_slice(py, &o))
    }

    /// Set the task parameters (clipped into bounds) after a reset; returns
    /// `False` and leaves the task unchanged when infeasible.
    fn set_task_params(&mut self, p: PyReadonlyArray1<'_, f32>) -> PyResult<bool> {
        self.need_reset()?;
        let Some(n) = self.slot.env.task_param_space().map(Space::flat_dim) else {
            return Err(value_err(format!(
                "environment `{}` exposes no task parameters",
                self.slot.env.spec().name
            )));
        };
        let v = read_vec("task parameters", &p, n)?;
        Ok(self.slot.env.set_task_params(&v) == Perturbation::Accepted)
    }
}

/// The extension module.
#[pymodule]
fn _eatc(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyEnv>()?;
    m.add_class::<PyVecEnv>()?;
    m.add("NAMES", NAMES.to_vec())?;
    Ok(())
}
