//! `eatc arm fk` / `eatc arm ik` library functions.

use eatc_arm::cli::{fk_json, ik_json, parse_joints, parse_target};
use eatc_arm::ArmError;

fn arm7_path() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/arm7.urdf")
}

#[test]
fn fk_prints_position_and_quaternion() {
    let text = fk_json(arm7_path(), None, &[0.0; 7]).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["tip"], "panda_hand_tcp");
    let p: Vec<f64> = serde_json::from_value(v["position"].clone()).unwrap();
    assert!((p[0] - 0.088).abs() < 1e-9 && p[1].abs() < 1e-9 && (p[2] - 0.8226).abs() < 1e-9);
    let q: Vec<f64> = serde_json::from_value(v["quaternion"].clone()).unwrap();
    assert_eq!(q.len(), 4);
    assert!((q.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-9);
    // a named tip
    let text = fk_json(arm7_path(), Some("panda_link8"), &[0.0; 7]).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert!((v["position"][2].as_f64().unwrap() - 0.926).abs() < 1e-9);
    // errors
    assert!(matches!(
        fk_json(arm7_path(), None, &[0.0; 6]),
        Err(ArmError::DofMismatch {
            expected: 7,
            got: 6,
            ..
        })
    ));
    assert!(matches!(
        fk_json(arm7_path(), Some("nope"), &[0.0; 7]),
        Err(ArmError::UnknownTip { .. })
    ));
}

#[test]
fn ik_solves_a_reachable_target_of_any_chain() {
    let text = ik_json(arm7_path(), None, [0.45, 0.1, 0.4]).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert!(v["converged"].as_bool().unwrap());
    assert!(v["residual"].as_f64().unwrap() <= 1e-3);
    let q: Vec<f64> = serde_json::from_value(v["joints"].clone()).unwrap();
    let fk: serde_json::Value =
        serde_json::from_str(&fk_json(arm7_path(), None, &q).unwrap()).unwrap();
    let p: Vec<f64> = serde_json::from_value(fk["position"].clone()).unwrap();
    assert!(((p[0] - 0.45).powi(2) + (p[1] - 0.1).powi(2) + (p[2] - 0.4).powi(2)).sqrt() <= 1e-3);
    // a 2-link planar arm written here
    let dir = std::env::temp_dir().join(format!("eatc-arm-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("planar.urdf");
    std::fs::write(
        &path,
        r#"<robot name="planar"><link name="a"/><link name="b"/><link name="c"/><link name="t"/>
        <joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
          <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
        <joint name="j2" type="revolute"><origin xyz="0.5 0 0"/><parent link="b"/><child link="c"/><axis xyz="0 0 1"/>
          <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
        <joint name="jt" type="fixed"><origin xyz="0.3 0 0"/><parent link="c"/><child link="t"/></joint></robot>"#,
    )
    .unwrap();
    let v: serde_json::Value =
        serde_json::from_str(&ik_json(&path, None, [0.2, 0.6, 0.0]).unwrap()).unwrap();
    assert!(v["residual"].as_f64().unwrap() <= 1e-3, "{v}");
    let v: serde_json::Value =
        serde_json::from_str(&ik_json(&path, None, [2.0, 0.0, 0.0]).unwrap()).unwrap();
    assert!(!v["converged"].as_bool().unwrap());
    assert!((v["residual"].as_f64().unwrap() - 1.2).abs() < 1e-3, "{v}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn argument_parsing() {
    assert_eq!(
        parse_joints("[0.1, -2, 3e-1]").unwrap(),
        vec![0.1, -2.0, 0.3]
    );
    assert_eq!(parse_joints("1,2").unwrap(), vec![1.0, 2.0]);
    assert!(matches!(
        parse_joints("[1, x]"),
        Err(ArmError::Parse { what: "joints", .. })
    ));
    assert_eq!(parse_target("0.4,0,0.5").unwrap(), [0.4, 0.0, 0.5]);
    assert!(parse_target("1,2").is_err());
    assert!(parse_target("a,b,c").is_err());
}
