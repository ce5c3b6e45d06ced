//! The rapier2d world: walls, box obstacles, the mobile base with its 4-joint
//! arm, and the round object. Top-down view of a table: no gravity; the object's
//! table friction is modelled by linear and angular damping.
//!
//! The base is a dynamic disc (rotation locked, holonomic) whose velocity is
//! commanded every physics step; it collides with walls, obstacles and the
//! object. The arm's joints are ideal position servos: the joint angles follow
//! their targets exactly (velocity-limited by the action scale), and the four
//! capsule links are kinematic bodies placed by forward kinematics from the
//! base every physics step, so they push the object with the servos' full
//! authority. Arm–obstacle and arm–wall contact is enforced geometrically by
//! [`arm_clearance`]: a commanded motion that would bring a link into an
//! obstacle or wall stalls (see `env.rs`). (Rapier's impulse-joint motors on a
//! 4-link chain of light links proved too soft here: the chain wobbled by
//! ±0.3 rad around its targets whatever the gains.)

use crate::geometry::HALF_MAP;
use crate::geometry::{
    half_extents, point_box_distance, segment_box_distance, wall_clearance, Theta,
};
use rapier2d::prelude::*;
use std::f32::consts::PI;

/// Radius of the round mobile base (m).
pub const BASE_RADIUS: f32 = 0.03;
/// Number of arm links / revolute joints.
pub const N_JOINTS: usize = 4;
/// Length of one arm link (m); the arm reaches `N_JOINTS · LINK_LENGTH` from
/// the base centre.
pub const LINK_LENGTH: f32 = 0.03;
/// Radius of the capsule-shaped links (m).
pub const LINK_RADIUS: f32 = 0.005;
/// Radius of the pushable object (m).
pub const OBJECT_RADIUS: f32 = 0.025;
/// Joint limits (rad) of joints 1–3; joint 0 (the shoulder, relative to the
/// non-rotating base) turns freely, its angle wrapped into (−π, π].
pub const JOINT_LIMITS: [[f32; 2]; N_JOINTS] = [[-PI, PI], [-2.5, 2.5], [-2.5, 2.5], [-2.5, 2.5]];
/// Joint configuration of every task's start: the arm stretched out along +y.
pub const START_JOINTS: [f32; N_JOINTS] = [std::f32::consts::FRAC_PI_2, 0.0, 0.0, 0.0];
/// Reach of the arm from the base centre, including the link radius (m).
pub const REACH: f32 = N_JOINTS as f32 * LINK_LENGTH + LINK_RADIUS;

const BASE_MASS: f32 = 1.0;
const OBJECT_MASS: f32 = 0.1;
/// Table friction of the object as linear damping (1/s): after a push at the
/// full base speed (0.05 m/s) it coasts ≈ 1.25 cm once contact is lost.
const OBJECT_LINEAR_DAMPING: f32 = 4.0;
const OBJECT_ANGULAR_DAMPING: f32 = 4.0;
const WALL_THICKNESS: f32 = 0.05;

const ROBOT: Group = Group::GROUP_1;
const OBJECT: Group = Group::GROUP_2;
const STATIC: Group = Group::GROUP_3;

/// Every rapier structure that carries simulation state. All are `Clone`;
/// cloning this is a complete, bit-exact snapshot (the pipeline holds only
/// scratch buffers; rapier's own `snapshot_roundtrip` test relies on the same
/// split).
#[derive(Clone)]
pub(crate) struct Sets {
    pub bodies: RigidBodySet,
    pub colliders: ColliderSet,
    pub impulse_joints: ImpulseJointSet,
    pub multibody_joints: MultibodyJointSet,
    pub soft_bodies: SoftBodySet,
    pub islands: IslandManager,
    pub broad_phase: BroadPhaseBvh,
    pub narrow_phase: NarrowPhase,
    pub ccd_solver: CCDSolver,
}

/// Handles into [`Sets`]; stable across clones.
#[derive(Debug, Clone)]
pub(crate) struct Handles {
    pub base: RigidBodyHandle,
    pub links: [RigidBodyHandle; N_JOINTS],
    pub object: RigidBodyHandle,
    pub obstacles: Vec<ColliderHandle>,
}

/// Kinematic snapshot of the robot and object read from the bodies.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Kin {
    pub base: [f32; 2],
    pub base_vel: [f32; 2],
    /// Relative joint angles q_i.
    pub q: [f32; N_JOINTS],
    /// Relative joint velocities.
    pub qd: [f32; N_JOINTS],
    /// Absolute link angles.
    pub link_angle: [f32; N_JOINTS],
    pub ee: [f32; 2],
    pub object: [f32; 2],
    pub object_vel: [f32; 2],
}

/// The live simulation.
pub(crate) struct World {
    pub sets: Sets,
    pub handles: Handles,
    pub params: IntegrationParameters,
    pipeline: PhysicsPipeline,
}

fn groups(member: Group) -> InteractionGroups {
    let filter = match member {
        m if m == ROBOT => OBJECT | STATIC,
        m if m == OBJECT => ROBOT | STATIC,
        _ => ROBOT | OBJECT,
    };
    InteractionGroups::new(member, filter, InteractionTestMode::And)
}

/// Forward kinematics of the arm for base position `p` and relative joint
/// angles `q`: (absolute link angles, link origins, end effector).
pub fn arm_chain(
    p: [f32; 2],
    q: &[f32; N_JOINTS],
) -> ([f32; N_JOINTS], [[f32; 2]; N_JOINTS], [f32; 2]) {
    let mut angle = 0.0;
    let mut origin = p;
    let mut angles = [0.0; N_JOINTS];
    let mut origins = [[0.0; 2]; N_JOINTS];
    for i in 0..N_JOINTS {
        angle += q[i];
        angles[i] = angle;
        origins[i] = origin;
        origin = [
            origin[0] + LINK_LENGTH * angle.cos(),
            origin[1] + LINK_LENGTH * angle.sin(),
        ];
    }
    (angles, origins, origin)
}

/// Smallest clearance between the arm's link capsules (base at `p`, joints `q`)
/// and the walls and obstacles `theta` (negative: penetration). Obstacles out of
/// the arm's reach are skipped.
pub fn arm_clearance(p: [f32; 2], q: &[f32; N_JOINTS], theta: &[Theta]) -> f32 {
    let (_, origins, ee) = arm_chain(p, q);
    let mut c = f32::INFINITY;
    for i in 0..N_JOINTS {
        let b = if i + 1 < N_JOINTS { origins[i + 1] } else { ee };
        c = c.min(wall_clearance(b, LINK_RADIUS));
        for t in theta {
            if point_box_distance(p, t) < REACH + 0.01 {
                c = c.min(segment_box_distance(origins[i], b, t) - LINK_RADIUS);
            }
        }
    }
    c
}

/// Wrap an angle into (−π, π].
pub fn wrap(a: f32) -> f32 {
    let tau = std::f32::consts::TAU;
    let mut a = a % tau;
    if a > PI {
        a -= tau;
    } else if a <= -PI {
        a += tau;
    }
    a
}

fn link_pose(origin: [f32; 2], angle: f32) -> Pose {
    Pose::from_parts(Vector::new(origin[0], origin[1]), Rotation::new(angle))
}

impl World {
    /// Build the world with `n_obstacles` obstacle colliders (all placed at the
    /// origin with minimal size until [`World::set_obstacle`]).
    pub fn new(n_obstacles: usize, dt: f32, solver_iterations: usize) -> Self {
        let mut bodies = RigidBodySet::new();
        let mut colliders = ColliderSet::new();

        // walls: four fixed boxes just outside the map
        let h = HALF_MAP + WALL_THICKNESS;
        let t = 0.5 * WALL_THICKNESS;
        for (c, hx, hy) in [
            ([-(HALF_MAP + t), 0.0], t, h),
            ([HALF_MAP + t, 0.0], t, h),
            ([0.0, -(HALF_MAP + t)], h, t),
            ([0.0, HALF_MAP + t], h, t),
        ] {
            colliders.insert(
                ColliderBuilder::cuboid(hx, hy)
                    .translation(Vector::new(c[0], c[1]))
                    .collision_groups(groups(STATIC))
                    .friction(0.3),
            );
        }
        let obstacles = (0..n_obstacles)
            .map(|_| {
                colliders.insert(
                    ColliderBuilder::cuboid(0.01, 0.01)
                        .collision_groups(groups(STATIC))
                        .friction(0.3),
                )
            })
            .collect();

        let base = bodies.insert(
            RigidBodyBuilder::dynamic()
                .lock_rotations()
                .can_sleep(false),
        );
        colliders.insert_with_parent(
            ColliderBuilder::ball(BASE_RADIUS)
                .mass(BASE_MASS)
                .friction(0.3)
                .collision_groups(groups(ROBOT)),
            base,
            &mut bodies,
        );
        let (angles, origins, _) = arm_chain([0.0, 0.0], &START_JOINTS);
        let mut links = [base; N_JOINTS];
        for i in 0..N_JOINTS {
            let link = bodies.insert(
                RigidBodyBuilder::kinematic_position_based()
                    .pose(link_pose(origins[i], angles[i]))
                    .can_sleep(false),
            );
            colliders.insert_with_parent(
                ColliderBuilder::capsule_from_endpoints(
                    Vector::new(0.0, 0.0),
                    Vector::new(LINK_LENGTH, 0.0),
                    LINK_RADIUS,
                )
                .friction(0.3)
                .collision_groups(groups(ROBOT)),
                link,
                &mut bodies,
            );
            links[i] = link;
        }
        let object = bodies.insert(
            RigidBodyBuilder::dynamic()
                .translation(Vector::new(0.0, -0.3))
                .linear_damping(OBJECT_LINEAR_DAMPING)
                .angular_damping(OBJECT_ANGULAR_DAMPING)
                .can_sleep(false),
        );
        colliders.insert_with_parent(
            ColliderBuilder::ball(OBJECT_RADIUS)
                .mass(OBJECT_MASS)
                .friction(0.3)
                .collision_groups(groups(OBJECT)),
            object,
            &mut bodies,
        );

        let params = IntegrationParameters {
            dt,
            num_solver_iterations: solver_iterations,
            // the scene is ~10 cm: scale rapier's tolerances (allowed penetration
            // 0.5 mm, prediction distance 2 mm)
            length_unit: 0.1,
            ..IntegrationParameters::default()
        };
        World {
            sets: Sets {
                bodies,
                colliders,
                impulse_joints: ImpulseJointSet::new(),
                multibody_joints: MultibodyJointSet::new(),
                soft_bodies: SoftBodySet::new(),
                islands: IslandManager::new(),
                broad_phase: BroadPhaseBvh::new(),
                narrow_phase: NarrowPhase::new(),
                ccd_solver: CCDSolver::new(),
            },
            handles: Handles {
                base,
                links,
                object,
                obstacles,
            },
            params,
            pipeline: PhysicsPipeline::new(),
        }
    }

    /// Move and resize obstacle `i` in the live world (no rebuild).
    pub fn set_obstacle(&mut self, i: usize, t: &Theta) {
        let h = half_extents(t);
        let co = &mut self.sets.colliders[self.handles.obstacles[i]];
        co.set_shape(SharedShape::cuboid(h[0], h[1]));
        co.set_translation(Vector::new(t[0], t[1]));
    }

    /// Teleport the robot (base at `p`, joints `q`, at rest) and the object (at
    /// `obj`, at rest).
    pub fn place(&mut self, p: [f32; 2], q: &[f32; N_JOINTS], obj: [f32; 2]) {
        let (angles, origins, _) = arm_chain(p, q);
        let b = &mut self.sets.bodies;
        let base = &mut b[self.handles.base];
        base.set_translation(Vector::new(p[0], p[1]), true);
        base.set_linvel(Vector::ZERO, true);
        for i in 0..N_JOINTS {
            let link = &mut b[self.handles.links[i]];
            link.set_position(link_pose(origins[i], angles[i]), true);
            link.set_next_kinematic_position(link_pose(origins[i], angles[i]));
        }
        let o = &mut b[self.handles.object];
        o.set_translation(Vector::new(obj[0], obj[1]), true);
        o.set_rotation(Rotation::new(0.0), true);
        o.set_linvel(Vector::ZERO, true);
        o.set_angvel(0.0, true);
    }

    /// Run `repeat` physics steps with the base velocity held at `v` while the
    /// joints move linearly from `q0` to `q1` (joint 0 along the short way).
    pub fn advance(
        &mut self,
        v: [f32; 2],
        q0: &[f32; N_JOINTS],
        q1: &[f32; N_JOINTS],
        repeat: usize,
    ) {
        let vv = Vector::new(v[0], v[1]);
        let dt = self.params.dt;
        let mut dq = [0.0; N_JOINTS];
        for i in 0..N_JOINTS {
            dq[i] = if i == 0 {
                wrap(q1[0] - q0[0])
            } else {
                q1[i] - q0[i]
            };
        }
        for s in 1..=repeat {
            let base = &mut self.sets.bodies[self.handles.base];
            base.set_linvel(vv, true);
            let t = base.translation();
            let p = [t.x + v[0] * dt, t.y + v[1] * dt];
            let f = s as f32 / repeat as f32;
            let mut q = [0.0; N_JOINTS];
            for i in 0..N_JOINTS {
                q[i] = q0[i] + f * dq[i];
            }
            let (angles, origins, _) = arm_chain(p, &q);
            for i in 0..N_JOINTS {
                self.sets.bodies[self.handles.links[i]]
                    .set_next_kinematic_position(link_pose(origins[i], angles[i]));
            }
            let s = &mut self.sets;
            self.pipeline.step(
                Vector::ZERO,
                &self.params,
                &mut s.islands,
                &mut s.broad_phase,
                &mut s.narrow_phase,
                &mut s.bodies,
                &mut s.colliders,
                &mut s.impulse_joints,
                &mut s.multibody_joints,
                &mut s.soft_bodies,
                &mut s.ccd_solver,
                &(),
                &(),
            );
        }
    }

    /// Read positions and velocities of the robot and object; the joint state
    /// is the servos' (`q`, `qd`).
    pub fn kin(&self, q: &[f32; N_JOINTS], qd: &[f32; N_JOINTS]) -> Kin {
        let b = &self.sets.bodies;
        let base = &b[self.handles.base];
        let (t, v) = (base.translation(), base.linvel());
        let o = &b[self.handles.object];
        let (ot, ov) = (o.translation(), o.linvel());
        let (angles, _, ee) = arm_chain([t.x, t.y], q);
        Kin {
            base: [t.x, t.y],
            base_vel: [v.x, v.y],
            q: *q,
            qd: *qd,
            link_angle: angles,
            ee,
            object: [ot.x, ot.y],
            object_vel: [ov.x, ov.y],
        }
    }

    /// The links' endpoints as simulated (for rendering).
    pub fn link_segments(&self) -> [[[f32; 2]; 2]; N_JOINTS] {
        let mut out = [[[0.0; 2]; 2]; N_JOINTS];
        for i in 0..N_JOINTS {
            let link = &self.sets.bodies[self.handles.links[i]];
            let p = link.translation();
            let a = link.rotation().angle();
            out[i] = [
                [p.x, p.y],
                [p.x + LINK_LENGTH * a.cos(), p.y + LINK_LENGTH * a.sin()],
            ];
        }
        out
    }
}
