//! FK against hand-computed poses, the Jacobian against finite differences.

use eatc_arm::{Chain, MeshPolicy};
use eatc_core::rng_from_seed;
use glam::{DQuat, DVec3};
use rand::Rng as _;

/// Two revolute joints about z, links of 0.5 m and 0.3 m along x, a tool link
/// 0.1 m further; the base is lifted by 0.2 m and the second joint's origin has
/// a non-zero yaw.
const PLANAR: &str = r#"
<robot name="planar2">
  <link name="base"/>
  <link name="upper"/>
  <link name="fore"/>
  <link name="tool"/>
  <joint name="shoulder" type="revolute">
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <parent link="base"/><child link="upper"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <joint name="elbow" type="revolute">
    <origin xyz="0.5 0 0" rpy="0 0 0.5"/>
    <parent link="upper"/><child link="fore"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
    <parent link="fore"/><child link="tool"/>
  </joint>
</robot>"#;

#[test]
fn planar_two_link_matches_hand_computation() {
    let chain = Chain::from_urdf_str(PLANAR, None, MeshPolicy::Error).unwrap();
    assert_eq!(chain.dof(), 2);
    assert_eq!(chain.tip_name(), "tool");
    for &(q1, q2) in &[(0.0, 0.0), (0.3, -0.7), (1.2, 0.4), (-2.0, 2.5)] {
        let p = chain.tip_pose(&[q1, q2]);
        // hand computation: θ1 = q1, θ2 = q1 + 0.5 + q2
        let t2 = q1 + 0.5 + q2;
        let want = DVec3::new(
            0.5 * q1.cos() + 0.3 * t2.cos(),
            0.5 * q1.sin() + 0.3 * t2.sin(),
            0.2,
        );
        assert!(
            (p.translation - want).length() < 1e-12,
            "q=({q1},{q2}): {:?} vs {want:?}",
            p.translation
        );
        let want_rot = DQuat::from_rotation_z(t2);
        assert!(p.rotation.dot(want_rot).abs() > 1.0 - 1e-12);
        // the per-link frames agree with the tip pose
        let (mut frames, _) = chain.buffers();
        chain.forward(&[q1, q2], &mut frames);
        assert!((frames[3].translation - want).length() < 1e-12);
        assert!(
            (frames[2].translation - DVec3::new(0.5 * q1.cos(), 0.5 * q1.sin(), 0.2)).length()
                < 1e-12
        );
    }
    // a named intermediate tip
    let fore = Chain::from_urdf_str(PLANAR, Some("fore"), MeshPolicy::Error).unwrap();
    let p = fore.tip_pose(&[0.0, 0.0]);
    assert!((p.translation - DVec3::new(0.5, 0.0, 0.2)).length() < 1e-12);
}

#[test]
fn prismatic_and_continuous_joints() {
    let urdf = r#"<robot name="pc">
      <link name="a"/><link name="b"/><link name="c"/>
      <joint name="slide" type="prismatic">
        <origin xyz="0 0 0" rpy="0 0 0"/><parent link="a"/><child link="b"/>
        <axis xyz="0 0 2"/><limit lower="0" upper="1" effort="1" velocity="0.5"/>
      </joint>
      <joint name="spin" type="continuous">
        <origin xyz="0.1 0 0" rpy="0 0 0"/><parent link="b"/><child link="c"/>
        <axis xyz="1 0 0"/>
      </joint>
    </robot>"#;
    let chain = Chain::from_urdf_str(urdf, None, MeshPolicy::Error).unwrap();
    assert_eq!(chain.dof(), 2);
    let l = chain.limits();
    assert_eq!((l[0].lower, l[0].upper, l[0].velocity), (0.0, 1.0, 0.5));
    assert!(l[1].lower.is_infinite() && l[1].upper.is_infinite());
    assert_eq!(l[1].velocity, eatc_arm::DEFAULT_VELOCITY_LIMIT);
    let p = chain.tip_pose(&[0.4, 1.0]);
    assert!((p.translation - DVec3::new(0.1, 0.0, 0.4)).length() < 1e-12);
    assert!(p.rotation.dot(DQuat::from_rotation_x(1.0)).abs() > 1.0 - 1e-12);
}

#[test]
fn arm7_chosen_configurations() {
    let chain = Chain::arm7();
    assert_eq!(chain.dof(), 7);
    assert_eq!(chain.tip_name(), "panda_hand_tcp");
    // all zeros: joint frames stacked straight up, the hand folded back down
    // (hand-computed from the DH parameters in the URDF comment)
    let p = chain.tip_pose(&[0.0; 7]);
    assert!(
        (p.translation - DVec3::new(0.088, 0.0, 0.333 + 0.316 + 0.384 - 0.107 - 0.1034)).length()
            < 1e-9
    );
    // R = Rx(π) · Rz(−π/4)  →  quaternion (cos π/8, sin π/8, 0, 0)
    let c = std::f64::consts::FRAC_PI_8;
    let want = DQuat::from_xyzw(c.cos(), c.sin(), 0.0, 0.0);
    assert!(p.rotation.dot(want).abs() > 1.0 - 1e-9, "{:?}", p.rotation);
    // joint 1 rotates the whole arm about the base z axis
    let p1 = chain.tip_pose(&[std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert!((p1.translation - DVec3::new(0.0, 0.088, 0.8226)).length() < 1e-9);
    // the Panda "ready" pose: the flange 0.1034 m above the TCP at (0.307, 0, 0.487)
    let ready = [
        0.0,
        -std::f64::consts::FRAC_PI_4,
        0.0,
        -3.0 * std::f64::consts::FRAC_PI_4,
        0.0,
        std::f64::consts::FRAC_PI_2,
        std::f64::consts::FRAC_PI_4,
    ];
    let pr = chain.tip_pose(&ready).translation;
    assert!(
        (pr - DVec3::new(0.3069, 0.0, 0.4866)).length() < 1e-3,
        "{pr:?}"
    );
    // elbow: only joint 4 bent by −π/2 moves the forearm to horizontal
    let mut q = [0.0; 7];
    q[3] = -std::f64::consts::FRAC_PI_2;
    let (mut frames, _) = chain.buffers();
    chain.forward(&q, &mut frames);
    let wrist = frames[5].translation; // panda_link5 origin
    assert!(
        (wrist - DVec3::new(0.0825 + 0.384, 0.0, 0.649 + 0.0825)).length() < 1e-9,
        "{wrist:?}"
    );
}

fn tip_pos(chain: &Chain, q: &[f64]) -> DVec3 {
    chain.tip_pose(q).translation
}

#[test]
fn jacobian_matches_finite_differences() {
    let chain = Chain::arm7();
    let n = chain.dof();
    let mut rng = rng_from_seed(3);
    let (mut frames, mut jac) = chain.buffers();
    for _ in 0..50 {
        let q: Vec<f64> = chain
            .limits()
            .iter()
            .map(|l| rng.random_range(l.lower..=l.upper))
            .collect();
        chain.forward(&q, &mut frames);
        chain.jacobian(&frames, &mut jac);
        let h = 1e-6;
        for d in 0..n {
            let mut qp = q.clone();
            let mut qm = q.clone();
            qp[d] += h;
            qm[d] -= h;
            let v = (tip_pos(&chain, &qp) - tip_pos(&chain, &qm)) / (2.0 * h);
            let rp = chain.tip_pose(&qp).rotation;
            let rm = chain.tip_pose(&qm).rotation;
            // angular velocity from the quaternion difference
            let dq = rp * rm.inverse();
            let (axis, angle) = dq.to_axis_angle();
            let w = axis * angle / (2.0 * h);
            let col = &jac[6 * d..6 * d + 6];
            let jv = DVec3::new(col[0], col[1], col[2]);
            let jw = DVec3::new(col[3], col[4], col[5]);
            assert!(
                (jv - v).length() < 1e-6,
                "linear column {d}: {jv:?} vs {v:?}"
            );
            assert!(
                (jw - w).length() < 1e-6,
                "angular column {d}: {jw:?} vs {w:?}"
            );
        }
    }
}

#[test]
fn jacobian_of_prismatic_joint_is_its_axis() {
    let urdf = r#"<robot name="p">
      <link name="a"/><link name="b"/><link name="c"/>
      <joint name="r" type="revolute"><origin xyz="0 0 0" rpy="0 0 0"/><parent link="a"/><child link="b"/>
        <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="s" type="prismatic"><origin xyz="0.2 0 0" rpy="0 0 0"/><parent link="b"/><child link="c"/>
        <axis xyz="1 0 0"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint>
    </robot>"#;
    let chain = Chain::from_urdf_str(urdf, None, MeshPolicy::Error).unwrap();
    let (mut frames, mut jac) = chain.buffers();
    chain.forward(&[std::f64::consts::FRAC_PI_2, 0.3], &mut frames);
    chain.jacobian(&frames, &mut jac);
    // revolute: z × (tip − origin) with tip at (0, 0.5, 0)
    let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12);
    assert!(
        close(&jac[0..6], &[-0.5, 0.0, 0.0, 0.0, 0.0, 1.0]),
        "{:?}",
        &jac[0..6]
    );
    assert!(
        close(&jac[6..12], &[0.0, 1.0, 0.0, 0.0, 0.0, 0.0]),
        "{:?}",
        &jac[6..12]
    );
}
