//! Differential IK as a quadratic program solved with clarabel.
//!
//! For joint vector `q`, position Jacobian `J` (3 × n) and a desired tip
//! velocity `v`, one control step of length `dt` solves
//!
//! ```text
//! min_q̇  ‖J q̇ − v‖² + λ ‖q̇‖² + μ ‖q̇ − k (q_rest − q)‖²
//! s.t.   max(−q̇_max, (q_min − q)/dt) ≤ q̇ ≤ min(q̇_max, (q_max − q)/dt)
//! ```
//!
//! i.e. clarabel's `½ xᵀPx + cᵀx` with `P = 2 (JᵀJ + (λ + μ) I)`, `c = −2 (Jᵀv + μ k (q_rest − q))`
//! and the box as `[I; −I] x + s = [ub; −lb]`, `s ≥ 0`. The solver is built once
//! (presolve, equilibration and iterative refinement off — the problem is small
//! and strictly convex) and re-solved with updated `P`, `c`, `b`
//! values, so the sparsity pattern and the solver's workspace are reused.

use crate::chain::JointLimits;
use crate::ArmError;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

/// Weights of the differential-IK objective.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DiffIkConfig {
    /// λ: damping of the joint speed (default 1e-3).
    pub damping: f64,
    /// μ: weight of the pull toward the rest posture (default 1e-3).
    pub rest_weight: f64,
    /// k: gain of the rest-posture pull in 1/s (default 1.0).
    pub rest_gain: f64,
    /// Interior-point iteration cap (default 50).
    pub max_iter: u32,
}

impl Default for DiffIkConfig {
    fn default() -> Self {
        DiffIkConfig {
            damping: 1e-3,
            rest_weight: 1e-3,
            rest_gain: 1.0,
            max_iter: 50,
        }
    }
}

/// Diagnostics of one QP solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpInfo {
    /// Whether clarabel reported `Solved` or `AlmostSolved`.
    pub solved: bool,
    /// Interior-point iterations.
    pub iterations: u32,
}

/// A reusable differential-IK QP for an `n`-DoF chain.
pub struct DiffIk {
    n: usize,
    cfg: DiffIkConfig,
    solver: DefaultSolver<f64>,
    p_vals: Vec<f64>,
    c: Vec<f64>,
    b: Vec<f64>,
}

impl std::fmt::Debug for DiffIk {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DiffIk")
            .field("n", &self.n)
            .field("cfg", &self.cfg)
            .finish_non_exhaustive()
    }
}

impl DiffIk {
    /// Set up the QP for `n` joints.
    pub fn new(n: usize, cfg: DiffIkConfig) -> Result<DiffIk, ArmError> {
        for (field, v) in [
            ("damping", cfg.damping),
            ("rest_weight", cfg.rest_weight),
            ("rest_gain", cfg.rest_gain),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ArmError::Config {
                    field,
                    value: v.to_string(),
                    reason: "must be finite and >= 0",
                });
            }
        }
        if cfg.damping + cfg.rest_weight <= 0.0 {
            return Err(ArmError::Config {
                field: "damping",
                value: cfg.damping.to_string(),
                reason: "damping + rest_weight must be > 0 (the QP must be strictly convex)",
            });
        }
        // P: dense upper triangle, column-major
        let mut colptr = Vec::with_capacity(n + 1);
        let mut rowval = Vec::new();
        let mut p_vals = Vec::new();
        colptr.push(0);
        for j in 0..n {
            for i in 0..=j {
                rowval.push(i);
                p_vals.push(if i == j { 1.0 } else { 0.0 });
            }
            colptr.push(rowval.len());
        }
        let p = CscMatrix::new(n, n, colptr, rowval, p_vals.clone());
        // A = [I; -I]
        let mut a_col = Vec::with_capacity(n + 1);
        let mut a_row = Vec::with_capacity(2 * n);
        let mut a_val = Vec::with_capacity(2 * n);
        a_col.push(0);
        for j in 0..n {
            a_row.push(j);
            a_val.push(1.0);
            a_row.push(n + j);
            a_val.push(-1.0);
            a_col.push(a_row.len());
        }
        let a = CscMatrix::new(2 * n, n, a_col, a_row, a_val);
        let c = vec![0.0; n];
        let b = vec![1.0; 2 * n];
        let settings = DefaultSettings {
            verbose: false,
            presolve_enable: false,
            equilibrate_enable: false,
            input_sparse_dropzeros: false,
            max_iter: cfg.max_iter,
            iterative_refinement_enable: false,
            ..DefaultSettings::default()
        };
        let cones = [SupportedConeT::NonnegativeConeT(2 * n)];
        let solver = DefaultSolver::new(&p, &c, &a, &b, &cones, settings)
            .map_err(|e| ArmError::Solver(e.to_string()))?;
        Ok(DiffIk {
            n,
            cfg,
            solver,
            p_vals,
            c,
            b,
        })
    }

    /// The objective weights.
    pub fn config(&self) -> &DiffIkConfig {
        &self.cfg
    }

    /// Solve for the joint velocity `qdot` (length n) that best produces tip
    /// velocity `v` within the limits over a step `dt`. `jac` is the 6 × n
    /// column-major geometric Jacobian (only its linear rows are used);
    /// `rest` the rest posture; `rest_weight` overrides μ for this solve.
    /// On a solver failure `qdot` is zero (no motion) and `QpInfo::solved` is false.
    pub fn solve(
        &mut self,
        jac: &[f64],
        v: [f64; 3],
        q: &[f64],
        rest: &[f64],
        limits: &[JointLimits],
        dt: f64,
        rest_weight: f64,
        qdot: &mut [f64],
    ) -> QpInfo {
        let n = self.n;
        assert!(
            jac.len() == 6 * n
                && q.len() == n
                && rest.len() == n
                && limits.len() == n
                && qdot.len() == n
        );
        let lam = self.cfg.damping;
        let mu = rest_weight;
        let k = self.cfg.rest_gain;
        let mut idx = 0;
        for j in 0..n {
            let cj = &jac[6 * j..6 * j + 3];
            for i in 0..=j {
                let ci = &jac[6 * i..6 * i + 3];
                let mut s = ci[0] * cj[0] + ci[1] * cj[1] + ci[2] * cj[2];
                if i == j {
                    s += lam + mu;
                }
                self.p_vals[idx] = 2.0 * s;
                idx += 1;
            }
            let jtv = cj[0] * v[0] + cj[1] * v[1] + cj[2] * v[2];
            self.c[j] = -2.0 * (jtv + mu * k * (rest[j] - q[j]));
            let l = &limits[j];
            let mut ub = l.velocity.min((l.upper - q[j]) / dt);
            let mut lb = (-l.velocity).max((l.lower - q[j]) / dt);
            // q outside its limits (never by more than rounding): allow moving back only
            if lb > ub {
                let m = 0.5 * (lb + ub);
                lb = m;
                ub = m;
            }
            self.b[j] = ub;
            self.b[n + j] = -lb;
        }
        let updated = self
            .solver
            .update_P(&self.p_vals)
            .and_then(|_| self.solver.update_q(&self.c))
            .and_then(|_| self.solver.update_b(&self.b));
        if updated.is_err() {
            qdot.fill(0.0);
            return QpInfo {
                solved: false,
                iterations: 0,
            };
        }
        self.solver.solve();
        let sol = &self.solver.solution;
        let solved = matches!(
            sol.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        );
        if solved {
            for j in 0..n {
                // the interior point is strictly feasible up to tolerance: clip the rest
                qdot[j] = sol.x[j].clamp(-self.b[n + j], self.b[j]);
            }
        } else {
            qdot.fill(0.0);
        }
        QpInfo {
            solved,
            iterations: sol.iterations,
        }
    }
}
