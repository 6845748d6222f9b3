//! Building robot models: the three bundled arms, package:// resolution, URDF visual origins and the
//! errors for broken input.

use std::collections::HashMap;
use std::path::PathBuf;

use contact_core::model::{ModelError, ModelOptions, RobotModel};
use contact_core::{Kinematics, assets};

fn tmp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("contactid-model-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn bundled_arms_load_with_a_surface_per_moving_link() {
    for (path, n, tip) in [
        (assets::iiwa14_2k_urdf(), 7, "iiwa_link_ee"),
        (assets::panda_urdf(), 7, "panda_link8"),
        (assets::ur10e_urdf(), 6, "tool0"),
    ] {
        let model = RobotModel::from_urdf(&path, &ModelOptions::default()).unwrap();
        assert_eq!(model.n_joints(), n, "{path:?}");
        assert_eq!(model.tip_link(), tip);
        for k in 1..=n {
            let s = model
                .surface(k)
                .unwrap_or_else(|| panic!("{path:?} link {k} has no surface"));
            assert!(s.face_count() > 100);
        }
    }
}

#[test]
fn ur10e_visual_origin_is_applied() {
    // upper_arm_link's mesh is turned by rpy (π/2, 0, −π/2) and lifted 0.1762 m: in the link frame the arm
    // then reaches from the shoulder (x ≈ 0) to the elbow at x = −0.6127 (the elbow joint origin).
    let model = RobotModel::from_urdf(&assets::ur10e_urdf(), &ModelOptions::default()).unwrap();
    let (lo, hi) = model.surface(2).unwrap().aabb();
    assert!(lo.x < -0.65 && lo.x > -0.75, "{lo:?}");
    assert!(hi.x > 0.0 && hi.x < 0.15, "{hi:?}");
    let mut kin = Kinematics::new(&model);
    kin.update(&model, &[0.0; 6]);
    let elbow = kin.joint_origin(3);
    assert!((elbow - kin.link_pose(2) * nalgebra::Point3::new(-0.6127, 0.0, 0.0)).norm() < 1e-12);
}

#[test]
fn package_uris_resolve_through_the_given_map() {
    let xml = std::fs::read_to_string(assets::iiwa14_2k_urdf())
        .unwrap()
        .replace("meshes_2k/", "package://iiwa_description/meshes_2k/");
    let dir = tmp_dir("package");
    let options = ModelOptions {
        package_paths: HashMap::from([("iiwa_description".to_owned(), assets::dir().join("iiwa"))]),
        ..ModelOptions::default()
    };
    let model = RobotModel::from_urdf_str(&xml, &dir, &options).unwrap();
    assert_eq!(model.n_joints(), 7);
    match RobotModel::from_urdf_str(&xml, &dir, &ModelOptions::default()) {
        Err(ModelError::UnknownPackage { package, .. }) => assert_eq!(package, "iiwa_description"),
        other => panic!("expected UnknownPackage, got {other:?}"),
    }
}

#[test]
fn broken_input_gives_errors_not_panics() {
    let good = std::fs::read_to_string(assets::iiwa14_2k_urdf()).unwrap();
    let dir = assets::dir().join("iiwa");
    let cases = [
        ("truncated XML", good[..good.len() / 2].to_owned()),
        ("not XML", "this is not a robot".to_owned()),
        (
            "missing mesh",
            good.replace("meshes_2k/link_5.stl", "meshes_2k/nope.stl"),
        ),
        (
            "prismatic joint",
            good.replacen("type=\"revolute\"", "type=\"prismatic\"", 1),
        ),
        (
            "unknown parent",
            good.replacen("<parent link=\"iiwa_link_0\"", "<parent link=\"ghost\"", 1),
        ),
        (
            "a link with two parents",
            good.replace(
                "</robot>",
                r#"<joint name="again" type="fixed"><parent link="iiwa_link_0"/><child link="iiwa_link_3"/></joint></robot>"#,
            ),
        ),
        (
            "a cycle of fixed joints after the arm",
            good.replace(
                "</robot>",
                r#"<link name="a"/><joint name="to_a" type="fixed"><parent link="iiwa_link_ee"/><child link="a"/></joint>
  <joint name="back" type="fixed"><parent link="a"/><child link="iiwa_link_ee"/></joint></robot>"#,
            ),
        ),
    ];
    for (what, xml) in cases {
        let result = RobotModel::from_urdf_str(&xml, &dir, &ModelOptions::default());
        let err = result.expect_err(what);
        assert!(!err.to_string().is_empty(), "{what}");
    }
    assert!(matches!(
        RobotModel::from_urdf(&dir.join("absent.urdf"), &ModelOptions::default()),
        Err(ModelError::Io { .. })
    ));
    // A garbage mesh file.
    let tmp = tmp_dir("garbage");
    std::fs::write(
        tmp.join("bad.stl"),
        b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0",
    )
    .unwrap();
    let xml = good.replace(
        "meshes_2k/link_3.stl",
        &tmp.join("bad.stl").display().to_string(),
    );
    assert!(matches!(
        RobotModel::from_urdf_str(&xml, &dir, &ModelOptions::default()),
        Err(ModelError::Surface { .. })
    ));
}

#[test]
fn base_and_tip_are_selectable() {
    let options = ModelOptions {
        base_link: Some("iiwa_link_2".into()),
        tip_link: Some("iiwa_link_5".into()),
        ..ModelOptions::default()
    };
    let model = RobotModel::from_urdf(&assets::iiwa14_2k_urdf(), &options).unwrap();
    assert_eq!(model.n_joints(), 3);
    assert_eq!(
        model.link_names(),
        ["iiwa_link_3", "iiwa_link_4", "iiwa_link_5"]
    );
}

#[test]
fn fixed_joint_children_fold_their_meshes_into_the_moving_body() {
    // A tool hanging from the flange by a fixed joint 0.2 m further out: its mesh joins link 7's surface.
    let tool = r#"<link name="tool"><visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes_2k/link_6.stl"/></geometry></visual></link>
  <joint name="tool_joint" type="fixed"><parent link="iiwa_link_ee"/><child link="tool"/><origin xyz="0 0 0.2" rpy="0 0 0"/></joint>
</robot>"#;
    let plain = std::fs::read_to_string(assets::iiwa14_2k_urdf()).unwrap();
    let with_tool = plain.replace("</robot>", tool);
    let dir = assets::dir().join("iiwa");
    let a = RobotModel::from_urdf_str(&plain, &dir, &ModelOptions::default()).unwrap();
    let options = ModelOptions {
        tip_link: Some("tool".into()),
        ..ModelOptions::default()
    };
    let b = RobotModel::from_urdf_str(&with_tool, &dir, &options).unwrap();
    assert_eq!(b.n_joints(), 7);
    let (sa, sb) = (a.surface(7).unwrap(), b.surface(7).unwrap());
    let link6 = a.surface(6).unwrap();
    assert!(sb.face_count() >= sa.face_count() + link6.face_count() * 9 / 10);
    // The tool frame sits 0.045 (flange) + 0.2 m above joint 7.
    assert!((sb.aabb().1.z - (0.245 + link6.aabb().1.z)).abs() < 1e-9);
}

/// The bundled iiwa with a gripper (two prismatic fingers under the flange, each with a mesh) and a fixed
/// frame beside the base, as example-robot-data's Panda and UR URDFs have them.
fn iiwa_with_gripper(extra: &str) -> String {
    let finger = |side: &str, y: f64| {
        format!(
            r#"<link name="finger_{side}"><visual><geometry><mesh filename="meshes_2k/link_7.stl" scale="0.3 0.3 0.3"/></geometry></visual></link>
  <joint name="finger_joint_{side}" type="prismatic"><parent link="iiwa_link_ee"/><child link="finger_{side}"/><origin xyz="0 {y} 0.05" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="0" upper="0.04" effort="20" velocity="0.2"/></joint>
"#
        )
    };
    let frame = r#"<link name="base"/>
  <joint name="base_frame" type="fixed"><parent link="iiwa_link_0"/><child link="base"/><origin xyz="0 0 0" rpy="0 0 3.14159"/></joint>
"#;
    std::fs::read_to_string(assets::iiwa14_2k_urdf())
        .unwrap()
        .replace(
            "</robot>",
            &format!(
                "{}{}{frame}{extra}</robot>",
                finger("left", 0.03),
                finger("right", -0.03)
            ),
        )
}

#[test]
fn the_arm_is_found_past_frames_and_fingers_and_the_fingers_stay_touchable() {
    let dir = assets::dir().join("iiwa");
    let plain = RobotModel::from_urdf(&assets::iiwa14_2k_urdf(), &ModelOptions::default()).unwrap();
    let gripper =
        RobotModel::from_urdf_str(&iiwa_with_gripper(""), &dir, &ModelOptions::default()).unwrap();
    assert_eq!(gripper.n_joints(), 7);
    assert_eq!(gripper.tip_link(), "iiwa_link_ee");
    assert_eq!(gripper.joints()[6].name, "iiwa_joint_7");
    // Both fingers' meshes joined link 7's surface, above the flange (0.045 m + 0.05 m out).
    let (with, without) = (gripper.surface(7).unwrap(), plain.surface(7).unwrap());
    assert!(with.face_count() > without.face_count(), "no finger faces");
    assert!(
        with.aabb().1.z > without.aabb().1.z + 0.05,
        "{:?}",
        with.aabb()
    );
    for k in 1..=6 {
        assert_eq!(
            gripper.surface(k).unwrap().face_count(),
            plain.surface(k).unwrap().face_count()
        );
    }
}

#[test]
fn two_moving_branches_are_a_choice_that_names_the_tips() {
    let second_arm = r#"<link name="second_arm"/>
  <joint name="second_joint" type="revolute"><parent link="iiwa_link_0"/><child link="second_arm"/><origin xyz="0.5 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
"#;
    let dir = assets::dir().join("iiwa");
    let xml = iiwa_with_gripper(second_arm);
    let err = RobotModel::from_urdf_str(&xml, &dir, &ModelOptions::default()).unwrap_err();
    match &err {
        ModelError::AmbiguousTip { link, tips } => {
            assert_eq!(link, "iiwa_link_0");
            assert_eq!(tips, &["iiwa_link_7", "second_arm"]);
        }
        other => panic!("expected AmbiguousTip, got {other:?}"),
    }
    let message = err.to_string();
    assert!(!message.contains("malformed"), "{message}");
    assert!(message.contains("'iiwa_link_7', 'second_arm'"), "{message}");
    // Choosing resolves it.
    let options = ModelOptions {
        tip_link: Some("second_arm".into()),
        ..ModelOptions::default()
    };
    let model = RobotModel::from_urdf_str(&xml, &dir, &options).unwrap();
    assert_eq!(model.n_joints(), 1);
}

#[test]
fn package_uris_fall_back_to_the_urdf_folder_and_name_the_paths_tried() {
    // pybullet_data's franka_panda writes package://meshes/… for meshes beside the URDF.
    let xml = std::fs::read_to_string(assets::iiwa14_2k_urdf())
        .unwrap()
        .replace("meshes_2k/", "package://meshes_2k/");
    let dir = assets::dir().join("iiwa");
    let model = RobotModel::from_urdf_str(&xml, &dir, &ModelOptions::default()).unwrap();
    assert_eq!(model.n_joints(), 7);

    let elsewhere = tmp_dir("unknown-package");
    let err = RobotModel::from_urdf_str(&xml, &elsewhere, &ModelOptions::default()).unwrap_err();
    let message = err.to_string();
    let tried = elsewhere.join("meshes_2k/link_1.stl");
    assert!(
        message.contains(&format!("'{}'", tried.display())),
        "{message}"
    );
    assert!(message.contains("package 'meshes_2k'"), "{message}");
}

#[test]
fn file_uris_resolve_absolute_and_percent_encoded() {
    let spaced = tmp_dir("file uri");
    std::fs::copy(
        assets::dir().join("iiwa/meshes_2k/link_7.stl"),
        spaced.join("link 7.stl"),
    )
    .unwrap();
    let uri = format!(
        "file://{}/link%207.stl",
        spaced.display().to_string().replace(' ', "%20")
    );
    let xml = std::fs::read_to_string(assets::iiwa14_2k_urdf())
        .unwrap()
        .replace("meshes_2k/link_7.stl", &uri);
    let elsewhere = tmp_dir("file-uri-urdf");
    let model = RobotModel::from_urdf_str(&xml, &elsewhere, &ModelOptions::default());
    // Every other mesh is relative to a folder without meshes: the error names link 1's.
    assert!(matches!(model, Err(ModelError::Surface { ref link, .. }) if link == "iiwa_link_1"));
    let model =
        RobotModel::from_urdf_str(&xml, &assets::dir().join("iiwa"), &ModelOptions::default())
            .unwrap();
    let plain = RobotModel::from_urdf(&assets::iiwa14_2k_urdf(), &ModelOptions::default()).unwrap();
    assert_eq!(
        model.surface(7).unwrap().face_count(),
        plain.surface(7).unwrap().face_count()
    );
}
