//! Rigid-body dynamics against closed forms (a planar two-link arm of point masses) and the identities that
//! tie the algorithms together on the iiwa 14: τ = M q̈ + C q̇ + g, Ṁ = C + Cᵀ, forward ∘ inverse = identity.
//! (Equality with pinocchio is checked in tests/python/test_dynamics_pinocchio.py.)

mod common;

use contact_core::sim::Simulator;
use contact_core::{Dynamics, DynamicsError, Inertia, RobotModel};
use nalgebra::{Matrix3, Vector3};
use std::path::Path;

/// Two links of lengths 1 and 0.5 m swinging about y in the x–z plane, point masses 2 kg and 1.5 kg at the
/// link ends (inertias 1e-12 so they count as points), gravity along −z.
const PLANAR: &str = r#"<robot name="planar">
  <link name="base"/>
  <link name="upper"><inertial><origin xyz="1 0 0"/><mass value="2"/>
    <inertia ixx="1e-12" ixy="0" ixz="0" iyy="1e-12" iyz="0" izz="1e-12"/></inertial></link>
  <link name="lower"><inertial><origin xyz="0.5 0 0"/><mass value="1.5"/>
    <inertia ixx="1e-12" ixy="0" ixz="0" iyy="1e-12" iyz="0" izz="1e-12"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="lower"/><origin xyz="1 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
</robot>"#;

#[test]
fn the_planar_arm_matches_its_closed_form() {
    let model = RobotModel::from_urdf_str(PLANAR, Path::new("."), &Default::default()).unwrap();
    let mut dynamics = Dynamics::new(&model);
    let (m1, m2, l1, l2, g) = (2.0, 1.5, 1.0, 0.5, 9.81);
    let states: [([f64; 2], [f64; 2], [f64; 2]); 3] = [
        ([0.3, -0.7], [1.1, -0.4], [0.5, 2.0]),
        ([-1.2, 2.1], [-0.3, 1.7], [-1.0, 0.25]),
        ([0.0, 0.0], [0.0, 0.0], [0.0, 0.0]),
    ];
    for (q, v, a) in states {
        // Rotation about +y by θ takes x to (cos θ, 0, −sin θ): the height of a point at angle θ is −l sin θ.
        let (c2, s2) = (q[1].cos(), q[1].sin());
        let m11 = m1 * l1 * l1 + m2 * (l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * c2);
        let m12 = m2 * (l2 * l2 + l1 * l2 * c2);
        let m22 = m2 * l2 * l2;
        let h = m2 * l1 * l2 * s2;
        // Christoffel form: C = [[−h q̇₂, −h (q̇₁ + q̇₂)], [h q̇₁, 0]].
        let c = [[-h * v[1], -h * (v[0] + v[1])], [h * v[0], 0.0]];
        let gravity = [
            -(m1 + m2) * g * l1 * q[0].cos() - m2 * g * l2 * (q[0] + q[1]).cos(),
            -m2 * g * l2 * (q[0] + q[1]).cos(),
        ];
        let m = dynamics.mass_matrix(&model, &q).unwrap();
        let expected_m = [[m11, m12], [m12, m22]];
        let cm = dynamics.coriolis_matrix(&model, &q, &v).unwrap();
        let mut tau_g = [0.0; 2];
        dynamics.gravity(&model, &q, &mut tau_g).unwrap();
        let mut tau = [0.0; 2];
        dynamics
            .inverse_dynamics(&model, &q, &v, &a, &mut tau)
            .unwrap();
        for i in 0..2 {
            for j in 0..2 {
                assert!((m[(i, j)] - expected_m[i][j]).abs() < 1e-9, "M {i}{j}");
                assert!(
                    (cm[(i, j)] - c[i][j]).abs() < 1e-9,
                    "C {i}{j}: {} vs {}",
                    cm[(i, j)],
                    c[i][j]
                );
            }
            // The sign convention of the closed form: torque about +y raises a link lying along +x.
            assert!(
                (tau_g[i] - gravity[i]).abs() < 1e-9,
                "g {i}: {} vs {}",
                tau_g[i],
                gravity[i]
            );
            let expected = expected_m[i][0] * a[0]
                + expected_m[i][1] * a[1]
                + c[i][0] * v[0]
                + c[i][1] * v[1]
                + gravity[i];
            assert!((tau[i] - expected).abs() < 1e-9, "τ {i}");
        }
    }
}

#[test]
fn the_algorithms_agree_with_each_other_on_the_iiwa() {
    let model = common::iiwa_2k();
    let mut dynamics = Dynamics::new(model);
    let mut sim = Simulator::new(model, 3);
    let n = model.n_joints();
    for _ in 0..200 {
        let q = sim.random_configuration(0.0);
        let v: Vec<f64> = (0..n).map(|_| 2.0 * sim.standard_normal()).collect();
        let a: Vec<f64> = (0..n).map(|_| 5.0 * sim.standard_normal()).collect();
        let m = dynamics.mass_matrix(model, &q).unwrap();
        let c = dynamics.coriolis_matrix(model, &q, &v).unwrap();
        let (mut g, mut cv, mut tau) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        dynamics.gravity(model, &q, &mut g).unwrap();
        dynamics.coriolis_torques(model, &q, &v, &mut cv).unwrap();
        dynamics
            .inverse_dynamics(model, &q, &v, &a, &mut tau)
            .unwrap();
        let scale = tau.iter().fold(1.0f64, |s, t| s.max(t.abs()));
        for i in 0..n {
            let c_v: f64 = (0..n).map(|j| c[(i, j)] * v[j]).sum();
            assert!((c_v - cv[i]).abs() < 1e-10 * scale, "C q̇ against RNEA");
            let m_a: f64 = (0..n).map(|j| m[(i, j)] * a[j]).sum();
            assert!(
                (m_a + cv[i] + g[i] - tau[i]).abs() < 1e-10 * scale,
                "M q̈ + C q̇ + g"
            );
            for j in 0..n {
                assert_eq!(m[(i, j)], m[(j, i)]);
            }
        }
        assert!(
            m.fixed_view::<7, 7>(0, 0).into_owned().cholesky().is_some(),
            "M ≻ 0"
        );
        // Ṁ = C + Cᵀ, Ṁ by central differences along q̇.
        let step = 1e-6;
        let shifted = |sign: f64| -> Vec<f64> {
            q.iter().zip(&v).map(|(q, v)| q + sign * step * v).collect()
        };
        let ahead = dynamics.mass_matrix(model, &shifted(1.0)).unwrap();
        let behind = dynamics.mass_matrix(model, &shifted(-1.0)).unwrap();
        for i in 0..n {
            for j in 0..n {
                let m_dot = (ahead[(i, j)] - behind[(i, j)]) / (2.0 * step);
                assert!(
                    (m_dot - c[(i, j)] - c[(j, i)]).abs() < 1e-6,
                    "Ṁ = C + Cᵀ at {i}{j}"
                );
            }
        }
        // The observer's terms without matrices: p = M q̇, β = g − Cᵀ q̇.
        let (mut p, mut beta) = (vec![0.0; n], vec![0.0; n]);
        dynamics
            .momentum_terms(model, &q, &v, &mut p, &mut beta)
            .unwrap();
        for j in 0..n {
            let m_v: f64 = (0..n).map(|i| m[(j, i)] * v[i]).sum();
            let ct_v: f64 = (0..n).map(|i| c[(i, j)] * v[i]).sum();
            assert!((p[j] - m_v).abs() < 1e-10 * scale, "p = M q̇ at {j}");
            assert!((beta[j] - (g[j] - ct_v)).abs() < 1e-10 * scale, "β at {j}");
        }
        // Forward dynamics inverts inverse dynamics.
        let mut back = vec![0.0; n];
        dynamics
            .forward_dynamics(model, &q, &v, &tau, &mut back)
            .unwrap();
        for i in 0..n {
            assert!(
                (back[i] - a[i]).abs() < 1e-8,
                "q̈ {i}: {} vs {}",
                back[i],
                a[i]
            );
        }
    }
}

#[test]
fn inertias_come_from_the_urdf_and_can_be_overridden() {
    let model = common::iiwa_2k();
    // iiwa14.urdf: link 7 (with the fixed end-effector link, which carries no mass in this URDF).
    let seven = model.inertia(7).unwrap();
    assert!((seven.mass - 0.3).abs() < 1e-12, "{}", seven.mass);
    // The URDF masses of links 1–7 (link 0 is the fixed base).
    let total: f64 = (1..=7).map(|k| model.inertia(k).unwrap().mass).sum();
    assert!((total - 17.5).abs() < 1e-12, "{total} kg");
    let mut tuned = model.clone();
    tuned
        .override_inertias(
            r#"<robot name="identified"><link name="iiwa_link_7"><inertial><origin xyz="0 0 0.03"/>
            <mass value="0.5"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.0015"/>
            </inertial></link></robot>"#,
        )
        .unwrap();
    let seven = tuned.inertia(7).unwrap();
    assert_eq!(seven.mass, 0.5);
    assert_eq!(seven.com, Vector3::new(0.0, 0.0, 0.03));
    assert_eq!(tuned.inertia(6), model.inertia(6));
    // A heavier hand pulls harder on every joint that holds it up.
    let mut dynamics = Dynamics::new(model);
    let q = [0.3, 0.9, 0.0, -0.5, 0.0, 0.4, 0.0];
    let (mut before, mut after) = ([0.0; 7], [0.0; 7]);
    dynamics.gravity(model, &q, &mut before).unwrap();
    dynamics.gravity(&tuned, &q, &mut after).unwrap();
    assert!((after[1] - before[1]).abs() > 0.1, "{before:?} {after:?}");
    // Unknown links and unphysical values are refused, and leave the model as it was.
    for bad in [
        r#"<robot name="x"><link name="nowhere"><inertial><mass value="1"/>
           <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link></robot>"#,
        r#"<robot name="x"><link name="iiwa_link_6"><inertial><mass value="1"/>
           <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
           <link name="iiwa_link_7"><inertial><mass value="-1"/>
           <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link></robot>"#,
        "<robot",
    ] {
        let mut copy = tuned.clone();
        assert!(copy.override_inertias(bad).is_err());
        assert_eq!(copy.inertia(6), tuned.inertia(6));
    }
    let mut copy = tuned.clone();
    let flat = Inertia {
        mass: 1.0,
        com: Vector3::zeros(),
        rotational: Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 3.0)),
    };
    assert!(copy.set_inertia(3, flat).is_err());
    assert!(copy.set_inertia(9, Inertia::ZERO).is_err());
}

/// The fragment `--inertias` documents: bare `<link>` elements, one or several, as well as inside a
/// `<robot>`; a fragment that would change nothing is refused instead of being silently ignored.
#[test]
fn bare_inertia_fragments_apply_and_empty_ones_are_refused() {
    let model = common::iiwa_2k();
    let link = |name: &str, mass: f64| {
        format!(
            r#"<link name="{name}"><inertial><origin xyz="0 0 0.03"/><mass value="{mass}"/>
            <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.0015"/></inertial></link>"#
        )
    };
    let mut tuned = model.clone();
    tuned
        .override_inertias(&format!(
            "<?xml version=\"1.0\"?>\n<!-- identified -->\n{}",
            link("iiwa_link_7", 0.5)
        ))
        .unwrap();
    assert_eq!(tuned.inertia(7).unwrap().mass, 0.5);
    // Several bare links: not one XML document, but what a user pastes.
    let mut two = model.clone();
    two.override_inertias(&format!(
        "{}\n{}",
        link("iiwa_link_6", 2.0),
        link("iiwa_link_7", 0.5)
    ))
    .unwrap();
    assert_eq!(
        (two.inertia(6).unwrap().mass, two.inertia(7).unwrap().mass),
        (2.0, 0.5)
    );
    let message = |xml: &str| {
        let mut copy = tuned.clone();
        let error = copy.override_inertias(xml).unwrap_err().to_string();
        assert_eq!(copy.inertia(7), tuned.inertia(7), "{xml}");
        error
    };
    assert!(message(&link("nowhere", -1.0)).contains("not a moving link"));
    assert!(message(&link("iiwa_link_7", -1.0)).contains("mass"));
    assert!(message(r#"<robot name="x"></robot>"#).contains("names no link"));
    assert!(message(&link("iiwa_link_7", 0.5)).contains("changes nothing"));
}

#[test]
fn gravity_follows_the_mounting() {
    // An arm hanging from the ceiling: gravity along +z of its base reverses every gravity torque.
    let model = common::iiwa_2k();
    let mut dynamics = Dynamics::new(model);
    let q = [0.3, 0.9, -0.2, -0.5, 0.4, 0.4, 0.1];
    let (mut upright, mut hanging) = ([0.0; 7], [0.0; 7]);
    dynamics.gravity(model, &q, &mut upright).unwrap();
    dynamics.set_gravity(-contact_core::dynamics::GRAVITY);
    dynamics.gravity(model, &q, &mut hanging).unwrap();
    assert!(upright[1].abs() > 1.0);
    for i in 0..7 {
        assert!((upright[i] + hanging[i]).abs() < 1e-12, "joint {i}");
    }
}

#[test]
fn bad_input_is_an_error() {
    let model = common::iiwa_2k();
    let mut dynamics = Dynamics::new(model);
    let mut tau = [0.0; 7];
    assert!(matches!(
        dynamics.gravity(model, &[0.0; 6], &mut tau),
        Err(DynamicsError::Length { what: "q", .. })
    ));
    let mut q = [0.0; 7];
    q[3] = f64::NAN;
    assert!(matches!(
        dynamics.gravity(model, &q, &mut tau),
        Err(DynamicsError::NotFinite {
            what: "q",
            index: 3,
            ..
        })
    ));
    assert!(matches!(
        dynamics.inverse_dynamics(model, &[0.0; 7], &[0.0; 7], &[0.0; 7], &mut [0.0; 5]),
        Err(DynamicsError::Length {
            what: "the output",
            ..
        })
    ));
    assert!(
        dynamics
            .coriolis_matrix(model, &[0.0; 7], &[f64::INFINITY; 7])
            .is_err()
    );
}
