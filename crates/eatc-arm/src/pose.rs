//! A rigid transform in `f64` (glam), and its conversion to parry's `f32` pose.

use glam::{DQuat, DVec3};

/// A rigid transform: `x ↦ rotation * x + translation`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Iso {
    /// Unit quaternion.
    pub rotation: DQuat,
    /// Translation in metres.
    pub translation: DVec3,
}

impl Default for Iso {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Iso {
    /// The identity.
    pub const IDENTITY: Iso = Iso {
        rotation: DQuat::IDENTITY,
        translation: DVec3::ZERO,
    };

    /// From a URDF `origin`: translation `xyz` and fixed-axis roll/pitch/yaw
    /// (`R = Rz(yaw) · Ry(pitch) · Rx(roll)`).
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Iso {
        let rotation = DQuat::from_rotation_z(rpy[2])
            * DQuat::from_rotation_y(rpy[1])
            * DQuat::from_rotation_x(rpy[0]);
        Iso {
            rotation,
            translation: DVec3::from_array(xyz),
        }
    }

    /// A pure translation.
    pub fn from_translation(t: DVec3) -> Iso {
        Iso {
            rotation: DQuat::IDENTITY,
            translation: t,
        }
    }

    /// A pure rotation.
    pub fn from_rotation(r: DQuat) -> Iso {
        Iso {
            rotation: r,
            translation: DVec3::ZERO,
        }
    }

    /// `self ∘ rhs` (apply `rhs` first).
    #[inline]
    pub fn mul(&self, rhs: &Iso) -> Iso {
        Iso {
            rotation: (self.rotation * rhs.rotation).normalize(),
            translation: self.translation + self.rotation * rhs.translation,
        }
    }

    /// Transform a point.
    #[inline]
    pub fn transform_point(&self, p: DVec3) -> DVec3 {
        self.rotation * p + self.translation
    }

    /// The `f32` pose parry uses.
    #[inline]
    pub fn to_parry(&self) -> parry3d::math::Pose {
        parry3d::math::Pose::from_parts(self.translation.as_vec3(), self.rotation.as_quat())
    }
}
