//! Library side of `eatc arm fk` / `eatc arm ik`: load any serial-chain URDF and
//! answer with JSON text.

use crate::chain::{Chain, MeshPolicy};
use crate::ik::{IkConfig, PositionIk};
use crate::ArmError;
use eatc_core::rng_from_seed;
use glam::DVec3;
use std::path::Path;

/// Parse a joint vector: `[q1, q2, …]` or `q1,q2,…` (whitespace allowed).
pub fn parse_joints(text: &str) -> Result<Vec<f64>, ArmError> {
    let t = text.trim();
    let t = t
        .strip_prefix('[')
        .map(|s| s.strip_suffix(']').unwrap_or(s))
        .unwrap_or(t);
    let t = t.trim();
    if t.is_empty() {
        return Ok(Vec::new());
    }
    t.split(',')
        .map(|s| {
            let s = s.trim();
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| ArmError::Parse {
                    what: "joints",
                    text: text.to_string(),
                    reason: format!("`{s}` is not a finite number"),
                })
        })
        .collect()
}

/// Parse a target point `x,y,z` (or `[x, y, z]`), metres.
pub fn parse_target(text: &str) -> Result<[f64; 3], ArmError> {
    let v = parse_joints(text).map_err(|_| ArmError::Parse {
        what: "target",
        text: text.to_string(),
        reason: "expected three comma-separated finite numbers".into(),
    })?;
    <[f64; 3]>::try_from(v.as_slice()).map_err(|_| ArmError::Parse {
        what: "target",
        text: text.to_string(),
        reason: format!("expected 3 numbers, got {}", v.len()),
    })
}

/// Forward kinematics of the chain to `tip` (default: the last leaf link) as
/// JSON: `{"robot", "tip", "joints", "position": [x, y, z] (m), "quaternion": [x, y, z, w]}`.
pub fn fk_json(
    urdf_path: impl AsRef<Path>,
    tip: Option<&str>,
    joints: &[f64],
) -> Result<String, ArmError> {
    let chain = Chain::from_urdf_file(urdf_path, tip, MeshPolicy::Ignore)?;
    fk_json_chain(&chain, joints)
}

/// [`fk_json`] on a loaded chain.
pub fn fk_json_chain(chain: &Chain, joints: &[f64]) -> Result<String, ArmError> {
    chain.check_dof(joints)?;
    if let Some(v) = joints.iter().find(|v| !v.is_finite()) {
        return Err(ArmError::Parse {
            what: "joints",
            text: format!("{joints:?}"),
            reason: format!("{v} is not finite"),
        });
    }
    let pose = chain.tip_pose(joints);
    let q = pose.rotation;
    Ok(serde_json::json!({
        "robot": chain.robot_name(),
        "tip": chain.tip_name(),
        "joints": joints,
        "position": pose.translation.to_array(),
        "quaternion": [q.x, q.y, q.z, q.w],
    })
    .to_string())
}

/// Position IK of the chain's tip to `target` (seeded from the centre of the
/// joint ranges, random restarts from a fixed seed) as JSON: `{"robot", "tip",
/// "target", "joints", "position", "residual" (m), "converged", "iterations", "attempts"}`.
pub fn ik_json(
    urdf_path: impl AsRef<Path>,
    tip: Option<&str>,
    target: [f64; 3],
) -> Result<String, ArmError> {
    let chain = Chain::from_urdf_file(urdf_path, tip, MeshPolicy::Ignore)?;
    ik_json_chain(&chain, target)
}

/// [`ik_json`] on a loaded chain.
pub fn ik_json_chain(chain: &Chain, target: [f64; 3]) -> Result<String, ArmError> {
    if !target.iter().all(|v| v.is_finite()) {
        return Err(ArmError::Parse {
            what: "target",
            text: format!("{target:?}"),
            reason: "not finite".into(),
        });
    }
    if chain.dof() == 0 {
        return Err(ArmError::NoJoints {
            root: chain.links().first().cloned().unwrap_or_default(),
            tip: chain.tip_name().into(),
        });
    }
    let mut ik = PositionIk::new(
        chain,
        IkConfig {
            attempts: 50,
            max_iters: 100,
            ..IkConfig::default()
        },
    )?;
    let mut seed = vec![0.0; chain.dof()];
    chain.mid_configuration(&mut seed);
    let mut rng = rng_from_seed(0);
    let sol = ik.solve(chain, DVec3::from_array(target), &seed, &mut rng, |_| true);
    let pos = chain.tip_pose(&sol.q).translation.to_array();
    Ok(serde_json::json!({
        "robot": chain.robot_name(),
        "tip": chain.tip_name(),
        "target": target,
        "joints": sol.q,
        "position": pos,
        "residual": sol.residual,
        "converged": sol.converged,
        "iterations": sol.iterations,
        "attempts": sol.attempts,
    })
    .to_string())
}
