//! Small numeric helpers shared by the learners: Gaussian sampling, the
//! tanh-squashed Gaussian log-density, n-step returns.

use eatc_core::Rng;
use rand::Rng as _;

/// `½ ln 2π`.
pub const HALF_LN_2PI: f32 = 0.918_938_5;

/// Fill `out` with standard normal samples (Box–Muller on the explicit RNG;
/// two uniforms per pair of samples, so the stream is portable).
pub fn fill_standard_normal(rng: &mut Rng, out: &mut [f32]) {
    let mut chunks = out.chunks_exact_mut(2);
    for pair in &mut chunks {
        let (a, b) = box_muller(rng);
        pair[0] = a;
        pair[1] = b;
    }
    if let [last] = chunks.into_remainder() {
        *last = box_muller(rng).0;
    }
}

fn box_muller(rng: &mut Rng) -> (f32, f32) {
    // u1 in (0, 1]: never ln(0).
    let u1 = 1.0 - rng.random::<f64>();
    let u2 = rng.random::<f64>();
    let r = (-2.0 * u1.ln()).sqrt();
    let t = std::f64::consts::TAU * u2;
    ((r * t.cos()) as f32, (r * t.sin()) as f32)
}

/// Numerically stable `ln(1 + eˣ)`.
#[inline]
pub fn softplus(x: f32) -> f32 {
    x.max(0.0) + (-x.abs()).exp().ln_1p()
}

/// `ln(1 − tanh²(u))` in the stable form `2 (ln 2 − u − softplus(−2u))`
/// (the tanh-squashing correction of SAC's log-likelihood).
#[inline]
pub fn log_one_minus_tanh_sq(u: f32) -> f32 {
    2.0 * (std::f32::consts::LN_2 - u - softplus(-2.0 * u))
}

/// Log-density of `a = tanh(u)`, `u = μ + σ ε`, summed over the action
/// dimensions: `Σ_i [−½ ε_i² − ln σ_i − ½ ln 2π − ln(1 − tanh² u_i)]`.
/// The scalar reference implementation of what the actor computes on the
/// tape.
pub fn squashed_gaussian_log_prob(mean: &[f32], log_std: &[f32], eps: &[f32]) -> f32 {
    let mut lp = 0.0;
    for i in 0..mean.len() {
        let u = mean[i] + log_std[i].exp() * eps[i];
        lp += -0.5 * eps[i] * eps[i] - log_std[i] - HALF_LN_2PI - log_one_minus_tanh_sq(u);
    }
    lp
}

/// The tanh-squashed Gaussian policy head, fused: for each row of `heads`
/// (`[rows, 2A]`, `A = act_dim`: the mean `μ` then the raw log-σ `l`) and noise `eps`
/// (`[rows, A]`), with `ls = clamp(l, lo, hi)`, `u = μ + e^{ls} ε`, writes
/// `a = tanh(u)` (`[rows, A]`) and
/// `logp = Σ_i [−½ ε_i² − ls_i − ½ ln 2π − ln(1 − tanh² u_i)]` (`[rows]`) —
/// [`squashed_gaussian_log_prob`] on every row. (The Gaussian term uses ε
/// itself: `(u − μ)/σ = ε` exactly in real arithmetic.)
pub fn squash_forward(
    heads: &[f32],
    eps: &[f32],
    act_dim: usize,
    lo: f32,
    hi: f32,
    a: &mut [f32],
    logp: &mut [f32],
) {
    let ad = act_dim;
    for r in 0..logp.len() {
        let (mu, ls) = heads[r * 2 * ad..(r + 1) * 2 * ad].split_at(ad);
        let e = &eps[r * ad..(r + 1) * ad];
        let out = &mut a[r * ad..(r + 1) * ad];
        let mut lp = 0.0;
        for i in 0..ad {
            let l = ls[i].clamp(lo, hi);
            let u = mu[i] + l.exp() * e[i];
            out[i] = u.tanh();
            lp += -0.5 * e[i] * e[i] - l - HALF_LN_2PI - log_one_minus_tanh_sq(u);
        }
        logp[r] = lp;
    }
}

/// The reverse of [`squash_forward`]: from the upstream gradients `ga`
/// (`∂L/∂a`, `[rows, A]`) and `gl` (`∂L/∂logp`, the same for every row),
/// writes `∂L/∂heads` (`[rows, 2A]`, `A = act_dim`) into `out`. With `u = μ + σ ε`:
/// `∂L/∂u = ga (1 − a²) + 2 gl a` (as `∂/∂u [−ln(1 − tanh² u)] = 2 tanh u`),
/// `∂L/∂μ = ∂L/∂u`, `∂L/∂l = ∂L/∂u · σ ε − gl` where `lo ≤ l ≤ hi`, else 0.
pub fn squash_backward(
    heads: &[f32],
    eps: &[f32],
    a: &[f32],
    ga: &[f32],
    gl: f32,
    act_dim: usize,
    lo: f32,
    hi: f32,
    out: &mut [f32],
) {
    let ad = act_dim;
    for r in 0..ga.len().checked_div(ad).unwrap_or(0) {
        let ls_l = &heads[r * 2 * ad + ad..(r + 1) * 2 * ad];
        let (dmu, dls) = out[r * 2 * ad..(r + 1) * 2 * ad].split_at_mut(ad);
        for i in 0..ad {
            let k = r * ad + i;
            let du = ga[k] * (1.0 - a[k] * a[k]) + 2.0 * gl * a[k];
            dmu[i] = du;
            let l = ls_l[i];
            dls[i] = if l >= lo && l <= hi {
                du * l.exp() * eps[k] - gl
            } else {
                0.0
            };
        }
    }
}

/// SAC's critic target for a batch:
/// `y_k = r_k + γ (1 − done_k) (min(q1_k, q2_k) − α log π_k)` with the target
/// critics' values `q1`, `q2` at `(s', ã')` and `log π(ã'|s')`. `done` is
/// the terminal flag only (truncations bootstrap).
pub fn sac_targets(
    rewards: &[f32],
    dones: &[f32],
    q1: &[f32],
    q2: &[f32],
    logp_next: &[f32],
    alpha: f32,
    gamma: f32,
    out: &mut [f32],
) {
    for k in 0..out.len() {
        let v = q1[k].min(q2[k]) - alpha * logp_next[k];
        out[k] = rewards[k] + gamma * (1.0 - dones[k]) * v;
    }
}

/// Clamp the soft targets `y` to `[−bound, bound]` when a bound is set
/// (`critic_target_bound` of both SACs) and return the largest target
/// before the clamp, so that the statistic shows what the bound caught.
pub(crate) fn bound_targets(y: &mut [f32], bound: Option<f32>) -> f32 {
    let target_max = y.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    if let Some(bound) = bound {
        y.iter_mut().for_each(|v| *v = v.clamp(-bound, bound));
    }
    target_max
}

/// Discrete SAC's critic target for a batch of `out.len()` rows and `n`
/// actions: `V_k = Σ_a p'_{ka} (min(q1_{ka}, q2_{ka}) − α log p'_{ka})`,
/// `y_k = r_k + γ (1 − done_k) V_k`.
pub fn discrete_sac_targets(
    rewards: &[f32],
    dones: &[f32],
    q1: &[f32],
    q2: &[f32],
    p_next: &[f32],
    logp_next: &[f32],
    n: usize,
    alpha: f32,
    gamma: f32,
    out: &mut [f32],
) {
    for k in 0..out.len() {
        let mut v = 0.0;
        for a in 0..n {
            let j = k * n + a;
            v += p_next[j] * (q1[j].min(q2[j]) - alpha * logp_next[j]);
        }
        out[k] = rewards[k] + gamma * (1.0 - dones[k]) * v;
    }
}

/// n-step returns over a rollout that may hold several episodes.
///
/// For each step `t` the return sums up to `n` discounted rewards, stopping
/// early at the end of an episode (`terminated` or `truncated`) or of the
/// rollout, and bootstraps with `γ^m V(s'_{t+m−1})` from `next_values`
/// unless the last included step is a true terminal. A truncated episode is
/// therefore bootstrapped from its true final observation.
pub fn n_step_returns(
    rewards: &[f32],
    terminated: &[bool],
    truncated: &[bool],
    next_values: &[f32],
    gamma: f32,
    n: usize,
    out: &mut [f32],
) {
    let len = rewards.len();
    assert!(
        terminated.len() == len
            && truncated.len() == len
            && next_values.len() == len
            && out.len() == len,
        "n_step_returns: length mismatch"
    );
    assert!(n >= 1, "n_step_returns: n must be >= 1");
    for t in 0..len {
        let mut g = 0.0f32;
        let mut disc = 1.0f32;
        let mut j = t;
        loop {
            g += disc * rewards[j];
            disc *= gamma;
            let end_episode = terminated[j] || truncated[j];
            if end_episode || j + 1 == len || j + 1 - t == n {
                if !terminated[j] {
                    g += disc * next_values[j];
                }
                break;
            }
            j += 1;
        }
        out[t] = g;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Standard normal CDF by Simpson integration of the density (f64).
    fn phi(x: f64) -> f64 {
        let lo = -12.0f64;
        if x <= lo {
            return 0.0;
        }
        let n = 20_000;
        let h = (x - lo) / n as f64;
        let pdf = |z: f64| (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt();
        let mut s = pdf(lo) + pdf(x);
        for k in 1..n {
            let z = lo + k as f64 * h;
            s += if k % 2 == 1 { 4.0 } else { 2.0 } * pdf(z);
        }
        s * h / 3.0
    }

    #[test]
    fn squashed_gaussian_log_prob_matches_numerical_density() {
        // Density of a = tanh(μ + σε) estimated as ΔP/Δa from the CDF of u.
        let cases = [
            (0.3f32, -0.5f32, 0.7f32),
            (-1.2, 0.4, -0.3),
            (2.0, -1.0, 1.5),
        ];
        for (mu, ls, eps) in cases {
            let sigma = f64::from(ls).exp();
            let u = f64::from(mu) + sigma * f64::from(eps);
            let a = u.tanh();
            let h = 1e-4 * (1.0 - a * a);
            let cdf = |aa: f64| phi((aa.atanh() - f64::from(mu)) / sigma);
            let density = (cdf(a + h) - cdf(a - h)) / (2.0 * h);
            let lp = squashed_gaussian_log_prob(&[mu], &[ls], &[eps]);
            assert!(
                (f64::from(lp) - density.ln()).abs() < 2e-3,
                "case {mu},{ls},{eps}: {lp} vs {}",
                density.ln()
            );
        }
        // Two independent dimensions add.
        let two = squashed_gaussian_log_prob(&[0.3, -1.2], &[-0.5, 0.4], &[0.7, -0.3]);
        let sum = squashed_gaussian_log_prob(&[0.3], &[-0.5], &[0.7])
            + squashed_gaussian_log_prob(&[-1.2], &[0.4], &[-0.3]);
        assert!((two - sum).abs() < 1e-5);
    }

    #[test]
    fn stable_tanh_correction_matches_naive_formula() {
        for u in [-3.0f32, -0.5, 0.0, 0.2, 1.7, 4.0] {
            let naive = (1.0 - u.tanh().powi(2)).ln();
            assert!((log_one_minus_tanh_sq(u) - naive).abs() < 1e-4, "u = {u}");
        }
        // Far in the tail the naive form is −inf, the stable one is finite.
        assert!(log_one_minus_tanh_sq(30.0).is_finite());
    }

    #[test]
    fn normal_samples_have_unit_moments() {
        let mut rng = eatc_core::rng_from_seed(1);
        let mut x = vec![0.0; 20_001];
        fill_standard_normal(&mut rng, &mut x);
        let n = x.len() as f32;
        let mean = x.iter().sum::<f32>() / n;
        let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / n;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
            "{mean} {var}"
        );
    }

    #[test]
    fn fused_squash_matches_the_reference_and_finite_differences() {
        // 3 rows, 2 action dims; row 2's second log-σ is clamped.
        let heads = [
            0.3f32, -1.2, -0.5, 0.4, 1.5, 0.1, 0.2, -0.7, -0.4, 0.2, 0.1, 9.0,
        ];
        let eps = [0.7f32, -0.3, 0.2, 1.1, -1.4, 0.5];
        let (lo, hi) = (-20.0, 2.0);
        let mut a = [0.0f32; 6];
        let mut lp = [0.0f32; 3];
        squash_forward(&heads, &eps, 2, lo, hi, &mut a, &mut lp);
        for r in 0..3 {
            let h = &heads[r * 4..r * 4 + 4];
            let ls = [h[2].clamp(lo, hi), h[3].clamp(lo, hi)];
            let want = squashed_gaussian_log_prob(&h[..2], &ls, &eps[r * 2..r * 2 + 2]);
            assert!((lp[r] - want).abs() < 1e-5, "row {r}: {} vs {want}", lp[r]);
        }
        // L = Σ ga ⊙ a + gl Σ logp, in f64 by central differences.
        let ga = [0.5f32, -1.0, 0.25, 2.0, -0.3, 0.8];
        let gl = 0.7f32;
        let loss = |h: &[f32]| {
            let (mut a, mut lp) = ([0.0f32; 6], [0.0f32; 3]);
            squash_forward(h, &eps, 2, lo, hi, &mut a, &mut lp);
            let s: f64 = a.iter().zip(&ga).map(|(x, g)| f64::from(x * g)).sum();
            s + f64::from(gl) * lp.iter().map(|&v| f64::from(v)).sum::<f64>()
        };
        let mut d = [0.0f32; 12];
        squash_backward(&heads, &eps, &a, &ga, gl, 2, lo, hi, &mut d);
        assert_eq!(d[11], 0.0, "a clamped log-σ gets no gradient");
        for k in 0..11 {
            let step = 1e-3f32;
            let (mut p, mut m) = (heads, heads);
            p[k] += step;
            m[k] -= step;
            let num = (loss(&p) - loss(&m)) / (2.0 * f64::from(step));
            assert!(
                (f64::from(d[k]) - num).abs() < 2e-3 * (1.0 + num.abs()),
                "d heads[{k}]: {} vs {num}",
                d[k]
            );
        }
    }

    #[test]
    fn sac_targets_hand_computed_batch() {
        // Row 0 bootstraps from the smaller target critic minus the entropy
        // term; row 1 is a true terminal; row 2 was truncated (done = 0, so
        // it bootstraps like row 0).
        let r = [1.0, -2.0, 0.5];
        let done = [0.0, 1.0, 0.0];
        let q1 = [10.0, 5.0, -3.0];
        let q2 = [12.0, 4.0, -4.0];
        let lp = [-1.0, 0.3, 2.0];
        let mut y = [0.0; 3];
        sac_targets(&r, &done, &q1, &q2, &lp, 0.2, 0.9, &mut y);
        let want = [1.0 + 0.9 * (10.0 + 0.2), -2.0, 0.5 + 0.9 * (-4.0 - 0.4)];
        for (a, b) in y.iter().zip(want) {
            assert!((a - b).abs() < 1e-6, "{y:?} vs {want:?}");
        }
    }
    #[test]
    fn discrete_targets_hand_computed_batch() {
        // 2 rows, 2 actions.
        let r = [1.0, 3.0];
        let done = [0.0, 1.0];
        let q1 = [1.0, 4.0, 0.0, 0.0];
        let q2 = [2.0, 3.0, 0.0, 0.0];
        let p = [0.25, 0.75, 0.5, 0.5];
        let lp: Vec<f32> = p.iter().map(|v: &f32| v.ln()).collect();
        let mut y = [0.0; 2];
        discrete_sac_targets(&r, &done, &q1, &q2, &p, &lp, 2, 0.5, 0.99, &mut y);
        let v0 = 0.25 * (1.0 - 0.5 * 0.25f32.ln()) + 0.75 * (3.0 - 0.5 * 0.75f32.ln());
        assert!((y[0] - (1.0 + 0.99 * v0)).abs() < 1e-5);
        assert_eq!(y[1], 3.0);
    }

    #[test]
    fn n_step_returns_hand_computed() {
        // Two episodes: steps 0-2 end in a truncation, steps 3-4 end in a
        // terminal; rollout of 5, n = 2, γ = 0.5.
        let r = [1.0, 2.0, 3.0, 4.0, 5.0];
        let term = [false, false, false, false, true];
        let trunc = [false, false, true, false, false];
        let v = [10.0, 20.0, 30.0, 40.0, 50.0];
        let mut out = [0.0; 5];
        n_step_returns(&r, &term, &trunc, &v, 0.5, 2, &mut out);
        let want = [
            1.0 + 0.5 * 2.0 + 0.25 * 20.0, // two steps, bootstrap V(s'_1)
            2.0 + 0.5 * 3.0 + 0.25 * 30.0, // truncated at 2: bootstrap from final obs
            3.0 + 0.5 * 30.0,              // one step to the truncation
            4.0 + 0.5 * 5.0,               // terminal at 4: no bootstrap
            5.0,
        ];
        assert_eq!(out, want);
    }
}
