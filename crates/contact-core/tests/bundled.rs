//! The iiwa compiled in (crate `contact-assets`) is the iiwa of the files in `assets/iiwa`: the same bytes,
//! the same model bit for bit (faces, vertices, normals, inertias, joints), the same estimates, and the same
//! Soft/Hard networks. A crate built from crates.io, which has no `assets/`, thus estimates as a checkout does.

use contact_core::handling::NatureNetwork;
use contact_core::model::{LinkSurface, ModelOptions, RobotModel};
use contact_core::sim::{ForceDirection, Simulator};
use contact_core::{Estimator, assets, presets};

/// Every float of `model` as bits, with every count and name as a string, in one order: equal fingerprints
/// mean equal models to the last bit.
fn fingerprint(model: &RobotModel) -> (Vec<String>, Vec<u64>) {
    let mut names = vec![
        model.name().to_owned(),
        model.base_link().to_owned(),
        model.tip_link().to_owned(),
    ];
    names.extend(model.link_names().iter().cloned());
    let mut bits = Vec::new();
    for joint in model.joints() {
        names.push(joint.name.clone());
        let placement = joint.placement.translation.vector.iter();
        let rotation = joint.placement.rotation.coords.iter();
        let axis = joint.axis.iter();
        let limits = [joint.lower, joint.upper];
        bits.extend(
            placement
                .chain(rotation)
                .chain(axis)
                .chain(&limits)
                .map(|x| x.to_bits()),
        );
    }
    for k in 1..=model.n_joints() {
        names.push(format!("{:?}", model.inertia(k)));
        match model.surface(k) {
            Some(surface) => surface_bits(surface, &mut names, &mut bits),
            None => names.push(format!("link {k}: no surface")),
        }
    }
    (names, bits)
}

fn surface_bits(surface: &LinkSurface, names: &mut Vec<String>, bits: &mut Vec<u64>) {
    names.push(format!(
        "{} touchable, {} excluded, {} degenerate faces, seeds {:?}",
        surface.face_count(),
        surface.excluded_face_count(),
        surface.degenerate_face_count(),
        surface.seed_faces()
    ));
    for face in 0..surface.face_count() {
        bits.push(surface.source_face(face) as u64);
        let vertices = surface
            .vertices(face)
            .into_iter()
            .flat_map(|v| [v.x, v.y, v.z]);
        let n = surface.normal(face);
        let normal_and_area = [n.x, n.y, n.z, surface.area(face)];
        bits.extend(vertices.chain(normal_and_area).map(f64::to_bits));
    }
}

fn assert_same_model(bundled: &RobotModel, files: &RobotModel) {
    let (bundled_names, bundled_bits) = fingerprint(bundled);
    let (file_names, file_bits) = fingerprint(files);
    assert_eq!(bundled_names, file_names);
    assert_eq!(bundled_bits.len(), file_bits.len());
    let first_difference = bundled_bits
        .iter()
        .zip(&file_bits)
        .position(|(a, b)| a != b);
    assert_eq!(
        first_difference, None,
        "the models differ from float {first_difference:?} on"
    );
}

#[test]
fn the_bundled_bytes_are_the_files_in_assets() {
    let iiwa = assets::dir().join("iiwa");
    let read = |name: &str| std::fs::read(iiwa.join(name)).unwrap();
    use contact_assets::iiwa14;
    for (name, bytes) in iiwa14::MESHES.iter().chain(&iiwa14::MESHES_2K) {
        assert!(read(name) == *bytes, "{name} differs from its file");
    }
    for (name, text) in [
        ("iiwa14.urdf", iiwa14::URDF),
        ("iiwa14_2k.urdf", iiwa14::URDF_2K),
        (assets::IIWA14_NATURE_NETWORK, iiwa14::SOFT_HARD_NETWORK),
        (
            assets::IIWA14_NATURE_NETWORK_OBSERVER,
            iiwa14::SOFT_HARD_NETWORK_OBSERVER,
        ),
        ("LICENSE", iiwa14::LICENSE),
    ] {
        assert!(
            read(name) == text.as_bytes(),
            "{name} differs from its file"
        );
    }
}

#[test]
fn the_bundled_2k_iiwa_equals_the_one_from_its_files_and_estimates_alike() {
    let bundled = RobotModel::iiwa14_2k().unwrap();
    let files = RobotModel::from_urdf(&assets::iiwa14_2k_urdf(), &ModelOptions::default()).unwrap();
    assert_same_model(&bundled, &files);

    let mut from_bundled = Estimator::new(&bundled, presets::iiwa::config()).unwrap();
    let mut from_files = Estimator::new(&files, presets::iiwa::config()).unwrap();
    let mut sim = Simulator::new(&files, 18);
    for call in 0..20 {
        let q = sim.random_configuration(0.1);
        let link = 1 + call % files.n_joints();
        let contact = sim.contact(&q, link, 40.0, ForceDirection::FrictionCone { mu: 0.5 });
        let tau = sim.torques(&q, &contact.unwrap());
        let a = format!("{:?}", from_bundled.estimate(&q, &tau).unwrap());
        let b = format!("{:?}", from_files.estimate(&q, &tau).unwrap());
        assert_eq!(a, b, "call {call}");
    }
}

#[test]
fn the_bundled_full_iiwa_equals_the_one_from_its_files() {
    let bundled = RobotModel::iiwa14().unwrap();
    let files = RobotModel::from_urdf(&assets::iiwa14_urdf(), &ModelOptions::default()).unwrap();
    assert_same_model(&bundled, &files);
}

#[test]
fn the_bundled_networks_equal_the_ones_from_their_files() {
    let sensors = NatureNetwork::from_file(&assets::iiwa14_nature_network()).unwrap();
    assert_eq!(NatureNetwork::iiwa14().unwrap(), sensors);
    let observer = NatureNetwork::from_file(&assets::iiwa14_nature_network_observer()).unwrap();
    assert_eq!(NatureNetwork::iiwa14_observer().unwrap(), observer);
    assert_ne!(sensors, observer);
}

#[test]
fn a_mesh_missing_from_memory_is_named_with_its_link() {
    let meshes = &contact_assets::iiwa14::MESHES_2K[..7];
    let options = ModelOptions::default();
    let err = RobotModel::from_urdf_in_memory(contact_assets::iiwa14::URDF_2K, meshes, &options)
        .unwrap_err()
        .to_string();
    assert!(err.contains("'iiwa_link_7'"), "{err}");
    assert!(err.contains("`meshes_2k/link_7.stl`"), "{err}");
    assert!(
        err.contains("not among the meshes given in memory"),
        "{err}"
    );
}
