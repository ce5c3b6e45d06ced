//! Forward kinematics and the geometric Jacobian (allocation-free: the caller
//! owns the buffers).

use crate::chain::{Chain, JointKind};
use crate::pose::Iso;
use glam::{DQuat, DVec3};

impl Chain {
    /// Pose of every link of the chain in the root frame for joint vector `q`:
    /// `frames[i]` is `links()[i]`'s frame (`frames[0]` is the identity).
    ///
    /// Panics if `q.len() != dof()` or `frames.len() != links().len()` (contract).
    pub fn forward(&self, q: &[f64], frames: &mut [Iso]) {
        assert_eq!(q.len(), self.dof(), "forward: q has the wrong length");
        assert_eq!(
            frames.len(),
            self.links().len(),
            "forward: frames has the wrong length"
        );
        frames[0] = Iso::IDENTITY;
        for (i, j) in self.joints().iter().enumerate() {
            let mut t = frames[i].mul(&j.origin);
            match (j.kind, j.dof) {
                (JointKind::Revolute | JointKind::Continuous, Some(d)) => {
                    t.rotation = (t.rotation * DQuat::from_axis_angle(j.axis, q[d])).normalize();
                }
                (JointKind::Prismatic, Some(d)) => {
                    t.translation += t.rotation * (j.axis * q[d]);
                }
                _ => {}
            }
            frames[i + 1] = t;
        }
    }

    /// Pose of the tip link (no buffer needed).
    pub fn tip_pose(&self, q: &[f64]) -> Iso {
        assert_eq!(q.len(), self.dof(), "tip_pose: q has the wrong length");
        let mut t = Iso::IDENTITY;
        for j in self.joints() {
            t = t.mul(&j.origin);
            match (j.kind, j.dof) {
                (JointKind::Revolute | JointKind::Continuous, Some(d)) => {
                    t.rotation = (t.rotation * DQuat::from_axis_angle(j.axis, q[d])).normalize();
                }
                (JointKind::Prismatic, Some(d)) => {
                    t.translation += t.rotation * (j.axis * q[d]);
                }
                _ => {}
            }
        }
        t
    }

    /// Geometric Jacobian of the tip origin from link frames computed by
    /// [`Chain::forward`]: `jac` is 6 × dof, column-major (`jac[6 d .. 6 d + 6]`
    /// = `[v_x, v_y, v_z, ω_x, ω_y, ω_z]` of degree of freedom `d`), in the root frame.
    pub fn jacobian(&self, frames: &[Iso], jac: &mut [f64]) {
        assert_eq!(
            frames.len(),
            self.links().len(),
            "jacobian: frames has the wrong length"
        );
        assert_eq!(
            jac.len(),
            6 * self.dof(),
            "jacobian: jac must hold 6 × dof values"
        );
        let tip = frames[frames.len() - 1].translation;
        for (d, &ji) in self.dof_joints().iter().enumerate() {
            let j = &self.joints()[ji];
            let child = &frames[ji + 1];
            // the axis is invariant under its own motion, so the child frame carries it
            let z: DVec3 = child.rotation * j.axis;
            let col = &mut jac[6 * d..6 * d + 6];
            match j.kind {
                JointKind::Prismatic => {
                    col[..3].copy_from_slice(&z.to_array());
                    col[3..].fill(0.0);
                }
                _ => {
                    let v = z.cross(tip - child.translation);
                    col[..3].copy_from_slice(&v.to_array());
                    col[3..].copy_from_slice(&z.to_array());
                }
            }
        }
    }

    /// Buffers sized for this chain: `(frames, jacobian)`.
    pub fn buffers(&self) -> (Vec<Iso>, Vec<f64>) {
        (
            vec![Iso::IDENTITY; self.links().len()],
            vec![0.0; 6 * self.dof()],
        )
    }
}
