//! Differential-IK QP and position IK.

use eatc_arm::{Chain, DiffIk, DiffIkConfig, IkConfig, JointLimits, PositionIk};
use eatc_core::rng_from_seed;
use rand::Rng as _;

fn random_q(chain: &Chain, rng: &mut eatc_core::Rng) -> Vec<f64> {
    chain
        .limits()
        .iter()
        .map(|l| rng.random_range(l.lower..=l.upper))
        .collect()
}

/// Solve (JᵀJ + λI) x = Jᵀv by Gaussian elimination (reference for inactive limits).
fn damped_ls(jac: &[f64], v: [f64; 3], lam: f64, n: usize) -> Vec<f64> {
    let mut a = vec![vec![0.0; n + 1]; n];
    for i in 0..n {
        for j in 0..n {
            a[i][j] = (0..3).map(|r| jac[6 * i + r] * jac[6 * j + r]).sum::<f64>()
                + if i == j { lam } else { 0.0 };
        }
        a[i][n] = (0..3).map(|r| jac[6 * i + r] * v[r]).sum();
    }
    for c in 0..n {
        let p = (c..n)
            .max_by(|&x, &y| a[x][c].abs().total_cmp(&a[y][c].abs()))
            .unwrap();
        a.swap(c, p);
        for r in 0..n {
            if r != c {
                let f = a[r][c] / a[c][c];
                for k in c..=n {
                    a[r][k] -= f * a[c][k];
                }
            }
        }
    }
    (0..n).map(|i| a[i][n] / a[i][i]).collect()
}

#[test]
fn qp_matches_damped_least_squares_when_limits_are_inactive() {
    let chain = Chain::arm7();
    let n = chain.dof();
    let lam = 1e-2;
    let mut qp = DiffIk::new(
        n,
        DiffIkConfig {
            damping: lam,
            rest_weight: 0.0,
            ..DiffIkConfig::default()
        },
    )
    .unwrap();
    let wide: Vec<JointLimits> = chain
        .limits()
        .iter()
        .map(|_| JointLimits {
            lower: -100.0,
            upper: 100.0,
            velocity: 100.0,
        })
        .collect();
    let mut rng = rng_from_seed(5);
    let (mut frames, mut jac) = chain.buffers();
    let mut qdot = vec![0.0; n];
    for _ in 0..20 {
        let q = random_q(&chain, &mut rng);
        chain.forward(&q, &mut frames);
        chain.jacobian(&frames, &mut jac);
        let v = [
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.3..0.3),
        ];
        let info = qp.solve(&jac, v, &q, &q, &wide, 0.05, 0.0, &mut qdot);
        assert!(info.solved);
        let want = damped_ls(&jac, v, lam, n);
        for (a, b) in qdot.iter().zip(&want) {
            assert!(
                (a - b).abs() < 1e-5 * (1.0 + b.abs()),
                "{qdot:?} vs {want:?}"
            );
        }
    }
}

#[test]
fn qp_respects_velocity_and_position_limits() {
    let chain = Chain::arm7();
    let n = chain.dof();
    let mut qp = DiffIk::new(n, DiffIkConfig::default()).unwrap();
    let mut rng = rng_from_seed(6);
    let (mut frames, mut jac) = chain.buffers();
    let mut qdot = vec![0.0; n];
    let dt = 0.05;
    let rest = vec![0.0; n];
    for _ in 0..50 {
        // configurations near the limits and fast requested motions
        let mut q = random_q(&chain, &mut rng);
        let k = rng.random_range(0..n);
        q[k] = if rng.random_bool(0.5) {
            chain.limits()[k].lower + 1e-3
        } else {
            chain.limits()[k].upper - 1e-3
        };
        chain.forward(&q, &mut frames);
        chain.jacobian(&frames, &mut jac);
        let v = [
            rng.random_range(-5.0..5.0),
            rng.random_range(-5.0..5.0),
            rng.random_range(-5.0..5.0),
        ];
        let info = qp.solve(&jac, v, &q, &rest, chain.limits(), dt, 1e-3, &mut qdot);
        assert!(info.solved);
        for (j, l) in chain.limits().iter().enumerate() {
            assert!(
                qdot[j].abs() <= l.velocity + 1e-9,
                "joint {j} speed {}",
                qdot[j]
            );
            let next = q[j] + qdot[j] * dt;
            assert!(
                next >= l.lower - 1e-9 && next <= l.upper + 1e-9,
                "joint {j} leaves its limits: {next}"
            );
        }
    }
}

#[test]
fn position_ik_solves_99_percent_of_reachable_targets_to_1mm() {
    let chain = Chain::arm7();
    let mut ik = PositionIk::new(&chain, IkConfig::default()).unwrap();
    let mut rng = rng_from_seed(11);
    let trials = 200;
    let mut solved = 0;
    let mut seed = vec![0.0; 7];
    chain.mid_configuration(&mut seed);
    for _ in 0..trials {
        let q_true = random_q(&chain, &mut rng);
        let target = chain.tip_pose(&q_true).translation;
        let sol = ik.solve(&chain, target, &seed, &mut rng, |_| true);
        assert!(
            chain.within_limits(&sol.q, 1e-12),
            "solution outside the limits: {:?}",
            sol.q
        );
        let residual = (chain.tip_pose(&sol.q).translation - target).length();
        assert!((residual - sol.residual).abs() < 1e-9);
        if sol.converged && residual <= 1e-3 {
            solved += 1;
        }
    }
    assert!(solved * 100 >= trials * 99, "solved {solved}/{trials}");
}

#[test]
fn position_ik_reports_unreachable_targets() {
    let chain = Chain::arm7();
    let mut ik = PositionIk::new(
        &chain,
        IkConfig {
            attempts: 3,
            ..IkConfig::default()
        },
    )
    .unwrap();
    let mut rng = rng_from_seed(1);
    let seed = vec![0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.0];
    let sol = ik.solve(
        &chain,
        glam::DVec3::new(3.0, 0.0, 0.5),
        &seed,
        &mut rng,
        |_| true,
    );
    assert!(!sol.converged);
    assert!(sol.residual > 1.5);
    assert!(chain.within_limits(&sol.q, 1e-12));
}
