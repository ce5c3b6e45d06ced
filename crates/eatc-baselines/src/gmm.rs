//! A Gaussian mixture model with full covariances, fitted by expectation
//! maximisation (EM), for ALP-GMM ([`crate::alp_gmm`]).
//!
//! The fit follows scikit-learn's `GaussianMixture(covariance_type="full")`,
//! which the ALP-GMM reference code uses: k-means++ seeding (from the caller's
//! RNG) refined by Lloyd iterations gives hard initial responsibilities; EM
//! then alternates the E-step (log-likelihoods via the Cholesky factors of the
//! covariances, responsibilities by log-sum-exp) and the M-step (weights,
//! means, covariances + `reg_covar`·I) until the mean log-likelihood per point
//! changes by less than `tol` or `max_iter` iterations ran.
//! [`Gmm::fit_best`] fits one model per number of components and keeps the
//! one with the lowest information criterion (the AIC by default, as the
//! reference code).
//!
//! Data are flat row-major `f64` slices of `dim` columns. Everything is
//! deterministic in the RNG.
//!
//! ```
//! use eatc_baselines::gmm::{Gmm, GmmConfig};
//! use eatc_core::rng_from_seed;
//!
//! // two clusters on a line
//! let data: Vec<f64> = (0..40).map(|i| if i < 20 { i as f64 * 0.01 } else { 5.0 + i as f64 * 0.01 }).collect();
//! let mut rng = rng_from_seed(0);
//! let (gmm, _) = Gmm::fit(&data, 1, 2, &GmmConfig::default(), &mut rng).unwrap();
//! let mut means: Vec<f64> = (0..2).map(|c| gmm.mean(c)[0]).collect();
//! means.sort_by(f64::total_cmp);
//! assert!((means[0] - 0.095).abs() < 1e-6 && (means[1] - 5.295).abs() < 1e-6);
//! ```

use eatc_core::Rng;
use rand::Rng as _;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use std::ops::RangeInclusive;

/// ln(2π).
const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// Errors of fitting or building a mixture.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GmmError {
    /// The data slice is not a whole number of rows, or `dim` is 0.
    #[error("gmm: {len} values are not rows of dim {dim} (dim must be >= 1)")]
    Shape {
        /// Length of the data slice.
        len: usize,
        /// Columns per row.
        dim: usize,
    },
    /// A value is NaN or infinite.
    #[error("gmm: data value {index} is {value} (must be finite)")]
    NonFinite {
        /// Flat index of the value.
        index: usize,
        /// The value.
        value: f64,
    },
    /// Fewer points than components.
    #[error("gmm: {points} points cannot fit {k} components (k must be in 1..=points)")]
    TooFewPoints {
        /// Number of points.
        points: usize,
        /// Requested components.
        k: usize,
    },
    /// The range of component counts holds no count that the data allow.
    #[error("gmm: no component count in {lo}..={hi} fits {points} points")]
    NoCandidate {
        /// Smallest count.
        lo: usize,
        /// Largest count.
        hi: usize,
        /// Number of points.
        points: usize,
    },
    /// A covariance matrix is not positive definite (after regularisation).
    #[error("gmm: covariance of component {component} is not positive definite")]
    NotPositiveDefinite {
        /// The component.
        component: usize,
    },
    /// Inconsistent parts given to [`Gmm::from_parts`].
    #[error("gmm: {0}")]
    Parts(String),
    /// An invalid [`GmmConfig`] field.
    #[error("gmm.{field} = {value} ({rule})")]
    Config {
        /// The field.
        field: &'static str,
        /// Its value.
        value: String,
        /// What it must satisfy.
        rule: &'static str,
    },
}

/// Which information criterion [`Gmm::fit_best`] minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Criterion {
    /// Akaike: `2p − 2 ln L` (the ALP-GMM reference code's choice).
    Aic,
    /// Bayesian: `p ln n − 2 ln L`.
    Bic,
}

/// Settings of the EM fit (defaults: scikit-learn's `GaussianMixture`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GmmConfig {
    /// Maximal EM iterations (default 100, scikit-learn's).
    pub max_iter: usize,
    /// Convergence threshold on the change of the mean log-likelihood per
    /// point (default 1e-3, scikit-learn's).
    pub tol: f64,
    /// Added to every covariance's diagonal (default 1e-6, scikit-learn's).
    pub reg_covar: f64,
    /// Maximal Lloyd iterations of the k-means initialisation (default 100).
    pub kmeans_iter: usize,
    /// The criterion of [`Gmm::fit_best`] (default AIC, as the ALP-GMM
    /// reference code).
    pub criterion: Criterion,
}

impl Default for GmmConfig {
    fn default() -> Self {
        GmmConfig {
            max_iter: 100,
            tol: 1e-3,
            reg_covar: 1e-6,
            kmeans_iter: 100,
            criterion: Criterion::Aic,
        }
    }
}

impl GmmConfig {
    /// Check every field; the error names it.
    pub fn validate(&self) -> Result<(), GmmError> {
        let bad = |field, value: String, rule| Err(GmmError::Config { field, value, rule });
        if self.max_iter == 0 {
            return bad("max_iter", self.max_iter.to_string(), ">= 1");
        }
        if !(self.tol.is_finite() && self.tol > 0.0) {
            return bad("tol", self.tol.to_string(), "finite, > 0");
        }
        if !(self.reg_covar.is_finite() && self.reg_covar > 0.0) {
            return bad("reg_covar", self.reg_covar.to_string(), "finite, > 0");
        }
        Ok(())
    }
}

/// What an EM fit did.
#[derive(Debug, Clone, PartialEq)]
pub struct FitInfo {
    /// Total log-likelihood of the data after each E-step, in order; the last
    /// one is the returned model's.
    pub log_likelihoods: Vec<f64>,
    /// Whether the change fell below `tol` before `max_iter`.
    pub converged: bool,
}

/// A fitted mixture of `k` full-covariance Gaussians in `dim` dimensions.
#[derive(Debug, Clone, PartialEq)]
pub struct Gmm {
    dim: usize,
    weights: Vec<f64>,
    /// k × dim.
    means: Vec<f64>,
    /// k × dim × dim, row-major.
    covs: Vec<f64>,
    /// Lower Cholesky factors, k × dim × dim.
    chol: Vec<f64>,
    /// ln det Σ_c.
    log_dets: Vec<f64>,
}

/// The serialisable parameters of a [`Gmm`] (the Cholesky factors are
/// recomputed on [`Gmm::from_parts`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GmmParts {
    /// Dimension.
    pub dim: usize,
    /// Weights (k).
    pub weights: Vec<f64>,
    /// Means, k × dim row-major.
    pub means: Vec<f64>,
    /// Covariances, k × dim × dim row-major.
    pub covariances: Vec<f64>,
}

fn check_data(data: &[f64], dim: usize) -> Result<usize, GmmError> {
    if dim == 0 || data.len() % dim != 0 {
        return Err(GmmError::Shape {
            len: data.len(),
            dim,
        });
    }
    if let Some((index, &value)) = data.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(GmmError::NonFinite { index, value });
    }
    Ok(data.len() / dim)
}

fn sq_dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// In-place lower Cholesky factor of the row-major `d × d` matrix `a`
/// (upper triangle zeroed); `false` when not positive definite.
fn cholesky(a: &mut [f64], d: usize) -> bool {
    for j in 0..d {
        let mut s = a[j * d + j];
        for k in 0..j {
            s -= a[j * d + k] * a[j * d + k];
        }
        if s <= 0.0 || !s.is_finite() {
            return false;
        }
        let ljj = s.sqrt();
        a[j * d + j] = ljj;
        for i in j + 1..d {
            let mut s = a[i * d + j];
            for k in 0..j {
                s -= a[i * d + k] * a[j * d + k];
            }
            a[i * d + j] = s / ljj;
        }
        for k in j + 1..d {
            a[j * d + k] = 0.0;
        }
    }
    true
}

/// k-means++ seeding and Lloyd iterations: the label of every point.
fn kmeans(data: &[f64], dim: usize, k: usize, iters: usize, rng: &mut Rng) -> Vec<usize> {
    let n = data.len() / dim;
    let row = |i: usize| &data[i * dim..(i + 1) * dim];
    let mut centres: Vec<f64> = Vec::with_capacity(k * dim);
    centres.extend_from_slice(row(rng.random_range(0..n)));
    let mut d2: Vec<f64> = (0..n).map(|i| sq_dist(row(i), &centres[..dim])).collect();
    for c in 1..k {
        let total: f64 = d2.iter().sum();
        let pick = if total > 0.0 {
            let mut u = rng.random::<f64>() * total;
            let mut pick = n - 1;
            for (i, &w) in d2.iter().enumerate() {
                if u < w {
                    pick = i;
                    break;
                }
                u -= w;
            }
            pick
        } else {
            rng.random_range(0..n)
        };
        centres.extend_from_slice(row(pick));
        let new = &centres[c * dim..(c + 1) * dim];
        for (i, d) in d2.iter_mut().enumerate() {
            *d = d.min(sq_dist(row(i), new));
        }
    }
    let mut labels = vec![usize::MAX; n];
    for _ in 0..iters.max(1) {
        let mut changed = false;
        for (i, l) in labels.iter_mut().enumerate() {
            let best = (0..k)
                .map(|c| (c, sq_dist(row(i), &centres[c * dim..(c + 1) * dim])))
                .fold((0, f64::INFINITY), |b, x| if x.1 < b.1 { x } else { b })
                .0;
            if *l != best {
                *l = best;
                changed = true;
            }
        }
        if !changed {
            break;
        }
        let mut sums = vec![0.0; k * dim];
        let mut counts = vec![0usize; k];
        for (i, &l) in labels.iter().enumerate() {
            counts[l] += 1;
            for (s, v) in sums[l * dim..(l + 1) * dim].iter_mut().zip(row(i)) {
                *s += v;
            }
        }
        for c in 0..k {
            // an emptied cluster keeps its centre
            if counts[c] > 0 {
                for j in 0..dim {
                    centres[c * dim + j] = sums[c * dim + j] / counts[c] as f64;
                }
            }
        }
    }
    labels
}

impl Gmm {
    /// Fit `k` components to the `n × dim` rows of `data` (see the module
    /// docs). Returns the model and the log-likelihood trace.
    pub fn fit(
        data: &[f64],
        dim: usize,
        k: usize,
        cfg: &GmmConfig,
        rng: &mut Rng,
    ) -> Result<(Gmm, FitInfo), GmmError> {
        cfg.validate()?;
        let n = check_data(data, dim)?;
        if k == 0 || k > n {
            return Err(GmmError::TooFewPoints { points: n, k });
        }
        let labels = kmeans(data, dim, k, cfg.kmeans_iter, rng);
        let mut resp = vec![0.0; n * k];
        for (i, &l) in labels.iter().enumerate() {
            resp[i * k + l] = 1.0;
        }
        let mut gmm = Gmm {
            dim,
            weights: vec![0.0; k],
            means: vec![0.0; k * dim],
            covs: vec![0.0; k * dim * dim],
            chol: vec![0.0; k * dim * dim],
            log_dets: vec![0.0; k],
        };
        gmm.m_step(data, &resp, cfg.reg_covar)?;
        let mut trace = Vec::new();
        let mut converged = false;
        let mut prev = f64::NEG_INFINITY;
        for _ in 0..cfg.max_iter {
            let ll = gmm.e_step(data, &mut resp);
            trace.push(ll);
            let mean = ll / n as f64;
            if (mean - prev).abs() < cfg.tol {
                converged = true;
                break;
            }
            prev = mean;
            gmm.m_step(data, &resp, cfg.reg_covar)?;
        }
        if !converged {
            trace.push(gmm.e_step(data, &mut resp));
        }
        Ok((
            gmm,
            FitInfo {
                log_likelihoods: trace,
                converged,
            },
        ))
    }

    /// Fit one model for every `k` in `ks` (those with `k <= n`) and keep the
    /// one with the lowest `cfg.criterion` (ties: the smaller `k`). The
    /// models are fitted in order of `k` from the same RNG.
    pub fn fit_best(
        data: &[f64],
        dim: usize,
        ks: RangeInclusive<usize>,
        cfg: &GmmConfig,
        rng: &mut Rng,
    ) -> Result<Gmm, GmmError> {
        let n = check_data(data, dim)?;
        let (lo, hi) = (*ks.start(), *ks.end());
        let mut best: Option<(f64, Gmm)> = None;
        for k in ks.filter(|&k| k >= 1 && k <= n) {
            let (g, _) = Gmm::fit(data, dim, k, cfg, rng)?;
            let score = match cfg.criterion {
                Criterion::Aic => g.aic(data),
                Criterion::Bic => g.bic(data),
            };
            tracing::trace!(k, score, "gmm: candidate");
            if best.as_ref().is_none_or(|(s, _)| score < *s) {
                best = Some((score, g));
            }
        }
        best.map(|(_, g)| g)
            .ok_or(GmmError::NoCandidate { lo, hi, points: n })
    }

    /// Build a model from its parameters (recomputing the Cholesky factors);
    /// checks shapes, weights and positive definiteness.
    pub fn from_parts(p: &GmmParts) -> Result<Gmm, GmmError> {
        let (d, k) = (p.dim, p.weights.len());
        if d == 0 || k == 0 || p.means.len() != k * d || p.covariances.len() != k * d * d {
            return Err(GmmError::Parts(format!(
                "dim {d}, {k} weights, {} mean values, {} covariance values do not match",
                p.means.len(),
                p.covariances.len()
            )));
        }
        if p.weights.iter().any(|w| !(w.is_finite() && *w >= 0.0))
            || p.means.iter().chain(&p.covariances).any(|v| !v.is_finite())
        {
            return Err(GmmError::Parts(
                "weights must be finite and >= 0, means and covariances finite".into(),
            ));
        }
        let mut g = Gmm {
            dim: d,
            weights: p.weights.clone(),
            means: p.means.clone(),
            covs: p.covariances.clone(),
            chol: vec![0.0; k * d * d],
            log_dets: vec![0.0; k],
        };
        g.factorise()?;
        Ok(g)
    }

    /// The parameters, for saving.
    pub fn parts(&self) -> GmmParts {
        GmmParts {
            dim: self.dim,
            weights: self.weights.clone(),
            means: self.means.clone(),
            covariances: self.covs.clone(),
        }
    }

    /// Dimension of the data.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Number of components.
    pub fn k(&self) -> usize {
        self.weights.len()
    }

    /// The mixture weights (summing to 1).
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Mean of component `c`.
    pub fn mean(&self, c: usize) -> &[f64] {
        &self.means[c * self.dim..(c + 1) * self.dim]
    }

    /// Covariance of component `c`, row-major `dim × dim`.
    pub fn covariance(&self, c: usize) -> &[f64] {
        let dd = self.dim * self.dim;
        &self.covs[c * dd..(c + 1) * dd]
    }

    /// Number of free parameters: `(k − 1) + k·d + k·d(d+1)/2`.
    pub fn n_parameters(&self) -> usize {
        let (k, d) = (self.k(), self.dim);
        k - 1 + k * d + k * d * (d + 1) / 2
    }

    /// ln N(x | μ_c, Σ_c).
    pub fn component_log_pdf(&self, c: usize, x: &[f64]) -> f64 {
        assert_eq!(x.len(), self.dim, "gmm: point has the wrong dimension");
        let d = self.dim;
        let l = &self.chol[c * d * d..(c + 1) * d * d];
        let mu = self.mean(c);
        // solve L z = x − μ by forward substitution; ‖z‖² is the Mahalanobis term
        let mut z = [0.0f64; 64];
        let mut heap;
        let z: &mut [f64] = if d <= 64 {
            &mut z[..d]
        } else {
            heap = vec![0.0; d];
            &mut heap
        };
        let mut m = 0.0;
        for i in 0..d {
            let mut s = x[i] - mu[i];
            for j in 0..i {
                s -= l[i * d + j] * z[j];
            }
            z[i] = s / l[i * d + i];
            m += z[i] * z[i];
        }
        -0.5 * (d as f64 * LN_2PI + self.log_dets[c] + m)
    }

    /// ln p(x) of the mixture.
    pub fn log_pdf(&self, x: &[f64]) -> f64 {
        let lp: Vec<f64> = (0..self.k())
            .map(|c| self.weights[c].ln() + self.component_log_pdf(c, x))
            .collect();
        log_sum_exp(&lp)
    }

    /// Total log-likelihood of the rows of `data`.
    pub fn log_likelihood(&self, data: &[f64]) -> f64 {
        data.chunks_exact(self.dim).map(|x| self.log_pdf(x)).sum()
    }

    /// Akaike information criterion on `data`: `2p − 2 ln L`.
    pub fn aic(&self, data: &[f64]) -> f64 {
        2.0 * self.n_parameters() as f64 - 2.0 * self.log_likelihood(data)
    }

    /// Bayesian information criterion on `data`: `p ln n − 2 ln L`.
    pub fn bic(&self, data: &[f64]) -> f64 {
        let n = (data.len() / self.dim) as f64;
        self.n_parameters() as f64 * n.ln() - 2.0 * self.log_likelihood(data)
    }

    /// Draw a point of component `c` into `out`: μ_c + L_c z, z ~ N(0, I).
    pub fn sample_component(&self, c: usize, rng: &mut Rng, out: &mut [f64]) {
        assert_eq!(out.len(), self.dim, "gmm: output has the wrong dimension");
        let d = self.dim;
        let l = &self.chol[c * d * d..(c + 1) * d * d];
        let z: Vec<f64> = (0..d).map(|_| rng.sample(StandardNormal)).collect();
        let mu = self.mean(c);
        for i in 0..d {
            out[i] = mu[i] + (0..=i).map(|j| l[i * d + j] * z[j]).sum::<f64>();
        }
    }

    /// Draw a point of the mixture: a component by weight, then from it.
    /// Returns the component.
    pub fn sample(&self, rng: &mut Rng, out: &mut [f64]) -> usize {
        let c = choose_proportional(&self.weights, rng);
        self.sample_component(c, rng, out);
        c
    }

    /// E-step: responsibilities into `resp` (n × k), returns the total
    /// log-likelihood.
    fn e_step(&self, data: &[f64], resp: &mut [f64]) -> f64 {
        let k = self.k();
        let ln_w: Vec<f64> = self.weights.iter().map(|w| w.ln()).collect();
        let mut total = 0.0;
        for (x, r) in data.chunks_exact(self.dim).zip(resp.chunks_exact_mut(k)) {
            for c in 0..k {
                r[c] = ln_w[c] + self.component_log_pdf(c, x);
            }
            let lse = log_sum_exp(r);
            total += lse;
            for v in r.iter_mut() {
                *v = (*v - lse).exp();
            }
        }
        total
    }

    /// M-step from responsibilities (scikit-learn's: n_c + 10·ε so that an
    /// empty component keeps a finite mean, covariance + reg·I).
    fn m_step(&mut self, data: &[f64], resp: &[f64], reg: f64) -> Result<(), GmmError> {
        let (k, d) = (self.k(), self.dim);
        let n = data.len() / d;
        let nk: Vec<f64> = (0..k)
            .map(|c| (0..n).map(|i| resp[i * k + c]).sum::<f64>() + 10.0 * f64::EPSILON)
            .collect();
        let total: f64 = nk.iter().sum();
        for c in 0..k {
            self.weights[c] = nk[c] / total;
            let mu = &mut self.means[c * d..(c + 1) * d];
            mu.fill(0.0);
            for (i, x) in data.chunks_exact(d).enumerate() {
                let r = resp[i * k + c];
                for (m, v) in mu.iter_mut().zip(x) {
                    *m += r * v;
                }
            }
            for m in mu.iter_mut() {
                *m /= nk[c];
            }
            let mu = &self.means[c * d..(c + 1) * d];
            let cov = &mut self.covs[c * d * d..(c + 1) * d * d];
            cov.fill(0.0);
            let mut diff = vec![0.0; d];
            for (i, x) in data.chunks_exact(d).enumerate() {
                let r = resp[i * k + c];
                if r == 0.0 {
                    continue;
                }
                for j in 0..d {
                    diff[j] = x[j] - mu[j];
                }
                for a in 0..d {
                    let ra = r * diff[a];
                    for b in 0..=a {
                        cov[a * d + b] += ra * diff[b];
                    }
                }
            }
            for a in 0..d {
                for b in 0..=a {
                    let v = cov[a * d + b] / nk[c];
                    cov[a * d + b] = v;
                    cov[b * d + a] = v;
                }
                cov[a * d + a] += reg;
            }
        }
        self.factorise()
    }

    fn factorise(&mut self) -> Result<(), GmmError> {
        let d = self.dim;
        for c in 0..self.k() {
            let l = &mut self.chol[c * d * d..(c + 1) * d * d];
            l.copy_from_slice(&self.covs[c * d * d..(c + 1) * d * d]);
            if !cholesky(l, d) {
                return Err(GmmError::NotPositiveDefinite { component: c });
            }
            self.log_dets[c] = 2.0 * (0..d).map(|i| l[i * d + i].ln()).sum::<f64>();
        }
        Ok(())
    }
}

/// ln Σ exp(v_i), stable.
fn log_sum_exp(v: &[f64]) -> f64 {
    let m = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if m == f64::NEG_INFINITY {
        return m;
    }
    m + v.iter().map(|x| (x - m).exp()).sum::<f64>().ln()
}

/// Index `i` with probability `w_i / Σ w` (negative or NaN weights count as 0);
/// uniform when no weight is positive (the reference code's
/// `proportional_choice`).
pub fn choose_proportional(w: &[f64], rng: &mut Rng) -> usize {
    assert!(!w.is_empty(), "choose_proportional: no weights");
    let clean = |x: f64| if x > 0.0 && x.is_finite() { x } else { 0.0 };
    let total: f64 = w.iter().map(|&x| clean(x)).sum();
    if total <= 0.0 {
        return rng.random_range(0..w.len());
    }
    let mut u = rng.random::<f64>() * total;
    let mut last = 0;
    for (i, &x) in w.iter().enumerate() {
        let x = clean(x);
        if x > 0.0 {
            if u < x {
                return i;
            }
            u -= x;
            last = i;
        }
    }
    last
}

#[cfg(test)]
mod tests {
    use super::*;
    use eatc_core::rng_from_seed;

    /// 2-D mixture: weights, means, (σx, σy, ρ).
    struct Truth {
        w: Vec<f64>,
        mu: Vec<[f64; 2]>,
        sd: Vec<[f64; 3]>,
    }

    fn three() -> Truth {
        Truth {
            w: vec![0.5, 0.3, 0.2],
            mu: vec![[0.0, 0.0], [4.0, 1.0], [-1.0, 5.0]],
            sd: vec![[0.5, 0.3, 0.4], [0.3, 0.6, -0.5], [0.4, 0.4, 0.0]],
        }
    }

    fn draw(t: &Truth, n: usize, rng: &mut Rng) -> Vec<f64> {
        let mut data = Vec::with_capacity(2 * n);
        for _ in 0..n {
            let c = choose_proportional(&t.w, rng);
            let [sx, sy, rho] = t.sd[c];
            let (z0, z1): (f64, f64) = (rng.sample(StandardNormal), rng.sample(StandardNormal));
            data.push(t.mu[c][0] + sx * z0);
            data.push(t.mu[c][1] + sy * (rho * z0 + (1.0 - rho * rho).sqrt() * z1));
        }
        data
    }

    #[test]
    fn gmm_em_recovers_the_means_and_weights_of_a_three_component_mixture() {
        let t = three();
        let mut rng = rng_from_seed(7);
        let data = draw(&t, 1500, &mut rng);
        let (g, info) = Gmm::fit(&data, 2, 3, &GmmConfig::default(), &mut rng).unwrap();
        assert!(info.converged);
        for (c, mu) in t.mu.iter().enumerate() {
            let j = (0..3)
                .min_by(|&a, &b| sq_dist(g.mean(a), mu).total_cmp(&sq_dist(g.mean(b), mu)))
                .unwrap();
            assert!(
                sq_dist(g.mean(j), mu).sqrt() < 0.08,
                "component {c}: mean {:?} vs {mu:?}",
                g.mean(j)
            );
            assert!(
                (g.weights()[j] - t.w[c]).abs() < 0.04,
                "component {c}: weight {} vs {}",
                g.weights()[j],
                t.w[c]
            );
            let [sx, sy, rho] = t.sd[c];
            let cov = g.covariance(j);
            assert!((cov[0] - sx * sx).abs() < 0.2 * sx * sx + 0.01, "{cov:?}");
            assert!((cov[3] - sy * sy).abs() < 0.2 * sy * sy + 0.01, "{cov:?}");
            assert!((cov[1] - rho * sx * sy).abs() < 0.04, "{cov:?}");
            assert_eq!(cov[1], cov[2]);
        }
        assert!((g.weights().iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn gmm_log_likelihood_never_decreases_across_em_iterations() {
        // overlapping components and a too-large k make EM take many steps
        let t = Truth {
            w: vec![0.6, 0.4],
            mu: vec![[0.0, 0.0], [1.0, 0.5]],
            sd: vec![[1.0, 0.5, 0.3], [0.5, 1.0, -0.2]],
        };
        let mut rng = rng_from_seed(3);
        let data = draw(&t, 400, &mut rng);
        let cfg = GmmConfig {
            tol: 1e-10,
            max_iter: 300,
            ..GmmConfig::default()
        };
        let mut long = 0;
        for k in [2, 4, 6] {
            let (g, info) = Gmm::fit(&data, 2, k, &cfg, &mut rng).unwrap();
            let ll = &info.log_likelihoods;
            long = long.max(ll.len());
            for w in ll.windows(2) {
                assert!(
                    w[1] >= w[0] - 1e-9 * w[0].abs(),
                    "k = {k}: log-likelihood fell from {} to {}",
                    w[0],
                    w[1]
                );
            }
            let last = *ll.last().unwrap();
            assert!((g.log_likelihood(&data) - last).abs() < 1e-9 * last.abs());
        }
        assert!(
            long > 20,
            "EM converged too quickly ({long}) to test anything"
        );
    }

    #[test]
    fn gmm_samples_match_the_fitted_moments() {
        let t = three();
        let mut rng = rng_from_seed(11);
        let data = draw(&t, 900, &mut rng);
        let (g, _) = Gmm::fit(&data, 2, 3, &GmmConfig::default(), &mut rng).unwrap();
        // the mixture's mean and covariance
        let mut m = [0.0; 2];
        let mut s = [0.0; 4];
        for c in 0..3 {
            let (w, mu, cov) = (g.weights()[c], g.mean(c), g.covariance(c));
            for a in 0..2 {
                m[a] += w * mu[a];
                for b in 0..2 {
                    s[a * 2 + b] += w * (cov[a * 2 + b] + mu[a] * mu[b]);
                }
            }
        }
        for a in 0..2 {
            for b in 0..2 {
                s[a * 2 + b] -= m[a] * m[b];
            }
        }
        let n = 40_000;
        let mut x = [0.0; 2];
        let (mut sm, mut ss) = ([0.0; 2], [0.0; 4]);
        let mut counts = [0usize; 3];
        for _ in 0..n {
            counts[g.sample(&mut rng, &mut x)] += 1;
            for a in 0..2 {
                sm[a] += x[a];
                for b in 0..2 {
                    ss[a * 2 + b] += x[a] * x[b];
                }
            }
        }
        for a in 0..2 {
            sm[a] /= n as f64;
        }
        for a in 0..2 {
            for b in 0..2 {
                let v = ss[a * 2 + b] / n as f64 - sm[a] * sm[b];
                assert!(
                    (v - s[a * 2 + b]).abs() < 0.05 * s[a * 2 + b].abs().max(1.0),
                    "cov[{a}][{b}] {v} vs {}",
                    s[a * 2 + b]
                );
            }
            assert!(
                (sm[a] - m[a]).abs() < 0.04,
                "mean[{a}] {} vs {}",
                sm[a],
                m[a]
            );
        }
        for c in 0..3 {
            let f = counts[c] as f64 / n as f64;
            assert!((f - g.weights()[c]).abs() < 0.01, "component {c} drawn {f}");
        }
        // one component alone: its own mean and covariance
        let mut one = [0.0; 2];
        let (mut cm, mut cs) = ([0.0; 2], [0.0; 4]);
        for _ in 0..n {
            g.sample_component(1, &mut rng, &mut one);
            for a in 0..2 {
                cm[a] += one[a] / n as f64;
                for b in 0..2 {
                    cs[a * 2 + b] += one[a] * one[b] / n as f64;
                }
            }
        }
        let (mu, cov) = (g.mean(1), g.covariance(1));
        for a in 0..2 {
            assert!((cm[a] - mu[a]).abs() < 0.02);
            for b in 0..2 {
                let v = cs[a * 2 + b] - cm[a] * cm[b];
                assert!(
                    (v - cov[a * 2 + b]).abs() < 0.03,
                    "{v} vs {}",
                    cov[a * 2 + b]
                );
            }
        }
    }

    #[test]
    fn gmm_criterion_prefers_the_true_k_on_well_separated_data() {
        let t = three();
        for (seed, criterion) in [
            (1, Criterion::Aic),
            (2, Criterion::Aic),
            (1, Criterion::Bic),
        ] {
            let mut rng = rng_from_seed(seed);
            let data = draw(&t, 600, &mut rng);
            let cfg = GmmConfig {
                criterion,
                ..GmmConfig::default()
            };
            let g = Gmm::fit_best(&data, 2, 1..=6, &cfg, &mut rng).unwrap();
            assert_eq!(g.k(), 3, "{criterion:?} with seed {seed}");
        }
        // four clusters on a 2 × 2 grid
        let four = Truth {
            w: vec![0.25; 4],
            mu: vec![[0.0, 0.0], [3.0, 0.0], [0.0, 3.0], [3.0, 3.0]],
            sd: vec![[0.3, 0.3, 0.0]; 4],
        };
        let mut rng = rng_from_seed(5);
        let data = draw(&four, 800, &mut rng);
        let g = Gmm::fit_best(&data, 2, 2..=8, &GmmConfig::default(), &mut rng).unwrap();
        assert_eq!(g.k(), 4);
    }

    #[test]
    fn gmm_parts_round_trip_and_bad_input_is_an_error() {
        let t = three();
        let mut rng = rng_from_seed(4);
        let data = draw(&t, 300, &mut rng);
        let (g, _) = Gmm::fit(&data, 2, 3, &GmmConfig::default(), &mut rng).unwrap();
        let back = Gmm::from_parts(&g.parts()).unwrap();
        assert_eq!(back, g);
        let mut bad = g.parts();
        bad.covariances[0] = -1.0;
        assert_eq!(
            Gmm::from_parts(&bad),
            Err(GmmError::NotPositiveDefinite { component: 0 })
        );
        bad.means.pop();
        assert!(matches!(Gmm::from_parts(&bad), Err(GmmError::Parts(_))));
        assert_eq!(
            Gmm::fit(&data[..5], 2, 1, &GmmConfig::default(), &mut rng),
            Err(GmmError::Shape { len: 5, dim: 2 })
        );
        assert_eq!(
            Gmm::fit(&data[..4], 2, 3, &GmmConfig::default(), &mut rng),
            Err(GmmError::TooFewPoints { points: 2, k: 3 })
        );
        let mut nan = data.clone();
        nan[3] = f64::NAN;
        assert!(matches!(
            Gmm::fit(&nan, 2, 2, &GmmConfig::default(), &mut rng),
            Err(GmmError::NonFinite { index: 3, .. })
        ));
        let cfg = GmmConfig {
            reg_covar: 0.0,
            ..GmmConfig::default()
        };
        assert_eq!(
            cfg.validate().unwrap_err().to_string(),
            "gmm.reg_covar = 0 (finite, > 0)"
        );
        // a duplicated point cannot be split into two components' data, but
        // the regularised fit still succeeds
        let same = vec![0.5; 20];
        let (g, _) = Gmm::fit(&same, 2, 3, &GmmConfig::default(), &mut rng).unwrap();
        assert!(g.log_likelihood(&same).is_finite());
    }

    #[test]
    fn gmm_proportional_choice_follows_the_weights() {
        let mut rng = rng_from_seed(9);
        let w = [0.0, 3.0, -1.0, 1.0];
        let mut counts = [0usize; 4];
        for _ in 0..20_000 {
            counts[choose_proportional(&w, &mut rng)] += 1;
        }
        assert_eq!((counts[0], counts[2]), (0, 0));
        assert!((counts[1] as f64 / 20_000.0 - 0.75).abs() < 0.015);
        let mut seen = [false; 3];
        for _ in 0..100 {
            seen[choose_proportional(&[0.0; 3], &mut rng)] = true;
        }
        assert_eq!(seen, [true; 3], "zero weights: uniform");
    }
}
