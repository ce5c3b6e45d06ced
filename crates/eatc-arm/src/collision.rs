//! Collision checking with parry3d: the chain's primitive shapes against
//! axis-aligned cuboid obstacles, an optional floor, and non-adjacent link pairs
//! (self-collision).
//!
//! Bodies are the rigid segments of the chain (links joined by fixed joints are
//! one body). Two bodies are *adjacent* when no other body carrying geometry lies
//! between them along the chain; adjacent pairs are never checked (their shapes
//! meet at the joint by construction). Every query first compares bounding
//! spheres and runs parry's narrow phase only when they overlap (boolean test)
//! or when they could beat the current minimum distance (distance query), so the
//! reported minimum distance is exact.

use crate::chain::{Chain, ShapeSpec};
use crate::pose::Iso;
use glam::DVec3;
use parry3d::math::{Pose, Vector};
use parry3d::query;
use parry3d::shape::{Ball, Capsule, Cuboid, Cylinder, HalfSpace, Shape};

/// An axis-aligned box obstacle.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Obstacle {
    /// Centre in the root frame (m).
    pub center: [f64; 3],
    /// Half extents (m).
    pub half_extents: [f64; 3],
}

impl Obstacle {
    /// A cube of edge `size` centred at `center`.
    pub fn cube(center: [f64; 3], size: f64) -> Obstacle {
        Obstacle {
            center,
            half_extents: [0.5 * size; 3],
        }
    }
    fn radius(&self) -> f64 {
        DVec3::from_array(self.half_extents).length()
    }
}

/// What a collision query found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CollisionReport {
    /// Whether any checked pair touches or penetrates.
    pub colliding: bool,
    /// Minimum distance over all checked pairs (0 when colliding; `+inf` when
    /// nothing is checked).
    pub min_distance: f64,
    /// The pair that attains the minimum.
    pub closest: Option<CollisionPair>,
}

/// A pair of colliders.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CollisionPair {
    /// Chain link `link` (index in [`Chain::links`]) against obstacle `obstacle`.
    Obstacle {
        /// Link index.
        link: usize,
        /// Obstacle index.
        obstacle: usize,
    },
    /// Chain link against the floor.
    Floor {
        /// Link index.
        link: usize,
    },
    /// Two non-adjacent links.
    SelfCollision {
        /// First link index.
        a: usize,
        /// Second link index.
        b: usize,
    },
}

#[derive(Debug, Clone)]
enum ParryShape {
    Cuboid(Cuboid),
    Cylinder(Cylinder),
    Capsule(Capsule),
    Ball(Ball),
}

impl ParryShape {
    fn as_shape(&self) -> &dyn Shape {
        match self {
            ParryShape::Cuboid(s) => s,
            ParryShape::Cylinder(s) => s,
            ParryShape::Capsule(s) => s,
            ParryShape::Ball(s) => s,
        }
    }
}

#[derive(Debug, Clone)]
struct Element {
    link: usize,
    body: usize,
    /// Element frame in the link frame, including the URDF-z → parry-y axis
    /// change for cylinders.
    local: Iso,
    shape: ParryShape,
    radius: f64,
}

/// The collision model of a chain plus reusable scratch space; queries take
/// `&mut self` and allocate nothing.
#[derive(Debug, Clone)]
pub struct CollisionChecker {
    elements: Vec<Element>,
    self_pairs: Vec<(usize, usize)>,
    /// Links whose elements are not checked against the floor (the root body).
    floor_exempt_body: usize,
    floor_z: Option<f64>,
    floor: HalfSpace,
    poses: Vec<Pose>,
    centers: Vec<DVec3>,
    obstacle_shapes: Vec<(Pose, Cuboid, DVec3, f64)>,
}

impl CollisionChecker {
    /// Build the model of `chain`. `floor_z`: height of a floor plane checked
    /// against every body but the root body (`None`: no floor).
    pub fn new(chain: &Chain, floor_z: Option<f64>) -> CollisionChecker {
        // body index of each link: increments at every moving joint
        let mut body_of_link = vec![0usize; chain.links().len()];
        for (i, j) in chain.joints().iter().enumerate() {
            body_of_link[i + 1] = body_of_link[i] + usize::from(j.dof.is_some());
        }
        let mut elements = Vec::new();
        for g in chain.geometry() {
            let (shape, fix) = match g.shape {
                ShapeSpec::Box { half } => (
                    ParryShape::Cuboid(Cuboid::new(Vector::new(
                        half[0] as f32,
                        half[1] as f32,
                        half[2] as f32,
                    ))),
                    Iso::IDENTITY,
                ),
                // parry's cylinders point along y, URDF's along z: rotate y onto z
                ShapeSpec::Cylinder { radius, length } => (
                    ParryShape::Cylinder(Cylinder::new(0.5 * length as f32, radius as f32)),
                    Iso::from_rotation(glam::DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2)),
                ),
                ShapeSpec::Capsule { radius, length } => (
                    ParryShape::Capsule(Capsule::new_z(0.5 * length as f32, radius as f32)),
                    Iso::IDENTITY,
                ),
                ShapeSpec::Sphere { radius } => {
                    (ParryShape::Ball(Ball::new(radius as f32)), Iso::IDENTITY)
                }
            };
            elements.push(Element {
                link: g.link,
                body: body_of_link[g.link],
                local: g.origin.mul(&fix),
                shape,
                radius: g.shape.bounding_radius(),
            });
        }
        // rank bodies that carry geometry; adjacent ranks are not checked
        let mut bodies: Vec<usize> = elements.iter().map(|e| e.body).collect();
        bodies.sort_unstable();
        bodies.dedup();
        let rank = |b: usize| bodies.binary_search(&b).expect("body has geometry");
        let mut self_pairs = Vec::new();
        for a in 0..elements.len() {
            for b in a + 1..elements.len() {
                let (ra, rb) = (rank(elements[a].body), rank(elements[b].body));
                if ra.abs_diff(rb) >= 2 {
                    self_pairs.push((a, b));
                }
            }
        }
        let n = elements.len();
        CollisionChecker {
            elements,
            self_pairs,
            floor_exempt_body: 0,
            floor_z,
            floor: HalfSpace::new(Vector::Z),
            poses: vec![Pose::IDENTITY; n],
            centers: vec![DVec3::ZERO; n],
            obstacle_shapes: Vec::new(),
        }
    }

    /// Number of self-collision element pairs checked.
    pub fn self_pair_count(&self) -> usize {
        self.self_pairs.len()
    }

    /// Number of collision elements.
    pub fn element_count(&self) -> usize {
        self.elements.len()
    }

    /// The floor height, if any.
    pub fn floor_z(&self) -> Option<f64> {
        self.floor_z
    }

    fn prepare(&mut self, frames: &[Iso], obstacles: &[Obstacle]) {
        for (i, e) in self.elements.iter().enumerate() {
            let w = frames[e.link].mul(&e.local);
            self.poses[i] = w.to_parry();
            self.centers[i] = w.translation;
        }
        // reuses capacity: allocation-free once it has held this many obstacles
        self.obstacle_shapes.clear();
        for o in obstacles {
            let c = DVec3::from_array(o.center);
            let h = o.half_extents;
            self.obstacle_shapes.push((
                Pose::from_translation(c.as_vec3()),
                Cuboid::new(Vector::new(h[0] as f32, h[1] as f32, h[2] as f32)),
                c,
                o.radius(),
            ));
        }
    }

    fn floor_pose(z: f64) -> Pose {
        Pose::from_translation(Vector::new(0.0, 0.0, z as f32))
    }

    /// Whether the chain at link frames `frames` (from [`Chain::forward`])
    /// touches an obstacle, the floor or itself. Stops at the first contact.
    pub fn in_collision(&mut self, frames: &[Iso], obstacles: &[Obstacle]) -> bool {
        self.prepare(frames, obstacles);
        for (i, e) in self.elements.iter().enumerate() {
            for (op, oc, c, r) in &self.obstacle_shapes {
                if (self.centers[i] - *c).length() > e.radius + r {
                    continue;
                }
                if intersects(&self.poses[i], e.shape.as_shape(), op, oc) {
                    return true;
                }
            }
            if let Some(z) = self.floor_z {
                if e.body != self.floor_exempt_body
                    && self.centers[i].z - e.radius <= z
                    && intersects(
                        &self.poses[i],
                        e.shape.as_shape(),
                        &Self::floor_pose(z),
                        &self.floor,
                    )
                {
                    return true;
                }
            }
        }
        for &(a, b) in &self.self_pairs {
            let (ea, eb) = (&self.elements[a], &self.elements[b]);
            if (self.centers[a] - self.centers[b]).length() > ea.radius + eb.radius {
                continue;
            }
            if intersects(
                &self.poses[a],
                ea.shape.as_shape(),
                &self.poses[b],
                eb.shape.as_shape(),
            ) {
                return true;
            }
        }
        false
    }

    /// Full query: contact flag and exact minimum distance over all pairs
    /// (obstacles, floor, self).
    pub fn check(&mut self, frames: &[Iso], obstacles: &[Obstacle]) -> CollisionReport {
        self.prepare(frames, obstacles);
        let mut best = f64::INFINITY;
        let mut closest = None;
        for (i, e) in self.elements.iter().enumerate() {
            for (k, (op, oc, c, r)) in self.obstacle_shapes.iter().enumerate() {
                if (self.centers[i] - *c).length() - e.radius - r >= best {
                    continue;
                }
                let d = dist(&self.poses[i], e.shape.as_shape(), op, oc);
                if d < best {
                    best = d;
                    closest = Some(CollisionPair::Obstacle {
                        link: e.link,
                        obstacle: k,
                    });
                }
            }
            if let Some(z) = self.floor_z {
                if e.body != self.floor_exempt_body && self.centers[i].z - e.radius - z < best {
                    let d = dist(
                        &self.poses[i],
                        e.shape.as_shape(),
                        &Self::floor_pose(z),
                        &self.floor,
                    );
                    if d < best {
                        best = d;
                        closest = Some(CollisionPair::Floor { link: e.link });
                    }
                }
            }
        }
        for &(a, b) in &self.self_pairs {
            let (ea, eb) = (&self.elements[a], &self.elements[b]);
            if (self.centers[a] - self.centers[b]).length() - ea.radius - eb.radius >= best {
                continue;
            }
            let d = dist(
                &self.poses[a],
                ea.shape.as_shape(),
                &self.poses[b],
                eb.shape.as_shape(),
            );
            if d < best {
                best = d;
                closest = Some(CollisionPair::SelfCollision {
                    a: ea.link,
                    b: eb.link,
                });
            }
        }
        CollisionReport {
            colliding: best <= 0.0,
            min_distance: best.max(0.0),
            closest,
        }
    }
}

fn intersects(p1: &Pose, g1: &dyn Shape, p2: &Pose, g2: &dyn Shape) -> bool {
    // every pair of our primitive types is supported by parry's dispatcher
    query::intersection_test(p1, g1, p2, g2)
        .map(|r| r.intersecting)
        .unwrap_or(true)
}

fn dist(p1: &Pose, g1: &dyn Shape, p2: &Pose, g2: &dyn Shape) -> f64 {
    query::distance(p1, g1, p2, g2)
        .map(|r| f64::from(r.distance))
        .unwrap_or(0.0)
}
