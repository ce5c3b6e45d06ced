//! ALP-GMM (Portelas et al. 2019, "Teacher algorithms for curriculum learning
//! of Deep RL in continuously parameterized environments", Algorithm 1) as a
//! [`Teacher`]: before every training episode it samples the environment
//! parameters θ (and, for `alp-gmm-all`, the task's start, object and goal,
//! paper Table 11) from a Gaussian mixture fitted over
//! (parameters ⊕ absolute learning progress), so that training concentrates
//! where the return is changing.
//!
//! One episode:
//! 1. [`Teacher::prepare`] samples a vector u ∈ [0, 1]^D (θ normalised by
//!    `env.param_space()`, then the task parameters normalised by
//!    `env.task_param_space()`): uniformly with probability `p_rnd` or before
//!    the first fit, otherwise from a mixture component chosen in proportion
//!    to its mean ALP (the ALP coordinate dropped, the rest clipped into
//!    [0, 1]); it is denormalised and applied with `set_params` (and
//!    `set_task_params`). An infeasible proposal is rejected by the
//!    environment and reported as [`Perturbation::RevertedInfeasible`]; the
//!    parameters the episode actually runs on are read back from the
//!    environment and are what is recorded.
//! 2. [`Teacher::episode_end`] computes ALP = |r − r_old|, r_old the return of
//!    the nearest earlier recorded parameter vector (Euclidean in the
//!    normalised space; see [`alp`]), stores (u, r, ALP), and every `fit_rate`
//!    episodes refits the mixture on the last `fit_window` records with the
//!    number of components in `k_min..=k_max` chosen by the AIC
//!    ([`Gmm::fit_best`]).
//!
//! The teacher owns its RNG (seeded from the one given to [`AlpGmm::new`]),
//! since refits happen in `episode_end`, which gets none; it is saved with the
//! rest of the state, so a resumed run samples exactly as an uninterrupted one.
//! Decisions the papers leave open are in `docs/baselines/alp-gmm.md`.

use crate::gmm::{choose_proportional, Gmm, GmmConfig, GmmParts};
use eatc_core::trainer::{load_json, save_json, EpisodeOutcome, Teacher};
use eatc_core::{
    rng_from_seed, EnvParams, Persist, PersistError, Perturbable, Perturbation, Rng, Space,
};
use rand::Rng as _;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::path::Path;

/// The checkpoint file under the teacher's directory.
const FILE: &str = "alp_gmm.json";
/// Version of the checkpoint layout.
const VERSION: u32 = 1;

/// Settings of ALP-GMM (defaults: paper App. A.5 and the reference code).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AlpGmmConfig {
    /// Probability of sampling uniformly instead of from the mixture
    /// (default 0.25, paper A.5; the reference code's `random_task_ratio` is 0.2).
    pub p_rnd: f32,
    /// Refit the mixture every N episodes; uniform sampling until the first
    /// fit (default N = 250, paper A.5 and the reference code).
    pub fit_rate: usize,
    /// The fit uses the last this-many episodes (default 250: the reference
    /// code fits on the last `fit_rate` tasks).
    pub fit_window: usize,
    /// Fewest mixture components tried (default 4, paper A.5).
    pub k_min: usize,
    /// Most mixture components tried (default 12, paper A.5).
    pub k_max: usize,
    /// Episodes kept for the nearest-neighbour ALP (default 20 000; the
    /// reference code keeps all, this bounds memory and checkpoint size).
    pub history: usize,
    /// The EM fit (defaults: scikit-learn's, as the reference code; AIC).
    pub gmm: GmmConfig,
}

impl Default for AlpGmmConfig {
    fn default() -> Self {
        AlpGmmConfig {
            p_rnd: 0.25,
            fit_rate: 250,
            fit_window: 250,
            k_min: 4,
            k_max: 12,
            history: 20_000,
            gmm: GmmConfig::default(),
        }
    }
}

impl AlpGmmConfig {
    /// Check every field; the message names it, e.g.
    /// `alp_gmm.p_rnd = 1.5 (in [0, 1])`.
    pub fn validate(&self) -> Result<(), String> {
        let bad = |field: &str, value: String, rule: &str| {
            Err(format!("alp_gmm.{field} = {value} ({rule})"))
        };
        if !(0.0..=1.0).contains(&self.p_rnd) {
            return bad("p_rnd", self.p_rnd.to_string(), "in [0, 1]");
        }
        if self.fit_rate == 0 {
            return bad("fit_rate", self.fit_rate.to_string(), ">= 1");
        }
        if self.k_min == 0 {
            return bad("k_min", self.k_min.to_string(), ">= 1");
        }
        if self.k_max < self.k_min {
            return bad(
                "k_max",
                self.k_max.to_string(),
                &format!(">= k_min = {}", self.k_min),
            );
        }
        if self.fit_window < self.k_max {
            return bad(
                "fit_window",
                self.fit_window.to_string(),
                &format!(">= k_max = {}", self.k_max),
            );
        }
        if self.history < self.fit_window {
            return bad(
                "history",
                self.history.to_string(),
                &format!(">= fit_window = {}", self.fit_window),
            );
        }
        self.gmm.validate().map_err(|e| format!("alp_gmm.{e}"))
    }
}

/// One recorded episode.
#[derive(Debug, Clone, PartialEq)]
struct Record {
    /// The normalised parameter vector the episode ran on.
    params: Vec<f32>,
    /// Its return.
    ret: f32,
    /// Its absolute learning progress.
    alp: f32,
}

/// Absolute learning progress of an episode with parameters `params` and
/// return `ret`: `|ret − r_old|`, `r_old` the return of the nearest earlier
/// parameter vector in `history` (squared Euclidean distance; among equally
/// near ones the most recent, i.e. the last in iteration order). 0 when the
/// history is empty.
pub fn alp<'a>(
    history: impl IntoIterator<Item = (&'a [f32], f32)>,
    params: &[f32],
    ret: f32,
) -> f32 {
    let mut best: Option<(f32, f32)> = None;
    for (p, r) in history {
        assert_eq!(p.len(), params.len(), "alp: parameter length mismatch");
        let d: f32 = p.iter().zip(params).map(|(a, b)| (a - b) * (a - b)).sum();
        if best.is_none_or(|(bd, _)| d <= bd) {
            best = Some((d, r));
        }
    }
    best.map_or(0.0, |(_, r)| (ret - r).abs())
}

/// Lower bounds and widths of a box space with finite bounds.
fn box_bounds(space: &Space, what: &str, env: &str) -> Result<(Vec<f32>, Vec<f32>), String> {
    let Some((low, high)) = space.bounds() else {
        return Err(format!(
            "alp_gmm: the {what} of environment '{env}' is discrete; ALP-GMM needs a box"
        ));
    };
    for (i, (l, h)) in low.iter().zip(high).enumerate() {
        if !(l.is_finite() && h.is_finite() && l <= h) {
            return Err(format!(
                "alp_gmm: the {what} of environment '{env}' has bounds [{l}, {h}] in \
                 dimension {i}; ALP-GMM needs finite bounds"
            ));
        }
    }
    Ok((
        low.to_vec(),
        high.iter().zip(low).map(|(h, l)| h - l).collect(),
    ))
}

/// The ALP-GMM teacher (see the module docs).
#[derive(Debug, Clone)]
pub struct AlpGmm {
    cfg: AlpGmmConfig,
    control_all: bool,
    theta_low: Vec<f32>,
    theta_width: Vec<f32>,
    task_low: Vec<f32>,
    task_width: Vec<f32>,
    rng: Rng,
    history: VecDeque<Record>,
    gmm: Option<Gmm>,
    /// Mean ALP of each component of `gmm`.
    alp_means: Vec<f64>,
    /// Read-back parameters of the episode under way.
    pending: Option<Vec<f32>>,
    episodes: u64,
    fits: u64,
    proposals: u64,
    rejected: u64,
}

impl AlpGmm {
    /// The method's name: `alp-gmm`, or `alp-gmm-all` when it controls the
    /// task too (also recorded in its checkpoint).
    pub fn method_name(&self) -> &'static str {
        if self.control_all {
            "alp-gmm-all"
        } else {
            "alp-gmm"
        }
    }

    /// A teacher over `env`'s θ (and its task parameters when `control_all`).
    /// Errors: an invalid config (naming the field), a parameter space that
    /// is not a box with finite bounds, or `control_all` on an environment
    /// without task parameters (naming the environment).
    pub fn new<E: EnvParams + ?Sized>(
        cfg: AlpGmmConfig,
        control_all: bool,
        env: &E,
        rng: &mut Rng,
    ) -> Result<AlpGmm, String> {
        cfg.validate()?;
        let name = &env.spec().name;
        let (theta_low, theta_width) = box_bounds(env.param_space(), "parameter space θ", name)?;
        let (task_low, task_width) = if control_all {
            let space = env.task_param_space().ok_or_else(|| {
                format!(
                    "alp_gmm: alp-gmm-all controls the task too, but environment '{name}' \
                     exposes no task parameters (EnvParams::task_param_space is None)"
                )
            })?;
            box_bounds(space, "task-parameter space", name)?
        } else {
            (Vec::new(), Vec::new())
        };
        Ok(AlpGmm {
            cfg,
            control_all,
            theta_low,
            theta_width,
            task_low,
            task_width,
            rng: rng_from_seed(rng.random()),
            history: VecDeque::new(),
            gmm: None,
            alp_means: Vec::new(),
            pending: None,
            episodes: 0,
            fits: 0,
            proposals: 0,
            rejected: 0,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &AlpGmmConfig {
        &self.cfg
    }

    /// Length D of the normalised parameter vector (θ, then the task
    /// parameters for `control_all`).
    pub fn dim(&self) -> usize {
        self.theta_low.len() + self.task_low.len()
    }

    /// The current mixture over (parameters ⊕ ALP), `None` before the first fit.
    pub fn gmm(&self) -> Option<&Gmm> {
        self.gmm.as_ref()
    }

    /// Episodes recorded so far.
    pub fn episodes(&self) -> u64 {
        self.episodes
    }

    /// Mixture fits so far.
    pub fn fits(&self) -> u64 {
        self.fits
    }

    /// Proposals made by [`Teacher::prepare`] and how many the environment
    /// rejected as infeasible.
    pub fn proposals(&self) -> (u64, u64) {
        (self.proposals, self.rejected)
    }

    /// Sample a normalised parameter vector into `out` (length [`AlpGmm::dim`]),
    /// every value in [0, 1].
    pub fn sample_normalised(&mut self, out: &mut [f32]) {
        assert_eq!(out.len(), self.dim(), "alp_gmm: sample length");
        let use_gmm = match &self.gmm {
            Some(_) => self.rng.random::<f32>() >= self.cfg.p_rnd,
            None => false,
        };
        match (&self.gmm, use_gmm) {
            (Some(g), true) => {
                let c = choose_proportional(&self.alp_means, &mut self.rng);
                let mut x = vec![0.0; g.dim()];
                g.sample_component(c, &mut self.rng, &mut x);
                for (o, v) in out.iter_mut().zip(&x) {
                    *o = (*v as f32).clamp(0.0, 1.0);
                }
            }
            _ => {
                for o in out.iter_mut() {
                    *o = self.rng.random::<f32>();
                }
            }
        }
    }

    /// Record an episode with normalised parameters `params` and return `ret`:
    /// computes its ALP against the history, stores it, refits every
    /// `fit_rate` episodes. Returns the ALP.
    pub fn record(&mut self, params: &[f32], ret: f32) -> f32 {
        assert_eq!(params.len(), self.dim(), "alp_gmm: record length");
        let ret = if ret.is_finite() { ret } else { 0.0 };
        let a = alp(
            self.history.iter().map(|r| (r.params.as_slice(), r.ret)),
            params,
            ret,
        );
        self.history.push_back(Record {
            params: params.to_vec(),
            ret,
            alp: a,
        });
        while self.history.len() > self.cfg.history {
            self.history.pop_front();
        }
        self.episodes += 1;
        if self.episodes % self.cfg.fit_rate as u64 == 0 {
            self.refit();
        }
        a
    }

    /// Fit the mixture on the last `fit_window` records. The ALP column is
    /// divided by its maximum over the window (the choice of a component is
    /// invariant to its scale; this keeps it commensurate with the [0, 1]
    /// parameters). A failed fit keeps the previous mixture.
    fn refit(&mut self) {
        let n = self.history.len().min(self.cfg.fit_window);
        let window = self.history.iter().skip(self.history.len() - n);
        let max_alp = window.clone().map(|r| r.alp).fold(0.0f32, f32::max);
        let scale = if max_alp > 0.0 { 1.0 / max_alp } else { 1.0 };
        let d = self.dim() + 1;
        let mut data = Vec::with_capacity(n * d);
        for r in window {
            data.extend(r.params.iter().map(|&v| v as f64));
            data.push((r.alp * scale) as f64);
        }
        let ks = self.cfg.k_min..=self.cfg.k_max;
        match Gmm::fit_best(&data, d, ks, &self.cfg.gmm, &mut self.rng) {
            Ok(g) => {
                self.alp_means = (0..g.k()).map(|c| g.mean(c)[d - 1]).collect();
                tracing::debug!(
                    k = g.k(),
                    points = n,
                    episodes = self.episodes,
                    "alp_gmm: refitted"
                );
                self.gmm = Some(g);
                self.fits += 1;
            }
            Err(e) => {
                tracing::warn!(error = %e, "alp_gmm: fit failed, keeping the previous mixture")
            }
        }
    }

    /// Denormalise `u` into (θ, task parameters).
    fn denormalise(&self, u: &[f32]) -> (Vec<f32>, Vec<f32>) {
        let m = self.theta_low.len();
        let map = |u: &[f32], low: &[f32], width: &[f32]| -> Vec<f32> {
            u.iter()
                .zip(low.iter().zip(width))
                .map(|(v, (l, w))| l + v * w)
                .collect()
        };
        (
            map(&u[..m], &self.theta_low, &self.theta_width),
            map(&u[m..], &self.task_low, &self.task_width),
        )
    }

    /// The environment's current parameters, normalised.
    fn read_normalised<E: EnvParams + ?Sized>(&self, env: &E) -> Vec<f32> {
        let mut theta = vec![0.0; self.theta_low.len()];
        env.params(&mut theta);
        let mut task = vec![0.0; self.task_low.len()];
        if self.control_all {
            env.task_params(&mut task);
        }
        let norm = |x: &[f32], low: &[f32], width: &[f32]| -> Vec<f32> {
            x.iter()
                .zip(low.iter().zip(width))
                .map(|(v, (l, w))| {
                    if *w > 0.0 {
                        ((v - l) / w).clamp(0.0, 1.0)
                    } else {
                        0.0
                    }
                })
                .collect()
        };
        let mut u = norm(&theta, &self.theta_low, &self.theta_width);
        u.extend(norm(&task, &self.task_low, &self.task_width));
        u
    }

    /// Apply θ (and the task parameters): all or nothing. θ and the task
    /// constrain each other (an obstacle must not cover the start, the start
    /// must not lie in an obstacle), so when θ is rejected on the current task
    /// the task is tried first; a half-applied proposal is undone.
    fn apply<E: EnvParams + ?Sized>(
        &self,
        env: &mut E,
        theta: &[f32],
        task: &[f32],
    ) -> Perturbation {
        use Perturbation::Accepted;
        if !self.control_all {
            return env.set_params(theta);
        }
        let mut theta0 = vec![0.0; theta.len()];
        env.params(&mut theta0);
        let mut task0 = vec![0.0; task.len()];
        env.task_params(&mut task0);
        let undo = |what: &str, r: Perturbation| {
            if r != Accepted {
                tracing::warn!("alp_gmm: could not restore the original {what}");
            }
        };
        // set_params / set_task_params never protect points: anything but
        // Accepted is a rejection
        match env.set_params(theta) {
            Accepted => match env.set_task_params(task) {
                Accepted => Accepted,
                rejected => {
                    let r = env.set_params(&theta0);
                    undo("θ", r);
                    rejected
                }
            },
            rejected => match env.set_task_params(task) {
                Accepted => match env.set_params(theta) {
                    Accepted => Accepted,
                    rejected => {
                        let r = env.set_task_params(&task0);
                        undo("task", r);
                        rejected
                    }
                },
                _ => rejected,
            },
        }
    }
}

impl<E: EnvParams + Perturbable + ?Sized> Teacher<E> for AlpGmm {
    fn name(&self) -> &'static str {
        self.method_name()
    }

    /// Sample and apply a parameter vector (the trainer's `rng` is unused: the
    /// teacher samples from its own, see the module docs).
    fn prepare(&mut self, env: &mut E, _rng: &mut Rng) -> Option<Perturbation> {
        let mut u = vec![0.0; self.dim()];
        self.sample_normalised(&mut u);
        let (theta, task) = self.denormalise(&u);
        let outcome = self.apply(env, &theta, &task);
        self.proposals += 1;
        if outcome == Perturbation::RevertedInfeasible {
            self.rejected += 1;
        }
        self.pending = Some(self.read_normalised(env));
        Some(outcome)
    }

    fn episode_end(&mut self, outcome: &EpisodeOutcome) {
        if let Some(p) = self.pending.take() {
            self.record(&p, outcome.ret);
        }
    }
}

impl Persist for AlpGmm {
    fn save(&self, dir: &Path) -> Result<(), PersistError> {
        let bits32 = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<u32>>();
        let bits64 = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
        let saved = Saved {
            version: VERSION,
            method: self.method_name().to_string(),
            dim: self.dim(),
            rng: self.rng.clone(),
            params: self
                .history
                .iter()
                .flat_map(|r| bits32(&r.params))
                .collect(),
            returns: self.history.iter().map(|r| r.ret.to_bits()).collect(),
            alps: self.history.iter().map(|r| r.alp.to_bits()).collect(),
            gmm: self.gmm.as_ref().map(|g| {
                let p = g.parts();
                SavedGmm {
                    dim: p.dim,
                    weights: bits64(&p.weights),
                    means: bits64(&p.means),
                    covariances: bits64(&p.covariances),
                }
            }),
            pending: self.pending.as_deref().map(bits32),
            episodes: self.episodes,
            fits: self.fits,
            proposals: self.proposals,
            rejected: self.rejected,
        };
        save_json(dir, FILE, &saved)
    }

    fn load(&mut self, dir: &Path) -> Result<(), PersistError> {
        let s: Saved = load_json(dir, FILE)?;
        let path = dir.join(FILE).display().to_string();
        let fail = |message: String| PersistError::Format {
            path: path.clone(),
            message,
        };
        let name = self.method_name();
        if s.version != VERSION || s.method != name || s.dim != self.dim() {
            return Err(fail(format!(
                "checkpoint of {} v{} with {} parameters, this teacher is {name} v{VERSION} \
                 with {}",
                s.method,
                s.version,
                s.dim,
                self.dim()
            )));
        }
        let n = s.returns.len();
        if s.alps.len() != n || s.params.len() != n * s.dim {
            return Err(fail(format!(
                "history of {n} returns, {} ALPs and {} parameter values (dim {})",
                s.alps.len(),
                s.params.len(),
                s.dim
            )));
        }
        let f32s = |v: &[u32]| v.iter().map(|&b| f32::from_bits(b)).collect::<Vec<f32>>();
        let f64s = |v: &[u64]| v.iter().map(|&b| f64::from_bits(b)).collect::<Vec<f64>>();
        let gmm = match &s.gmm {
            None => None,
            Some(g) => {
                if g.dim != s.dim + 1 {
                    return Err(fail(format!(
                        "mixture of dim {}, expected {}",
                        g.dim,
                        s.dim + 1
                    )));
                }
                let parts = GmmParts {
                    dim: g.dim,
                    weights: f64s(&g.weights),
                    means: f64s(&g.means),
                    covariances: f64s(&g.covariances),
                };
                Some(Gmm::from_parts(&parts).map_err(|e| fail(e.to_string()))?)
            }
        };
        if let Some(p) = &s.pending {
            if p.len() != s.dim {
                return Err(fail(format!("pending vector of {} values", p.len())));
            }
        }
        self.history = (0..n)
            .map(|i| Record {
                params: f32s(&s.params[i * s.dim..(i + 1) * s.dim]),
                ret: f32::from_bits(s.returns[i]),
                alp: f32::from_bits(s.alps[i]),
            })
            .collect();
        self.alp_means = gmm
            .as_ref()
            .map(|g| (0..g.k()).map(|c| g.mean(c)[s.dim]).collect())
            .unwrap_or_default();
        self.gmm = gmm;
        self.rng = s.rng;
        self.pending = s.pending.as_deref().map(f32s);
        self.episodes = s.episodes;
        self.fits = s.fits;
        self.proposals = s.proposals;
        self.rejected = s.rejected;
        Ok(())
    }
}

/// The checkpoint: floats as IEEE bit patterns, so that a resumed run
/// continues bit-identically (JSON decimal parsing is not exact for f64).
#[derive(Serialize, Deserialize)]
struct Saved {
    version: u32,
    method: String,
    dim: usize,
    rng: Rng,
    /// History parameters, n × dim.
    params: Vec<u32>,
    returns: Vec<u32>,
    alps: Vec<u32>,
    gmm: Option<SavedGmm>,
    pending: Option<Vec<u32>>,
    episodes: u64,
    fits: u64,
    proposals: u64,
    rejected: u64,
}

#[derive(Serialize, Deserialize)]
struct SavedGmm {
    dim: usize,
    weights: Vec<u64>,
    means: Vec<u64>,
    covariances: Vec<u64>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use eatc_core::testing::PointEnv;
    use eatc_core::{Env, EnvSpec, GoalEnv, Split, StepOutcome, TaskRef};

    fn reset(env: &mut impl Env, rng: &mut Rng) {
        let mut obs = vec![0.0; env.spec().observation.flat_dim()];
        let t = TaskRef {
            split: Split::Train,
            env: 0,
            task: 0,
        };
        env.reset(t, rng, &mut obs);
    }

    fn outcome(ret: f32) -> EpisodeOutcome {
        EpisodeOutcome {
            task: TaskRef {
                split: Split::Train,
                env: 0,
                task: 0,
            },
            ret,
            solved: false,
            steps: 1,
        }
    }

    /// Synthetic learning: returns flip at random in the region u0 < 0.3
    /// (high ALP) and are constant elsewhere (ALP 0).
    fn feed(t: &mut AlpGmm, n: usize, rng: &mut Rng) {
        let mut u = vec![0.0; t.dim()];
        for _ in 0..n {
            for v in u.iter_mut() {
                *v = rng.random();
            }
            let ret = if u[0] < 0.3 {
                if rng.random::<bool>() {
                    10.0
                } else {
                    0.0
                }
            } else {
                3.0
            };
            t.record(&u, ret);
        }
    }

    #[test]
    fn alp_is_the_return_change_to_the_nearest_earlier_vector() {
        let h: Vec<(Vec<f32>, f32)> = vec![
            (vec![0.0, 0.0], 1.0),
            (vec![1.0, 1.0], 5.0),
            (vec![0.1, 0.0], 2.0),
        ];
        let it = || h.iter().map(|(p, r)| (p.as_slice(), *r));
        assert_eq!(alp(it(), &[0.9, 0.8], 0.0), 5.0);
        assert_eq!(alp(it(), &[0.0, 0.01], 4.0), 3.0);
        // equally near (0, 0) and (0.1, 0): the more recent one
        assert_eq!(alp(it(), &[0.05, 0.0], 3.0), 1.0);
        assert_eq!(alp(std::iter::empty(), &[0.5, 0.5], 7.0), 0.0);

        // the teacher stores the same values
        let env = PointEnv::new(0);
        let mut t =
            AlpGmm::new(AlpGmmConfig::default(), false, &env, &mut rng_from_seed(0)).unwrap();
        assert_eq!(t.record(&[0.0, 0.0, 0.0, 0.0], 1.0), 0.0);
        assert_eq!(t.record(&[1.0, 1.0, 1.0, 1.0], 5.0), 4.0);
        assert_eq!(t.record(&[0.1, 0.0, 0.0, 0.0], -2.0), 3.0);
        assert_eq!(t.record(&[0.9, 1.0, 1.0, 1.0], 5.5), 0.5);
        let alps: Vec<f32> = t.history.iter().map(|r| r.alp).collect();
        assert_eq!(alps, [0.0, 4.0, 3.0, 0.5]);
    }

    #[test]
    fn alp_gmm_samples_concentrate_where_alp_is_high() {
        let env = PointEnv::new(0);
        let mut rng = rng_from_seed(1);
        for (p_rnd, min_share) in [(0.25, 0.55), (0.0, 0.75)] {
            let cfg = AlpGmmConfig {
                p_rnd,
                ..AlpGmmConfig::default()
            };
            let mut t = AlpGmm::new(cfg, false, &env, &mut rng).unwrap();
            feed(&mut t, 249, &mut rng);
            assert!(t.gmm().is_none());
            // before the first fit: uniform
            let mut u = vec![0.0; 4];
            let n = 2000;
            let share = |t: &mut AlpGmm, u: &mut Vec<f32>| {
                (0..n)
                    .filter(|_| {
                        t.sample_normalised(u);
                        u[0] < 0.3
                    })
                    .count() as f64
                    / n as f64
            };
            let before = share(&mut t, &mut u);
            assert!((before - 0.3).abs() < 0.05, "uniform share {before}");
            feed(&mut t, 1, &mut rng);
            let g = t.gmm().expect("fitted after fit_rate episodes");
            assert!((4..=12).contains(&g.k()) && g.dim() == 5);
            let after = share(&mut t, &mut u);
            assert!(
                after > min_share,
                "p_rnd {p_rnd}: share in the high-ALP region {after}"
            );
        }
    }

    #[test]
    fn alp_gmm_sampled_theta_stays_in_bounds() {
        let mut env = PointEnv::new(2);
        let mut rng = rng_from_seed(2);
        let mut t = AlpGmm::new(AlpGmmConfig::default(), false, &env, &mut rng).unwrap();
        // a mixture whose components reach outside [0, 1]
        feed(&mut t, 250, &mut rng);
        assert!(t.gmm().is_some());
        let space = env.param_space().clone();
        let mut theta = vec![0.0; 4];
        let mut accepted = 0;
        for i in 0..300 {
            reset(&mut env, &mut rng);
            let mut before = vec![0.0; 4];
            env.params(&mut before);
            let out = Teacher::<PointEnv>::prepare(&mut t, &mut env, &mut rng);
            env.params(&mut theta);
            assert!(space.contains(&theta), "θ {theta:?} out of bounds");
            let pending = t
                .pending
                .clone()
                .expect("prepare leaves the episode's vector");
            assert!(pending.iter().all(|v| (0.0..=1.0).contains(v)));
            match out {
                Some(Perturbation::Accepted) => accepted += 1,
                Some(Perturbation::RevertedInfeasible | Perturbation::RevertedProtected) => {
                    assert_eq!(theta, before, "a rejected θ leaves the environment")
                }
                None => panic!("ALP-GMM always proposes"),
            }
            Teacher::<PointEnv>::episode_end(&mut t, &outcome(i as f32 % 3.0));
        }
        let (proposals, rejected) = t.proposals();
        assert_eq!(proposals, 300);
        assert_eq!(proposals - rejected, accepted);
        assert!(
            accepted > 100 && rejected > 0,
            "{accepted} accepted of {proposals}"
        );
        assert_eq!(t.episodes(), 550);
        assert_eq!(t.fits(), 2);
    }

    #[test]
    fn alp_gmm_save_load_round_trip_gives_identical_samples() {
        let mut env = PointEnv::new(3);
        let mut rng = rng_from_seed(3);
        let mut a = AlpGmm::new(AlpGmmConfig::default(), false, &env, &mut rng).unwrap();
        feed(&mut a, 300, &mut rng);
        reset(&mut env, &mut rng);
        Teacher::<PointEnv>::prepare(&mut a, &mut env, &mut rng);
        let dir = std::env::temp_dir().join(format!("eatc-alp-gmm-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        eatc_core::Persist::save(&a, &dir).unwrap();
        let mut b =
            AlpGmm::new(AlpGmmConfig::default(), false, &env, &mut rng_from_seed(99)).unwrap();
        eatc_core::Persist::load(&mut b, &dir).unwrap();
        assert_eq!(b.gmm(), a.gmm());
        assert_eq!(b.history, a.history);
        // the same samples, the same records, the same next fit (at 500)
        let mut env_b = env.clone();
        let (mut ua, mut ub) = (vec![0.0; 4], vec![0.0; 4]);
        for i in 0..250 {
            Teacher::<PointEnv>::episode_end(&mut a, &outcome(i as f32));
            Teacher::<PointEnv>::episode_end(&mut b, &outcome(i as f32));
            let oa = Teacher::<PointEnv>::prepare(&mut a, &mut env, &mut rng);
            let ob = Teacher::<PointEnv>::prepare(&mut b, &mut env_b, &mut rng);
            assert_eq!(oa, ob);
            a.sample_normalised(&mut ua);
            b.sample_normalised(&mut ub);
            assert_eq!(ua, ub, "sample {i}");
        }
        assert_eq!(a.fits(), 2);
        assert_eq!(b.gmm(), a.gmm());
        // a checkpoint of the other variant or another dimension is refused
        let mut other = AlpGmm::new(AlpGmmConfig::default(), false, &env, &mut rng).unwrap();
        other.theta_low.push(0.0);
        other.theta_width.push(1.0);
        let e = eatc_core::Persist::load(&mut other, &dir).unwrap_err();
        assert!(e.to_string().contains("with 4 parameters"), "{e}");
        std::fs::write(dir.join(FILE), "{\"version\": 1").unwrap();
        assert!(eatc_core::Persist::load(&mut b, &dir).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn alp_gmm_config_validation_names_the_field() {
        assert_eq!(AlpGmmConfig::default().validate(), Ok(()));
        let bad = |f: fn(&mut AlpGmmConfig)| {
            let mut c = AlpGmmConfig::default();
            f(&mut c);
            c.validate().unwrap_err()
        };
        assert_eq!(bad(|c| c.p_rnd = 1.5), "alp_gmm.p_rnd = 1.5 (in [0, 1])");
        assert_eq!(
            bad(|c| c.p_rnd = f32::NAN),
            "alp_gmm.p_rnd = NaN (in [0, 1])"
        );
        assert_eq!(bad(|c| c.fit_rate = 0), "alp_gmm.fit_rate = 0 (>= 1)");
        assert_eq!(bad(|c| c.k_max = 3), "alp_gmm.k_max = 3 (>= k_min = 4)");
        assert_eq!(
            bad(|c| c.fit_window = 10),
            "alp_gmm.fit_window = 10 (>= k_max = 12)"
        );
        assert_eq!(
            bad(|c| c.history = 100),
            "alp_gmm.history = 100 (>= fit_window = 250)"
        );
        assert_eq!(
            bad(|c| c.gmm.tol = -1.0),
            "alp_gmm.gmm.tol = -1 (finite, > 0)"
        );
        let c: AlpGmmConfig =
            serde_json::from_str(r#"{"p_rnd": 0.1, "gmm": {"max_iter": 5}}"#).unwrap();
        assert_eq!(
            (c.p_rnd, c.fit_rate, c.gmm.max_iter, c.gmm.tol),
            (0.1, 250, 5, 1e-3)
        );
        let e = serde_json::from_str::<AlpGmmConfig>(r#"{"p_random": 0.1}"#).unwrap_err();
        assert!(e.to_string().contains("unknown field `p_random`"), "{e}");
        let env = PointEnv::new(0);
        let c = AlpGmmConfig {
            p_rnd: -0.5,
            ..AlpGmmConfig::default()
        };
        assert!(AlpGmm::new(c, false, &env, &mut rng_from_seed(0)).is_err());
    }

    #[test]
    fn alp_gmm_all_needs_task_parameters() {
        let env = PointEnv::new(0);
        let e =
            AlpGmm::new(AlpGmmConfig::default(), true, &env, &mut rng_from_seed(0)).unwrap_err();
        assert!(
            e.contains("'point'") && e.contains("task parameters"),
            "{e}"
        );
        let t = TaskPoint::new();
        let a = AlpGmm::new(AlpGmmConfig::default(), true, &t, &mut rng_from_seed(0)).unwrap();
        assert_eq!(a.dim(), 6);
        assert_eq!(Teacher::<TaskPoint>::name(&a), "alp-gmm-all");
    }

    /// PointEnv plus a 2-D task parameter, a "marker" point that the
    /// obstacle must not cover (and that must not lie in the obstacle), so
    /// that θ and the task constrain each other.
    #[derive(Clone)]
    struct TaskPoint {
        inner: PointEnv,
        marker: [f32; 2],
        space: Space,
    }

    impl TaskPoint {
        fn new() -> Self {
            TaskPoint {
                inner: PointEnv::new(5),
                marker: [0.2, 0.2],
                space: Space::uniform_box(2, 0.0, 1.0),
            }
        }
        fn covers(o: &[f32], m: [f32; 2]) -> bool {
            (m[0] - o[0]).abs() <= o[2] + 0.02 && (m[1] - o[1]).abs() <= o[3] + 0.02
        }
    }

    impl Env for TaskPoint {
        fn spec(&self) -> &EnvSpec {
            self.inner.spec()
        }
        /// The marker restarts at (0.2, 0.2), which no layout obstacle covers.
        fn reset(&mut self, task: TaskRef, rng: &mut Rng, obs: &mut [f32]) {
            self.inner.reset(task, rng, obs);
            self.marker = [0.2, 0.2];
        }
        fn step(&mut self, action: &[f32], rng: &mut Rng, obs: &mut [f32]) -> StepOutcome {
            self.inner.step(action, rng, obs)
        }
        fn observe(&self, obs: &mut [f32]) {
            self.inner.observe(obs)
        }
    }

    impl GoalEnv for TaskPoint {
        fn phases(&self) -> usize {
            self.inner.phases()
        }
        fn phase(&self) -> usize {
            self.inner.phase()
        }
        fn achieved_goal(&self, out: &mut [f32]) {
            self.inner.achieved_goal(out)
        }
        fn phase_endpoints(&self, p: usize, start: &mut [f32], target: &mut [f32]) {
            self.inner.phase_endpoints(p, start, target)
        }
        fn context(&self, out: &mut [f32]) {
            self.inner.context(out)
        }
    }

    impl Perturbable for TaskPoint {
        fn perturbation_space(&self) -> &Space {
            self.inner.perturbation_space()
        }
        fn perturbation_obs(&self, out: &mut [f32]) {
            self.inner.perturbation_obs(out)
        }
        fn perturbation_obs_dim(&self) -> usize {
            self.inner.perturbation_obs_dim()
        }
        fn perturb(&mut self, b: &[f32]) -> Perturbation {
            self.inner.perturb(b)
        }
    }

    impl EnvParams for TaskPoint {
        fn param_space(&self) -> &Space {
            self.inner.param_space()
        }
        fn params(&self, out: &mut [f32]) {
            self.inner.params(out)
        }
        fn set_params(&mut self, theta: &[f32]) -> Perturbation {
            let mut o = theta.to_vec();
            self.inner.param_space().clip(&mut o);
            if Self::covers(&o, self.marker) {
                return Perturbation::RevertedInfeasible;
            }
            self.inner.set_params(theta)
        }
        fn task_param_space(&self) -> Option<&Space> {
            Some(&self.space)
        }
        fn task_params(&self, out: &mut [f32]) {
            out.copy_from_slice(&self.marker);
        }
        fn set_task_params(&mut self, p: &[f32]) -> Perturbation {
            let mut m = [p[0], p[1]];
            self.space.clip(&mut m);
            let mut o = [0.0; 4];
            self.inner.params(&mut o);
            if Self::covers(&o, m) {
                return Perturbation::RevertedInfeasible;
            }
            self.marker = m;
            Perturbation::Accepted
        }
    }

    #[test]
    fn alp_gmm_all_sets_theta_and_task_all_or_nothing() {
        let mut env = TaskPoint::new();
        let mut rng = rng_from_seed(6);
        reset(&mut env, &mut rng);
        let mut t = AlpGmm::new(AlpGmmConfig::default(), true, &env, &mut rng).unwrap();
        let (mut start, mut goal) = ([0.0; 2], [0.0; 2]);
        env.phase_endpoints(0, &mut start, &mut goal);
        // grid points 0.3 apart, away from the start and the goal: a box of
        // half size 0.05 at one covers no other
        let far = |c: &[f32; 2]| {
            [start, goal]
                .iter()
                .all(|p| (p[0] - c[0]).abs() > 0.12 || (p[1] - c[1]).abs() > 0.12)
        };
        let grid: Vec<[f32; 2]> = [0.2, 0.5, 0.8]
            .iter()
            .flat_map(|&x| [0.2, 0.5, 0.8].map(|y| [x, y]))
            .filter(far)
            .collect();
        assert!(grid.len() >= 4, "{grid:?}");
        let bx = |c: [f32; 2]| [c[0], c[1], 0.05, 0.05];
        let (m1, m2, s1, s3) = (grid[0], grid[1], grid[2], grid[3]);
        env.marker = m1;
        assert_eq!(env.set_params(&bx(s1)), Perturbation::Accepted);
        let state = |env: &TaskPoint| {
            let mut th = [0.0; 4];
            env.params(&mut th);
            (th, env.marker)
        };

        // θ' covers the current marker: rejected on the current task, but
        // accepted after the new task
        assert_eq!(
            env.clone().set_params(&bx(m1)),
            Perturbation::RevertedInfeasible
        );
        assert_eq!(t.apply(&mut env, &bx(m1), &m2), Perturbation::Accepted);
        assert_eq!(state(&env), (bx(m1), m2));
        // θ' fits, the task' lies inside it: θ is undone
        assert_eq!(
            t.apply(&mut env, &bx(s3), &s3),
            Perturbation::RevertedInfeasible
        );
        assert_eq!(state(&env), (bx(m1), m2));
        // θ' covers the current marker and the task' inside θ': the task is undone
        let inside = [m2[0] + 0.01, m2[1]];
        assert_eq!(
            t.apply(&mut env, &bx(m2), &inside),
            Perturbation::RevertedInfeasible
        );
        assert_eq!(state(&env), (bx(m1), m2));

        // through the teacher: both parts stay in bounds, rejections change nothing
        feed(&mut t, 250, &mut rng);
        let mut rejected = 0;
        for i in 0..200 {
            reset(&mut env, &mut rng);
            let before = state(&env);
            let out = Teacher::<TaskPoint>::prepare(&mut t, &mut env, &mut rng);
            let (th, m) = state(&env);
            assert!(env.param_space().contains(&th) && env.space.contains(&m));
            if out == Some(Perturbation::RevertedInfeasible) {
                rejected += 1;
                assert_eq!((th, m), before);
            }
            let u = t.pending.clone().unwrap();
            assert_eq!(&u[4..], &m);
            Teacher::<TaskPoint>::episode_end(&mut t, &outcome(i as f32));
        }
        assert!(rejected > 0 && rejected < 200, "{rejected} rejected");
    }
}
