//! Noise propagation (thesis §4.4, Tables 4.9–4.11): with Table 4.8 torque noise, the analytic covariances of
//! the conventional (4.32) and enhanced (4.42) estimates match a 10⁴-sample Monte Carlo, and the enhanced
//! method's point spread is at least 3× smaller than the conventional one; the plane of the link 3–4 solution
//! sets tilts with the shoulder moment's noise as first-order propagation predicts, which bounds how close
//! any such set comes to the truth.

mod common;

use contact_core::sim::{Contact, ForceDirection, Simulator};
use contact_core::{Candidate, Config, Estimator, Method, RobotModel};
use nalgebra::{Matrix3, Vector3};

const SAMPLES: usize = 10_000;

struct Spread {
    sigma_f: f64,
    sigma_p: f64,
}

/// √trace of a 3×3 covariance: the thesis's σ_F, σ_p.
fn root_trace(c: &Matrix3<f64>) -> f64 {
    c.trace().sqrt()
}

fn empirical(values: &[Vector3<f64>]) -> Matrix3<f64> {
    let mean = values.iter().sum::<Vector3<f64>>() / values.len() as f64;
    values
        .iter()
        .map(|v| (v - mean) * (v - mean).transpose())
        .sum::<Matrix3<f64>>()
        / (values.len() - 1) as f64
}

fn candidate_near(candidates: &[Candidate], contact: &Contact) -> Option<Candidate> {
    candidates
        .iter()
        .filter(|c| c.link == contact.link)
        .min_by(|a, b| {
            (a.point - contact.point)
                .norm()
                .total_cmp(&(b.point - contact.point).norm())
        })
        .copied()
}

/// Analytic σ_p (4.34) of the conventional estimate at the noise-free torques.
fn conventional_sigma_p(model: &RobotModel, q: &[f64], contact: &Contact, tau: &[f64]) -> f64 {
    let config = Config {
        method: Method::Conventional,
        history_length: 0,
        tracking: false,
        ..contact_core::presets::iiwa::config()
    };
    let mut estimator = Estimator::new(model, config).unwrap();
    candidate_near(estimator.estimate(q, tau).unwrap().candidates(), contact)
        .and_then(|c| c.covariance)
        .map_or(f64::INFINITY, |cov| {
            root_trace(&cov.fixed_view::<3, 3>(3, 3).into_owned())
        })
}

/// Analytic spread at the noise-free estimate and Monte Carlo spread over `samples` noisy torques, for the
/// candidate nearest the truth. μ = ∞ (the thesis's 180° cone): no noisy estimate is censored by the cone.
fn spreads(
    model: &RobotModel,
    method: Method,
    q: &[f64],
    contact: &Contact,
    tau: &[f64],
    samples: usize,
    min_yield: f64,
) -> (Spread, Spread) {
    let config = Config {
        method,
        friction: f64::INFINITY,
        history_length: 0,
        tracking: false,
        ..contact_core::presets::iiwa::config()
    };
    let sigma = config.torque_sigma.clone();
    let mut estimator = Estimator::new(model, config).unwrap();
    let exact = candidate_near(estimator.estimate(q, tau).unwrap().candidates(), contact).unwrap();
    let cov = exact
        .covariance
        .expect("non-singular candidates carry a covariance");
    let analytic = Spread {
        sigma_f: root_trace(&cov.fixed_view::<3, 3>(0, 0).into_owned()),
        sigma_p: root_trace(&cov.fixed_view::<3, 3>(3, 3).into_owned()),
    };
    let mut sim = Simulator::new(model, 99);
    let (mut forces, mut points) = (Vec::new(), Vec::new());
    for _ in 0..samples {
        let mut noisy = tau.to_vec();
        sim.add_noise(&mut noisy, &sigma);
        if let Some(c) =
            candidate_near(estimator.estimate(q, &noisy).unwrap().candidates(), contact)
        {
            forces.push(c.force);
            points.push(c.point.coords);
        }
    }
    assert!(
        forces.len() as f64 >= min_yield * samples as f64,
        "{method:?}: only {} estimates",
        forces.len()
    );
    let simulated = Spread {
        sigma_f: root_trace(&empirical(&forces)),
        sigma_p: root_trace(&empirical(&points)),
    };
    (analytic, simulated)
}

/// Half widths in x, y and the z extent of the box links [m].
const BOX: (f64, f64, f64, f64) = (0.2, 0.2, -0.1, 0.3);

/// The iiwa with links 5–7 replaced by boxes: flat faces much larger than the point spread, so the
/// linearisation on one face plane that (4.34)/(4.42) assume holds over the whole Monte Carlo cloud.
fn boxed_iiwa() -> RobotModel {
    let dir = std::env::temp_dir().join(format!("contactid-noise-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (a, b, z0, z1) = BOX;
    let v = |i: usize| {
        [
            if i & 1 == 0 { -a } else { a },
            if i & 2 == 0 { -b } else { b },
            if i & 4 == 0 { z0 } else { z1 },
        ]
    };
    // Counter-clockwise seen from outside.
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let mut stl = String::from("solid box\n");
    for q in quads {
        for tri in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
            stl.push_str("facet normal 0 0 0\nouter loop\n");
            for i in tri {
                let [x, y, z] = v(i);
                stl.push_str(&format!("vertex {x} {y} {z}\n"));
            }
            stl.push_str("endloop\nendfacet\n");
        }
    }
    stl.push_str("endsolid box\n");
    let path = dir.join("box.stl");
    std::fs::write(&path, stl).unwrap();
    let mut xml = std::fs::read_to_string(contact_core::assets::iiwa14_2k_urdf()).unwrap();
    for link in 5..=7 {
        xml = xml.replace(
            &format!("meshes_2k/link_{link}.stl"),
            &path.display().to_string(),
        );
    }
    RobotModel::from_urdf_str(
        &xml,
        &contact_core::assets::dir().join("iiwa"),
        &Default::default(),
    )
    .unwrap()
}

/// Whether the contact lies at least `margin` [m] inside its box face (STL stores f32: 1e-6 slack on the plane).
fn inside_face(contact: &Contact, margin: f64) -> bool {
    let p = contact.point_local;
    let (a, b, z0, z1) = BOX;
    let ok_x = p.x.abs() < a - margin || (p.x.abs() - a).abs() < 1e-6;
    let ok_y = p.y.abs() < b - margin || (p.y.abs() - b).abs() < 1e-6;
    let ok_z = (p.z > z0 + margin && p.z < z1 - margin)
        || (p.z - z0).abs() < 1e-6
        || (p.z - z1).abs() < 1e-6;
    ok_x && ok_y && ok_z
}

#[test]
fn analytic_covariances_match_monte_carlo() {
    let model = boxed_iiwa();
    let model = &model;
    let mut sim = Simulator::new(model, 4);
    let mut configurations = 0;
    while configurations < 3 {
        let q = sim.random_configuration(0.2);
        let link = 7 - configurations % 2;
        let contact = sim
            .contact(&q, link, 100.0, ForceDirection::FrictionCone { mu: 0.3 })
            .unwrap();
        let tau = sim.torques(&q, &contact);
        // Contacts whose torques barely exceed the noise are the singular cases of the next issue; the cloud
        // (3σ) must stay on the contact's face.
        if tau[link - 1].abs() < 3.0
            || !inside_face(&contact, 0.08)
            || conventional_sigma_p(model, &q, &contact, &tau) > 0.025
        {
            continue;
        }
        configurations += 1;
        let (conv_a, conv_s) = spreads(
            model,
            Method::Conventional,
            &q,
            &contact,
            &tau,
            SAMPLES,
            0.99,
        );
        let (enh_a, enh_s) = spreads(model, Method::Enhanced, &q, &contact, &tau, SAMPLES, 0.99);
        println!(
            "link {link}: conventional σF {:.2}/{:.2} N σp {:.2}/{:.2} mm; enhanced σF {:.2}/{:.2} N σp {:.2}/{:.2} mm (analytic/simulated)",
            conv_a.sigma_f,
            conv_s.sigma_f,
            1e3 * conv_a.sigma_p,
            1e3 * conv_s.sigma_p,
            enh_a.sigma_f,
            enh_s.sigma_f,
            1e3 * enh_a.sigma_p,
            1e3 * enh_s.sigma_p,
        );
        for (a, s, what) in [
            (conv_a.sigma_f, conv_s.sigma_f, "conventional σF"),
            (conv_a.sigma_p, conv_s.sigma_p, "conventional σp"),
            (enh_a.sigma_f, enh_s.sigma_f, "enhanced σF"),
            (enh_a.sigma_p, enh_s.sigma_p, "enhanced σp"),
        ] {
            assert!(
                (a - s).abs() < 0.1 * s,
                "{what}: analytic {a} vs simulated {s}"
            );
        }
    }
}

/// The iiwa with link k's surface replaced by one large square in the plane of the contact's face: the single
/// face j that (4.12), (4.34) and (4.40)–(4.42) are written for, without the surface's curvature.
fn face_plane_iiwa(contact: &Contact, half_width: f64) -> RobotModel {
    let base = common::iiwa_2k();
    let surface = base.surface(contact.link).unwrap();
    let n = surface.normal(contact.face);
    let u = n
        .cross(&if n.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        })
        .normalize()
        * half_width;
    let v = n.cross(&u);
    let c = contact.point_local.coords;
    let corners = [c - u - v, c + u - v, c + u + v, c - u + v];
    let mut stl = String::from("solid plane\n");
    for tri in [[0, 1, 2], [0, 2, 3]] {
        stl.push_str("facet normal 0 0 0\nouter loop\n");
        for i in tri {
            let p = corners[i];
            stl.push_str(&format!("vertex {} {} {}\n", p.x, p.y, p.z));
        }
        stl.push_str("endloop\nendfacet\n");
    }
    stl.push_str("endsolid plane\n");
    let dir = std::env::temp_dir().join(format!("contactid-plane-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("plane_{}.stl", contact.link));
    std::fs::write(&path, stl).unwrap();
    let xml = std::fs::read_to_string(contact_core::assets::iiwa14_2k_urdf())
        .unwrap()
        .replace(
            &format!("meshes_2k/link_{}.stl", contact.link),
            &path.display().to_string(),
        );
    RobotModel::from_urdf_str(
        &xml,
        &contact_core::assets::dir().join("iiwa"),
        &Default::default(),
    )
    .unwrap()
}

/// Table 4.11's comparison: over the first nine seeded contacts on iiwa links 6–7 whose conventional σ_p
/// lies in the thesis's 12–25 mm range (Table 4.9), the median Monte Carlo improvement
/// σ_p(conventional) / σ_p(enhanced) is at least 3 (the thesis reports 3.2–5.7 on its three poses). As in
/// the thesis's analysis, the estimates live on the contact face's plane ([`face_plane_iiwa`]); on the curved
/// mesh, noisy lines also pierce or miss other parts of the link, which is the no-intersection problem of
/// §4.4.2 rather than the method's precision.
#[test]
fn enhanced_point_spread_is_three_times_smaller() {
    let model = common::iiwa_2k();
    let mut sim = Simulator::new(model, 8);
    let mut ratios = Vec::new();
    let mut attempts = 0;
    while ratios.len() < 9 {
        attempts += 1;
        assert!(attempts < 20_000, "too few thesis-like poses");
        let q = sim.random_configuration(0.2);
        let link = 6 + attempts % 2;
        let contact = sim
            .contact(&q, link, 100.0, ForceDirection::Normal)
            .unwrap();
        let tau = sim.torques(&q, &contact);
        if tau[link - 1].abs() < 3.0
            || !(0.012..0.025).contains(&conventional_sigma_p(model, &q, &contact, &tau))
        {
            continue;
        }
        let plane = face_plane_iiwa(&contact, 0.5);
        let on_plane = Contact {
            face: 0,
            ..contact.clone()
        };
        let (conv_a, conv) = spreads(
            &plane,
            Method::Conventional,
            &q,
            &on_plane,
            &tau,
            2000,
            0.99,
        );
        let (enh_a, enh) = spreads(&plane, Method::Enhanced, &q, &on_plane, &tau, 2000, 0.99);
        println!(
            "link {link}: σp conventional {:.2} mm (analytic {:.2}), enhanced {:.2} mm (analytic {:.2}), ratio {:.2}",
            1e3 * conv.sigma_p,
            1e3 * conv_a.sigma_p,
            1e3 * enh.sigma_p,
            1e3 * enh_a.sigma_p,
            conv.sigma_p / enh.sigma_p
        );
        ratios.push(conv.sigma_p / enh.sigma_p);
    }
    ratios.sort_by(f64::total_cmp);
    assert!(
        ratios[4] >= 3.0,
        "median improvement {} ({ratios:?})",
        ratios[4]
    );
}

/// The iiwa's shoulder S, where its first three axes meet: joint 2's origin, which lies on axes 1 and 3 too.
fn shoulder(kin: &contact_core::Kinematics) -> Vector3<f64> {
    let s = kin.joint_origin(2);
    for i in [1, 3] {
        let off_axis = (s - kin.joint_origin(i)).cross(&kin.joint_axis(i)).norm();
        assert!(
            off_axis < 1e-9,
            "joint 2's origin is {off_axis} m off axis {i}"
        );
    }
    s.coords
}

/// The accuracy floor of the link 3–4 solution sets (§4.3.1, d = 2, 3): they lie in the plane Π through S
/// normal to the shoulder moment M_S, and M_S comes from τ₁…τ₃ alone (τ_i = e_i·M_S for the axes through S),
/// so no method narrows Π's noise. To first order a true point at r = p − S is |δM_S·r|/|M_S| from the noisy
/// Π, with δM_S = A⁻¹ε (rows of A the axes e₁…e₃): a normal distance of variance rᵀA⁻¹Σ_τA⁻ᵀr/|M_S|², whose
/// mean absolute value is √(2/π) σ. Where |M_S| is well above its noise (≥ 3σ) the Monte Carlo mean must
/// match that prediction; the mean over all contacts (small moments tilt Π much further) is printed per link
/// as the floor: the nearest |Δp| of any set in Π cannot go below it on average.
#[test]
fn the_shoulder_plane_noise_sets_the_link_3_4_floor() {
    let model = common::iiwa_2k();
    let mut sim = Simulator::new(model, 21);
    let mut kin = contact_core::Kinematics::new(model);
    let sigma = contact_core::IIWA_TORQUE_SIGMA;
    let noise = Matrix3::from_diagonal(&Vector3::from_fn(|i, _| sigma[i].powi(2)));
    for link in [3, 4] {
        let (mut floor, mut all) = (0.0, 0);
        let (mut measured, mut predicted, mut linear) = (0.0, 0.0, 0);
        for _ in 0..4000 {
            let q = sim.random_configuration(0.0);
            let contact = sim
                .contact(&q, link, 100.0, ForceDirection::FrictionCone { mu: 0.6 })
                .unwrap();
            let mut tau = sim.torques(&q, &contact);
            sim.add_noise(&mut tau, &sigma);
            kin.update(model, &q);
            let r = contact.point.coords - shoulder(&kin);
            let axes = Matrix3::from_rows(&[
                kin.joint_axis(1).transpose(),
                kin.joint_axis(2).transpose(),
                kin.joint_axis(3).transpose(),
            ]);
            let Some(inverse) = axes.try_inverse() else {
                continue; // axes 1 and 3 aligned (q2 = 0): no shoulder plane
            };
            let m_true = r.cross(&contact.force);
            let m_noisy = inverse * Vector3::new(tau[0], tau[1], tau[2]);
            let distance = m_noisy.normalize().dot(&r).abs();
            floor += distance;
            all += 1;
            let cov = inverse * noise * inverse.transpose();
            if m_true.norm() >= 3.0 * cov.trace().sqrt() {
                measured += distance;
                predicted +=
                    (2.0 / std::f64::consts::PI).sqrt() * r.dot(&(cov * r)).sqrt() / m_true.norm();
                linear += 1;
            }
        }
        let (floor, measured, predicted) = (
            1e3 * floor / all as f64,
            1e3 * measured / linear as f64,
            1e3 * predicted / linear as f64,
        );
        println!(
            "link {link}: mean distance of the truth from the noisy plane Π {floor:.2} mm over {all} contacts; \
             {measured:.2} mm (first-order prediction {predicted:.2} mm) over the {linear} with |M_S| ≥ 3σ"
        );
        assert!(
            linear > 3000,
            "link {link}: {linear} contacts with a defined plane"
        );
        assert!(
            (measured / predicted - 1.0).abs() < 0.1,
            "link {link}: measured {measured} mm vs predicted {predicted} mm"
        );
        assert!(floor > measured, "small moments tilt Π further");
    }
}
