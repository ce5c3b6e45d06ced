//! Collision checks: a placed cube, self-collision, the floor.

use eatc_arm::{Chain, CollisionChecker, CollisionPair, Obstacle};

const READY: [f64; 7] = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];

#[test]
fn cube_on_the_hand_collides_and_far_cube_does_not() {
    let chain = Chain::arm7();
    let mut cc = CollisionChecker::new(&chain, Some(0.0));
    let (mut frames, _) = chain.buffers();
    chain.forward(&READY, &mut frames);
    let tip = frames.last().unwrap().translation;
    // free space around the ready pose
    let none = cc.check(&frames, &[]);
    assert!(!none.colliding, "{none:?}");
    assert!(!cc.in_collision(&frames, &[]));
    assert!(none.min_distance > 0.05, "{none:?}");
    // the hand points down, so a cube just above the tool centre point overlaps
    // the hand box (z ∈ [0.01, 0.09] m of the hand frame, i.e. it ends 13.4 mm above the TCP); one just below it does not
    let hit = [Obstacle::cube([tip.x, tip.y, tip.z + 0.02], 0.05)];
    let below = [Obstacle::cube([tip.x, tip.y, tip.z - 0.03], 0.05)];
    assert!(!cc.in_collision(&frames, &below));
    let r = cc.check(&frames, &below);
    assert!((r.min_distance - 0.0184).abs() < 1e-3, "{r:?}");
    assert!(cc.in_collision(&frames, &hit));
    let r = cc.check(&frames, &hit);
    assert!(r.colliding && r.min_distance == 0.0);
    assert!(matches!(
        r.closest,
        Some(CollisionPair::Obstacle { obstacle: 0, .. })
    ));
    // the same cube 0.3 m in front: free, at a positive distance
    let miss = [Obstacle::cube([tip.x + 0.35, tip.y, tip.z], 0.05)];
    assert!(!cc.in_collision(&frames, &miss));
    let r = cc.check(&frames, &miss);
    assert!(!r.colliding && r.min_distance > 0.1, "{r:?}");
    // a cube swallowing the upper arm
    let elbow = frames[4].translation;
    let arm = [Obstacle::cube(elbow.to_array(), 0.1)];
    assert!(cc.in_collision(&frames, &arm));
}

#[test]
fn distance_to_a_cube_is_exact_for_a_known_geometry() {
    // one link carrying a sphere of radius 0.1 at 0.5 m along x
    let urdf = r#"<robot name="s"><link name="a"/><link name="b">
        <collision><origin xyz="0.5 0 0" rpy="0 0 0"/><geometry><sphere radius="0.1"/></geometry></collision></link>
        <joint name="j" type="revolute"><origin xyz="0 0 1" rpy="0 0 0"/><parent link="a"/><child link="b"/>
        <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint></robot>"#;
    let chain = Chain::from_urdf_str(urdf, None, eatc_arm::MeshPolicy::Error).unwrap();
    let mut cc = CollisionChecker::new(&chain, None);
    let (mut frames, _) = chain.buffers();
    chain.forward(&[0.0], &mut frames);
    // sphere centre at (0.5, 0, 1); cube face at x = 0.8
    let cube = [Obstacle::cube([0.9, 0.0, 1.0], 0.2)];
    let r = cc.check(&frames, &cube);
    assert!((r.min_distance - 0.2).abs() < 1e-5, "{r:?}");
    // rotating the joint by π/2 moves the sphere to (0, 0.5, 1): distance to the cube grows
    chain.forward(&[std::f64::consts::FRAC_PI_2], &mut frames);
    let r2 = cc.check(&frames, &cube);
    let want = ((0.8f64 - 0.0).powi(2) + (0.5f64 - 0.1).powi(2)).sqrt() - 0.1;
    assert!((r2.min_distance - want).abs() < 1e-4, "{r2:?} vs {want}");
}

#[test]
fn folded_configuration_self_collides() {
    let chain = Chain::arm7();
    let mut cc = CollisionChecker::new(&chain, None);
    assert!(cc.self_pair_count() > 0);
    let (mut frames, _) = chain.buffers();
    // elbow fully folded (joint 4 at its lower limit) with the wrist turned back
    let folded = [0.0, 0.0, 0.0, -3.0718, 0.0, 0.2, 0.0];
    chain.forward(&folded, &mut frames);
    assert!(cc.in_collision(&frames, &[]));
    let r = cc.check(&frames, &[]);
    assert!(r.colliding);
    assert!(
        matches!(r.closest, Some(CollisionPair::SelfCollision { .. })),
        "{r:?}"
    );
    // the ready pose does not
    chain.forward(&READY, &mut frames);
    assert!(!cc.in_collision(&frames, &[]));
}

#[test]
fn floor_collision_skips_the_base() {
    let chain = Chain::arm7();
    let mut cc = CollisionChecker::new(&chain, Some(0.0));
    let (mut frames, _) = chain.buffers();
    // the base box touches the floor but is exempt
    chain.forward(&READY, &mut frames);
    assert!(!cc.in_collision(&frames, &[]));
    // shoulder bent forward to its limit, elbow stretched: the hand goes below z = 0
    let down = [0.0, 1.7628, 0.0, -0.0698, 0.0, 1.5, 0.0];
    chain.forward(&down, &mut frames);
    assert!(frames.last().unwrap().translation.z < 0.0);
    assert!(cc.in_collision(&frames, &[]));
    assert!(matches!(
        cc.check(&frames, &[]).closest,
        Some(CollisionPair::Floor { .. })
    ));
    let mut no_floor = CollisionChecker::new(&chain, None);
    assert!(!no_floor
        .check(&frames, &[])
        .closest
        .is_some_and(|p| matches!(p, CollisionPair::Floor { .. })));
}

#[test]
fn boolean_test_agrees_with_the_full_check() {
    use rand::Rng as _;
    let chain = Chain::arm7();
    let mut cc = CollisionChecker::new(&chain, Some(0.0));
    let (mut frames, _) = chain.buffers();
    let mut rng = eatc_core::rng_from_seed(9);
    let obstacles: Vec<Obstacle> = (0..5)
        .map(|_| {
            Obstacle::cube(
                [
                    rng.random_range(0.2..0.7),
                    rng.random_range(-0.4..0.4),
                    rng.random_range(0.1..0.7),
                ],
                0.12,
            )
        })
        .collect();
    let (mut hits, mut misses) = (0, 0);
    for _ in 0..400 {
        let q: Vec<f64> = chain
            .limits()
            .iter()
            .map(|l| rng.random_range(l.lower..=l.upper))
            .collect();
        chain.forward(&q, &mut frames);
        let b = cc.in_collision(&frames, &obstacles);
        let r = cc.check(&frames, &obstacles);
        assert_eq!(b, r.colliding, "q = {q:?}: {r:?}");
        if b {
            hits += 1;
        } else {
            misses += 1;
        }
    }
    assert!(hits > 20 && misses > 20, "{hits} / {misses}");
}
