//! A serial kinematic chain loaded from a URDF (via `urdf-rs`): joints, limits and
//! primitive collision geometry from a root link to a tip link.

use crate::pose::Iso;
use crate::ArmError;
use glam::DVec3;
use std::collections::HashMap;
use std::path::Path;

/// Velocity limit used when a URDF joint gives none (or a non-positive one):
/// 2 rad/s (or m/s for prismatic joints).
pub const DEFAULT_VELOCITY_LIMIT: f64 = 2.0;

/// The deepest element nesting a URDF may have before it is parsed (a
/// URDF's deepest path, robot → link → collision → geometry → box, is 5).
pub const MAX_XML_DEPTH: usize = 64;

/// The deepest element nesting of an XML text, by a scan of its tags
/// (comments, processing instructions, declarations and CDATA skipped;
/// quoted attribute values may hold `>`). Malformed text gives some number;
/// the parser reports the error itself.
pub fn xml_depth(text: &str) -> usize {
    let b = text.as_bytes();
    let (mut i, mut depth, mut max) = (0usize, 0usize, 0usize);
    let skip_to = |from: usize, end: &[u8]| -> usize {
        b[from..]
            .windows(end.len())
            .position(|w| w == end)
            .map_or(b.len(), |p| from + p + end.len())
    };
    while i < b.len() {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &b[i..];
        if rest.starts_with(b"<!--") {
            i = skip_to(i + 4, b"-->");
        } else if rest.starts_with(b"<![CDATA[") {
            i = skip_to(i + 9, b"]]>");
        } else if rest.starts_with(b"<?") {
            i = skip_to(i + 2, b"?>");
        } else if rest.starts_with(b"<!") {
            i = skip_to(i + 2, b">");
        } else if rest.starts_with(b"</") {
            depth = depth.saturating_sub(1);
            i = skip_to(i + 2, b">");
        } else {
            // an opening tag: find its end outside quotes
            let mut j = i + 1;
            let mut quote = None;
            while j < b.len() {
                match (quote, b[j]) {
                    (None, q @ (b'"' | b'\'')) => quote = Some(q),
                    (Some(q), c) if c == q => quote = None,
                    (None, b'>') => break,
                    _ => {}
                }
                j += 1;
            }
            let self_closing = j > i + 1 && j < b.len() && b[j - 1] == b'/';
            if !self_closing {
                depth += 1;
                max = max.max(depth);
            }
            i = j + 1;
        }
    }
    max
}

/// What to do with `<mesh>` collision elements (meshes are not loaded).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum MeshPolicy {
    /// Skip the element (logged with `tracing::warn` and listed by
    /// [`Chain::skipped_meshes`]): the link then collides through its other
    /// elements only. Kinematics are unaffected.
    #[default]
    Ignore,
    /// Fail with [`ArmError::MeshCollision`].
    Error,
}

/// The type of a joint on the chain.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about `axis`, within limits.
    Revolute,
    /// Rotation about `axis`, unlimited.
    Continuous,
    /// Translation along `axis`, within limits.
    Prismatic,
    /// Rigid.
    Fixed,
}

/// One joint of the chain (between `links[i]` and `links[i + 1]`).
#[derive(Debug, Clone, PartialEq)]
pub struct ChainJoint {
    /// URDF name.
    pub name: String,
    /// Type.
    pub kind: JointKind,
    /// `origin`: the child frame at zero joint value, in the parent frame.
    pub origin: Iso,
    /// Unit axis in the child frame (zero for fixed joints).
    pub axis: DVec3,
    /// Index into the joint vector `q` (moving joints only).
    pub dof: Option<usize>,
}

/// Position and velocity limits of one degree of freedom.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lower position bound (rad or m; `-inf` for continuous joints).
    pub lower: f64,
    /// Upper position bound (`+inf` for continuous joints).
    pub upper: f64,
    /// Speed bound (> 0).
    pub velocity: f64,
}

impl JointLimits {
    /// Finite sampling range: the limits, or `[-π, π]` for unlimited joints.
    pub fn sample_range(&self) -> (f64, f64) {
        let lo = if self.lower.is_finite() {
            self.lower
        } else {
            -std::f64::consts::PI
        };
        let hi = if self.upper.is_finite() {
            self.upper
        } else {
            std::f64::consts::PI
        };
        (lo, hi)
    }
}

/// A primitive collision shape (URDF conventions: cylinders and capsules along
/// their local z axis, sizes in metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ShapeSpec {
    /// Box with these half extents.
    Box {
        /// Half extents.
        half: [f64; 3],
    },
    /// Cylinder along z.
    Cylinder {
        /// Radius.
        radius: f64,
        /// Full length.
        length: f64,
    },
    /// Capsule along z (`length` between the cap centres).
    Capsule {
        /// Radius.
        radius: f64,
        /// Length of the axis segment.
        length: f64,
    },
    /// Sphere.
    Sphere {
        /// Radius.
        radius: f64,
    },
}

impl ShapeSpec {
    /// Radius of a sphere about the element origin enclosing the shape.
    pub fn bounding_radius(&self) -> f64 {
        match *self {
            ShapeSpec::Box { half } => DVec3::from_array(half).length(),
            ShapeSpec::Cylinder { radius, length } => radius.hypot(0.5 * length),
            ShapeSpec::Capsule { radius, length } => 0.5 * length + radius,
            ShapeSpec::Sphere { radius } => radius,
        }
    }
}

/// A collision element attached to a chain link.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkGeometry {
    /// Index of the link in [`Chain::links`].
    pub link: usize,
    /// Element origin in the link frame.
    pub origin: Iso,
    /// The shape.
    pub shape: ShapeSpec,
}

/// A serial chain from a root link to a tip link.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    robot: String,
    links: Vec<String>,
    joints: Vec<ChainJoint>,
    limits: Vec<JointLimits>,
    dof_joint: Vec<usize>,
    geometry: Vec<LinkGeometry>,
    skipped_meshes: Vec<(String, String)>,
}

fn finite3(v: [f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn fmt3(v: [f64; 3]) -> String {
    format!("[{}, {}, {}]", v[0], v[1], v[2])
}

impl Chain {
    /// Load the chain ending at `tip` (default: the last leaf link of the file)
    /// from a URDF file.
    pub fn from_urdf_file(
        path: impl AsRef<Path>,
        tip: Option<&str>,
        meshes: MeshPolicy,
    ) -> Result<Chain, ArmError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ArmError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, tip, meshes, Some(path))
    }

    /// Load the chain ending at `tip` (default: the last leaf link) from URDF text.
    pub fn from_urdf_str(
        text: &str,
        tip: Option<&str>,
        meshes: MeshPolicy,
    ) -> Result<Chain, ArmError> {
        Self::parse(text, tip, meshes, None)
    }

    /// The bundled 7-DoF arm (`crates/eatc-arm/assets/arm7.urdf`, Franka Emika Panda
    /// kinematics), tip = tool centre point.
    pub fn arm7() -> Chain {
        Self::from_urdf_str(crate::ARM7_URDF, None, MeshPolicy::Error)
            .expect("the bundled arm7.urdf is valid (tested)")
    }

    fn parse(
        text: &str,
        tip: Option<&str>,
        meshes: MeshPolicy,
        origin: Option<&Path>,
    ) -> Result<Chain, ArmError> {
        // the XML parser recurses per nesting level: a deep document would
        // overflow the stack instead of being reported
        let depth = xml_depth(text);
        if depth > MAX_XML_DEPTH {
            return Err(ArmError::MalformedUrdf {
                origin: origin.map(Path::to_path_buf),
                message: format!(
                    "elements nested {depth} deep (at most {MAX_XML_DEPTH}; a URDF needs about 4)"
                ),
            });
        }
        let robot = urdf_rs::read_from_string(text).map_err(|e| ArmError::MalformedUrdf {
            origin: origin.map(Path::to_path_buf),
            message: e.to_string(),
        })?;
        if robot.links.is_empty() {
            return Err(ArmError::NoLinks { robot: robot.name });
        }
        let mut link_index: HashMap<&str, usize> = HashMap::new();
        for (i, l) in robot.links.iter().enumerate() {
            if link_index.insert(l.name.as_str(), i).is_some() {
                return Err(ArmError::DuplicateName {
                    element: "link",
                    name: l.name.clone(),
                });
            }
        }
        let mut joint_names: HashMap<&str, ()> = HashMap::new();
        // parent joint of every link, and whether a link has children
        let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
        let mut has_child = vec![false; robot.links.len()];
        for (j, joint) in robot.joints.iter().enumerate() {
            if joint_names.insert(joint.name.as_str(), ()).is_some() {
                return Err(ArmError::DuplicateName {
                    element: "joint",
                    name: joint.name.clone(),
                });
            }
            let p = *link_index.get(joint.parent.link.as_str()).ok_or_else(|| {
                ArmError::MissingParent {
                    joint: joint.name.clone(),
                    parent: joint.parent.link.clone(),
                }
            })?;
            let c = *link_index.get(joint.child.link.as_str()).ok_or_else(|| {
                ArmError::MissingChild {
                    joint: joint.name.clone(),
                    child: joint.child.link.clone(),
                }
            })?;
            if let Some(prev) = parent_joint[c] {
                return Err(ArmError::Loop {
                    link: joint.child.link.clone(),
                    detail: format!(
                        "it is the child of both joint `{}` and joint `{}`",
                        robot.joints[prev].name, joint.name
                    ),
                });
            }
            parent_joint[c] = Some(j);
            has_child[p] = true;
        }
        let tip_idx = match tip {
            Some(t) => *link_index.get(t).ok_or_else(|| ArmError::UnknownTip {
                tip: t.to_string(),
                available: robot
                    .links
                    .iter()
                    .map(|l| l.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })?,
            None => {
                let leaves: Vec<usize> =
                    (0..robot.links.len()).filter(|&i| !has_child[i]).collect();
                match leaves.as_slice() {
                    [i] => *i,
                    [] => {
                        return Err(ArmError::Loop {
                            link: robot.links[0].name.clone(),
                            detail: "every link has a child joint (a cycle)".into(),
                        })
                    }
                    many => {
                        return Err(ArmError::AmbiguousTip {
                            robot: robot.name.clone(),
                            count: many.len(),
                            candidates: many
                                .iter()
                                .map(|&i| format!("`{}`", robot.links[i].name))
                                .collect::<Vec<_>>()
                                .join(", "),
                        })
                    }
                }
            }
        };
        // walk up from the tip
        let mut rev_joints = Vec::new();
        let mut rev_links = vec![tip_idx];
        let mut seen = vec![false; robot.links.len()];
        seen[tip_idx] = true;
        let mut cur = tip_idx;
        while let Some(j) = parent_joint[cur] {
            let p = link_index[robot.joints[j].parent.link.as_str()];
            if seen[p] {
                return Err(ArmError::Loop {
                    link: robot.links[p].name.clone(),
                    detail: format!("joint `{}` closes a cycle", robot.joints[j].name),
                });
            }
            seen[p] = true;
            rev_joints.push(j);
            rev_links.push(p);
            cur = p;
        }
        rev_links.reverse();
        rev_joints.reverse();

        let mut joints = Vec::with_capacity(rev_joints.len());
        let mut limits = Vec::new();
        let mut dof_joint = Vec::new();
        for &j in &rev_joints {
            let uj = &robot.joints[j];
            let kind = match uj.joint_type {
                urdf_rs::JointType::Revolute => JointKind::Revolute,
                urdf_rs::JointType::Continuous => JointKind::Continuous,
                urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                urdf_rs::JointType::Fixed => JointKind::Fixed,
                ref other => {
                    return Err(ArmError::UnsupportedJoint {
                        joint: uj.name.clone(),
                        kind: format!("{other:?}").to_lowercase(),
                    })
                }
            };
            let (xyz, rpy) = (uj.origin.xyz.0, uj.origin.rpy.0);
            if !finite3(xyz) {
                return Err(bad_joint(&uj.name, "origin xyz", fmt3(xyz)));
            }
            if !finite3(rpy) {
                return Err(bad_joint(&uj.name, "origin rpy", fmt3(rpy)));
            }
            let mut axis = DVec3::ZERO;
            let mut dof = None;
            if kind != JointKind::Fixed {
                let a = DVec3::from_array(uj.axis.xyz.0);
                if !a.is_finite() || a.length() < 1e-9 {
                    return Err(bad_joint(&uj.name, "axis", fmt3(uj.axis.xyz.0)));
                }
                axis = a.normalize();
                let l = &uj.limit;
                let (lower, upper) = match kind {
                    JointKind::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
                    _ => (l.lower, l.upper),
                };
                if lower.is_nan() || upper.is_nan() || lower > upper {
                    return Err(bad_joint(
                        &uj.name,
                        "limit lower/upper",
                        format!("[{lower}, {upper}]"),
                    ));
                }
                let velocity = if l.velocity.is_finite() && l.velocity > 0.0 {
                    l.velocity
                } else {
                    DEFAULT_VELOCITY_LIMIT
                };
                dof = Some(limits.len());
                dof_joint.push(joints.len());
                limits.push(JointLimits {
                    lower,
                    upper,
                    velocity,
                });
            }
            joints.push(ChainJoint {
                name: uj.name.clone(),
                kind,
                origin: Iso::from_xyz_rpy(xyz, rpy),
                axis,
                dof,
            });
        }

        let mut geometry = Vec::new();
        let mut skipped_meshes = Vec::new();
        for (li, &l) in rev_links.iter().enumerate() {
            let link = &robot.links[l];
            for c in &link.collision {
                let bad = |field: &'static str, value: String| ArmError::BadValue {
                    element: "link",
                    name: link.name.clone(),
                    field,
                    value,
                };
                let pos = |v: f64| v.is_finite() && v > 0.0;
                let shape = match &c.geometry {
                    urdf_rs::Geometry::Box { size } => {
                        let s = size.0;
                        if !s.iter().all(|&v| pos(v)) {
                            return Err(bad("collision box size", fmt3(s)));
                        }
                        ShapeSpec::Box {
                            half: [0.5 * s[0], 0.5 * s[1], 0.5 * s[2]],
                        }
                    }
                    urdf_rs::Geometry::Cylinder { radius, length } => {
                        if !(pos(*radius) && pos(*length)) {
                            return Err(bad(
                                "collision cylinder radius/length",
                                format!("{radius}/{length}"),
                            ));
                        }
                        ShapeSpec::Cylinder {
                            radius: *radius,
                            length: *length,
                        }
                    }
                    urdf_rs::Geometry::Capsule { radius, length } => {
                        if !(pos(*radius) && length.is_finite() && *length >= 0.0) {
                            return Err(bad(
                                "collision capsule radius/length",
                                format!("{radius}/{length}"),
                            ));
                        }
                        ShapeSpec::Capsule {
                            radius: *radius,
                            length: *length,
                        }
                    }
                    urdf_rs::Geometry::Sphere { radius } => {
                        if !pos(*radius) {
                            return Err(bad("collision sphere radius", radius.to_string()));
                        }
                        ShapeSpec::Sphere { radius: *radius }
                    }
                    urdf_rs::Geometry::Mesh { filename, .. } => match meshes {
                        MeshPolicy::Error => {
                            return Err(ArmError::MeshCollision {
                                link: link.name.clone(),
                                filename: filename.clone(),
                            })
                        }
                        MeshPolicy::Ignore => {
                            tracing::warn!(link = %link.name, mesh = %filename, "mesh collision element skipped");
                            skipped_meshes.push((link.name.clone(), filename.clone()));
                            continue;
                        }
                    },
                };
                let (xyz, rpy) = (c.origin.xyz.0, c.origin.rpy.0);
                if !(finite3(xyz) && finite3(rpy)) {
                    return Err(bad(
                        "collision origin",
                        format!("xyz {} rpy {}", fmt3(xyz), fmt3(rpy)),
                    ));
                }
                geometry.push(LinkGeometry {
                    link: li,
                    origin: Iso::from_xyz_rpy(xyz, rpy),
                    shape,
                });
            }
        }
        Ok(Chain {
            robot: robot.name,
            links: rev_links
                .iter()
                .map(|&l| robot.links[l].name.clone())
                .collect(),
            joints,
            limits,
            dof_joint,
            geometry,
            skipped_meshes,
        })
    }

    /// Robot name from the URDF.
    pub fn robot_name(&self) -> &str {
        &self.robot
    }
    /// Link names from root to tip.
    pub fn links(&self) -> &[String] {
        &self.links
    }
    /// The tip link's name.
    pub fn tip_name(&self) -> &str {
        self.links.last().map(String::as_str).unwrap_or("")
    }
    /// Joints from root to tip (`joints()[i]` connects `links()[i]` to `links()[i + 1]`).
    pub fn joints(&self) -> &[ChainJoint] {
        &self.joints
    }
    /// Number of degrees of freedom (moving joints).
    pub fn dof(&self) -> usize {
        self.limits.len()
    }
    /// Limits per degree of freedom.
    pub fn limits(&self) -> &[JointLimits] {
        &self.limits
    }
    /// Index in [`Chain::joints`] of each degree of freedom.
    pub fn dof_joints(&self) -> &[usize] {
        &self.dof_joint
    }
    /// Collision elements of the chain's links.
    pub fn geometry(&self) -> &[LinkGeometry] {
        &self.geometry
    }
    /// `(link, mesh file)` of every mesh element skipped under [`MeshPolicy::Ignore`].
    pub fn skipped_meshes(&self) -> &[(String, String)] {
        &self.skipped_meshes
    }

    /// Check a joint vector's length.
    pub fn check_dof(&self, q: &[f64]) -> Result<(), ArmError> {
        if q.len() != self.dof() {
            return Err(ArmError::DofMismatch {
                chain: self.tip_name().to_string(),
                expected: self.dof(),
                got: q.len(),
            });
        }
        Ok(())
    }

    /// Whether `q` lies within the position limits (with tolerance `tol`).
    pub fn within_limits(&self, q: &[f64], tol: f64) -> bool {
        q.iter()
            .zip(&self.limits)
            .all(|(v, l)| *v >= l.lower - tol && *v <= l.upper + tol)
    }

    /// Clamp `q` into the position limits.
    pub fn clamp_to_limits(&self, q: &mut [f64]) {
        for (v, l) in q.iter_mut().zip(&self.limits) {
            *v = v.clamp(l.lower, l.upper);
        }
    }

    /// The centre of every joint range (0 for unlimited joints).
    pub fn mid_configuration(&self, out: &mut [f64]) {
        for (o, l) in out.iter_mut().zip(&self.limits) {
            let (lo, hi) = l.sample_range();
            *o = 0.5 * (lo + hi);
        }
    }
}

fn bad_joint(name: &str, field: &'static str, value: String) -> ArmError {
    ArmError::BadValue {
        element: "joint",
        name: name.to_string(),
        field,
        value,
    }
}
