//! The URDF loader's errors name the offending element.

use eatc_arm::{ArmError, Chain, MeshPolicy};

fn load(urdf: &str, tip: Option<&str>) -> Result<Chain, ArmError> {
    Chain::from_urdf_str(urdf, tip, MeshPolicy::Error)
}

const JOINT: &str = r#"<origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/>"#;

fn joint(name: &str, parent: &str, child: &str) -> String {
    format!(
        r#"<joint name="{name}" type="revolute">{JOINT}<parent link="{parent}"/><child link="{child}"/></joint>"#
    )
}

#[test]
fn malformed_xml_is_an_error() {
    let err = load("<robot name=\"x\"><link name=\"a\"></robot>", None).unwrap_err();
    assert!(matches!(err, ArmError::MalformedUrdf { .. }), "{err}");
    let err = load("not xml at all", None).unwrap_err();
    assert!(matches!(err, ArmError::MalformedUrdf { .. }), "{err}");
    // a joint without its required <parent>
    let urdf = r#"<robot name="x"><link name="a"/><link name="b"/>
      <joint name="j" type="revolute"><child link="b"/></joint></robot>"#;
    let err = load(urdf, None).unwrap_err();
    assert!(matches!(err, ArmError::MalformedUrdf { .. }), "{err}");
}

#[test]
fn missing_parent_link_is_named() {
    let urdf = format!(
        r#"<robot name="x"><link name="a"/><link name="b"/>{}</robot>"#,
        joint("j1", "ghost", "b")
    );
    let err = load(&urdf, None).unwrap_err();
    match &err {
        ArmError::MissingParent { joint, parent } => {
            assert_eq!((joint.as_str(), parent.as_str()), ("j1", "ghost"))
        }
        other => panic!("wrong error {other}"),
    }
    assert!(err.to_string().contains("ghost") && err.to_string().contains("j1"));
}

#[test]
fn missing_child_link_is_named() {
    let urdf = format!(
        r#"<robot name="x"><link name="a"/>{}</robot>"#,
        joint("j1", "a", "nowhere")
    );
    assert!(
        matches!(load(&urdf, None).unwrap_err(), ArmError::MissingChild { child, .. } if child == "nowhere")
    );
}

#[test]
fn loops_are_detected() {
    // a cycle a -> b -> c -> a
    let urdf = format!(
        r#"<robot name="x"><link name="a"/><link name="b"/><link name="c"/>{}{}{}</robot>"#,
        joint("j1", "a", "b"),
        joint("j2", "b", "c"),
        joint("j3", "c", "a")
    );
    let err = load(&urdf, Some("c")).unwrap_err();
    assert!(matches!(err, ArmError::Loop { .. }), "{err}");
    let err = load(&urdf, None).unwrap_err();
    assert!(matches!(err, ArmError::Loop { .. }), "{err}");
    // a closed chain: link d has two parents
    let urdf = format!(
        r#"<robot name="x"><link name="a"/><link name="b"/><link name="c"/><link name="d"/>{}{}{}{}</robot>"#,
        joint("j1", "a", "b"),
        joint("j2", "a", "c"),
        joint("j3", "b", "d"),
        joint("j4", "c", "d")
    );
    let err = load(&urdf, None).unwrap_err();
    match &err {
        ArmError::Loop { link, detail } => {
            assert_eq!(link, "d");
            assert!(detail.contains("j3") && detail.contains("j4"), "{detail}");
        }
        other => panic!("wrong error {other}"),
    }
}

#[test]
fn unknown_tip_is_named() {
    let urdf = format!(
        r#"<robot name="x"><link name="a"/><link name="b"/>{}</robot>"#,
        joint("j1", "a", "b")
    );
    let err = load(&urdf, Some("hand")).unwrap_err();
    match &err {
        ArmError::UnknownTip { tip, available } => {
            assert_eq!(tip, "hand");
            assert!(available.contains('a') && available.contains('b'));
        }
        other => panic!("wrong error {other}"),
    }
    assert!(load(&urdf, Some("b")).is_ok());
}

#[test]
fn bad_values_and_types_are_named() {
    let urdf = r#"<robot name="x"><link name="a"/><link name="b"/>
      <joint name="j" type="revolute"><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 0"/>
      <limit lower="-1" upper="1" effort="1" velocity="1"/><parent link="a"/><child link="b"/></joint></robot>"#;
    assert!(
        matches!(load(urdf, None).unwrap_err(), ArmError::BadValue { field: "axis", name, .. } if name == "j")
    );
    let urdf = r#"<robot name="x"><link name="a"/><link name="b"/>
      <joint name="j" type="revolute"><axis xyz="0 0 1"/>
      <limit lower="1" upper="-1" effort="1" velocity="1"/><parent link="a"/><child link="b"/></joint></robot>"#;
    assert!(matches!(
        load(urdf, None).unwrap_err(),
        ArmError::BadValue {
            field: "limit lower/upper",
            ..
        }
    ));
    let urdf = r#"<robot name="x"><link name="a"/><link name="b"/>
      <joint name="free" type="floating"><parent link="a"/><child link="b"/></joint></robot>"#;
    assert!(
        matches!(load(urdf, None).unwrap_err(), ArmError::UnsupportedJoint { joint, .. } if joint == "free")
    );
    let urdf = format!(
        r#"<robot name="x"><link name="a"/><link name="a"/>{}</robot>"#,
        joint("j", "a", "a")
    );
    assert!(matches!(
        load(&urdf, None).unwrap_err(),
        ArmError::DuplicateName {
            element: "link",
            ..
        }
    ));
    let urdf = r#"<robot name="x"><link name="a"><collision><geometry><sphere radius="-1"/></geometry></collision></link></robot>"#;
    assert!(matches!(
        load(urdf, None).unwrap_err(),
        ArmError::BadValue {
            element: "link",
            ..
        }
    ));
}

#[test]
fn mesh_geometry_follows_the_policy() {
    let urdf = format!(
        r#"<robot name="x"><link name="a"/><link name="b"><collision><geometry><mesh filename="package://x/b.stl"/></geometry></collision>
        <collision><geometry><sphere radius="0.1"/></geometry></collision></link>{}</robot>"#,
        joint("j", "a", "b")
    );
    let err = Chain::from_urdf_str(&urdf, None, MeshPolicy::Error).unwrap_err();
    assert!(
        matches!(&err, ArmError::MeshCollision { link, filename } if link == "b" && filename.ends_with("b.stl")),
        "{err}"
    );
    let chain = Chain::from_urdf_str(&urdf, None, MeshPolicy::Ignore).unwrap();
    assert_eq!(chain.skipped_meshes().len(), 1);
    assert_eq!(chain.geometry().len(), 1);
}

#[test]
fn file_errors_name_the_file() {
    let err =
        Chain::from_urdf_file("/nonexistent/robot.urdf", None, MeshPolicy::Ignore).unwrap_err();
    assert!(err.to_string().contains("/nonexistent/robot.urdf"), "{err}");
    let dir = std::env::temp_dir().join(format!("eatc-arm-loader-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.urdf");
    std::fs::write(&path, "<robot").unwrap();
    let err = Chain::from_urdf_file(&path, None, MeshPolicy::Ignore).unwrap_err();
    assert!(
        matches!(err, ArmError::MalformedUrdf { origin: Some(ref p), .. } if p == &path),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_branched_or_disconnected_urdf_needs_a_named_tip() {
    // a branch: base -> arm -> hand, and base -> camera
    let branched = format!(
        r#"<robot name="r"><link name="base"/><link name="arm"/><link name="hand"/><link name="camera"/>
        {}{}{}</robot>"#,
        joint("j1", "base", "arm"),
        joint("j2", "arm", "hand"),
        joint("jc", "base", "camera")
    );
    // a second chain not connected to the first
    let disconnected = format!(
        r#"<robot name="r"><link name="base"/><link name="hand"/><link name="o1"/><link name="o2"/>
        {}{}</robot>"#,
        joint("j1", "base", "hand"),
        joint("jo", "o1", "o2")
    );
    for (urdf, tips) in [
        (&branched, ["hand", "camera"]),
        (&disconnected, ["hand", "o2"]),
    ] {
        let e = load(urdf, None).unwrap_err();
        assert!(matches!(e, ArmError::AmbiguousTip { count: 2, .. }), "{e}");
        let msg = e.to_string();
        for t in tips {
            assert!(
                msg.contains(&format!("`{t}`")) && msg.contains("--tip"),
                "{msg}"
            );
        }
        // naming the tip chooses the chain
        let c = load(urdf, Some("hand")).unwrap();
        assert_eq!(c.tip_name(), "hand");
    }
}

#[test]
fn deeply_nested_xml_is_an_error_not_a_stack_overflow() {
    let n = 20_000;
    let deep = format!(
        r#"<robot name="r"><link name="a"/>{}{}</robot>"#,
        "<x>".repeat(n),
        "</x>".repeat(n)
    );
    let e = load(&deep, None).unwrap_err();
    assert!(e.to_string().contains("nested"), "{e}");
    assert_eq!(
        eatc_arm::xml_depth("<a><b/><c x='>'><d></d></c><!-- <e> --></a>"),
        3
    );
}

#[test]
fn ik_on_a_chain_without_joints_says_so() {
    let dir = std::env::temp_dir().join(format!("eatc-arm-nojoint-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("rigid.urdf");
    std::fs::write(&path, r#"<robot name="rigid"><link name="only"/></robot>"#).unwrap();
    let e = eatc_arm::cli::ik_json(&path, None, [0.1, 0.0, 0.0]).unwrap_err();
    assert!(matches!(e, ArmError::NoJoints { .. }), "{e}");
    assert!(e.to_string().contains("no movable joint"), "{e}");
}
