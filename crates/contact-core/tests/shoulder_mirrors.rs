//! The floor under the tracked point of a link-3 push while the arm swings (issue 15), computed from the
//! kinematics alone, as `point_floor.rs` computes the single samples' floor.
//!
//! Axes 1–3 of the iiwa meet at the shoulder point S, which is fixed in the frames of links 1–3. A contact
//! on link 3 at p with force F(t) gives τ_i = e_iᵀ((p − S) × F(t)) for i ≤ 3 and nothing beyond: the
//! torques depend on the moment about S alone. So where the line from S through p leaves the surface again,
//! at p' = S + c(p − S), the force F(t)/c gives the same moment and the same torques at every sample, for
//! any force history and any motion of the arm. If F(t)/c also points into the surface at p' inside the
//! friction cone (1.17) at every sample, no estimator can tell p' from p: that push has an exact mirror.
//! On link 4, joint 4 lies between S and the contact, S moves in link 4's frame as q₄ swings, and the same
//! construction stops explaining τ₄: there is no such floor.

mod common;

use common::shoulder::{line_meets, shoulder};

use contact_core::tracking_evaluation::{PushTruth, TrackingProtocol, push_truths};
use contact_core::{IIWA_TORQUE_SIGMA, Kinematics, RobotModel};
use nalgebra::{Point3, Vector3};

/// A mirror of a push: its point (link frame), Σ_s Σ_i (Δτ_si/σ_i)² of its torques against the truth's
/// over the push's samples (Table 4.8's σ: what the noise would let pass), and whether F(t)/c lies inside
/// the μ = 0.5 cone at p' at every sample.
struct Mirror {
    point_local: Point3<f64>,
    chi_squared: f64,
    inside_cone: bool,
}

/// Every mirror of `push` on the truth mesh: the line from S (in the pushed link's frame at the first
/// sample) through the point, met again by the surface at c away from the point itself and from S.
fn mirrors(model: &RobotModel, push: &PushTruth) -> Vec<Mirror> {
    let link = push.link;
    let surface = model.surface(link).expect("pushed link has a surface");
    let cos_cone = 0.5f64.atan().cos();
    let mut kin = Kinematics::new(model);
    let (q0, _, _) = &push.samples[0];
    kin.update(model, q0);
    let pose = *kin.link_pose(link);
    let s = pose.inverse_transform_point(&shoulder(&kin));
    let d = push.point_local - s;
    let mut found = Vec::new();
    for face in 0..surface.face_count() {
        let Some(c) = line_meets(&s, &d, surface.vertices(face)) else {
            continue;
        };
        // p itself (its own face, or a neighbour where the line crosses an edge), and points so near S
        // that F/c would exceed any push.
        if (c - 1.0).abs() * d.norm() < 0.01 || c.abs() < 0.1 {
            continue;
        }
        let point_local = s + d * c;
        let (mut chi_squared, mut inside_cone) = (0.0, true);
        let (mut truth_tau, mut mirror_tau) = (vec![0.0; 7], vec![0.0; 7]);
        for (q, _, force) in &push.samples {
            kin.update(model, q);
            let pose = kin.link_pose(link);
            let mirror_force = force / c;
            kin.joint_torques(link, &(pose * push.point_local), force, &mut truth_tau);
            kin.joint_torques(link, &(pose * point_local), &mirror_force, &mut mirror_tau);
            for ((a, b), sigma) in truth_tau.iter().zip(&mirror_tau).zip(IIWA_TORQUE_SIGMA) {
                chi_squared += ((a - b) / sigma).powi(2);
            }
            let inward = pose.rotation * -surface.normal(face);
            inside_cone &= inward.dot(&mirror_force) >= cos_cone * mirror_force.norm();
        }
        found.push(Mirror {
            point_local,
            chi_squared,
            inside_cone,
        });
    }
    found
}

/// The protocol's swinging pushes on `link` (20 per seed, seeds 1–3, 1 s), torques exact.
fn pushes(model: &RobotModel, link: usize) -> Vec<PushTruth> {
    let protocol = TrackingProtocol {
        links: vec![link],
        noise: None,
        ..TrackingProtocol::default()
    };
    push_truths(model, &protocol)
}

/// On link 3 every mirror's torques equal the truth's at every sample of a swinging push (Σ (Δτ/σ)² over
/// the push within rounding),
/// S stays fixed in link 3's frame, and some pushes have a mirror inside the cone throughout: for them the
/// torques cannot say which of the two is touched.
#[test]
fn some_swinging_link_3_pushes_have_a_mirror_that_explains_every_sample_inside_the_cone() {
    let model = common::iiwa_full();
    let pushes = pushes(model, 3);
    let mut kin = Kinematics::new(model);
    let mut mirrored = 0;
    for push in &pushes {
        let mut start = None;
        for (q, _, _) in &push.samples {
            kin.update(model, q);
            let s = kin.link_pose(3).inverse_transform_point(&shoulder(&kin));
            let s0 = *start.get_or_insert(s);
            assert!(
                (s - s0).norm() < 1e-9,
                "S moved {:e} m in link 3's frame",
                (s - s0).norm()
            );
        }
        let found = mirrors(model, push);
        for mirror in &found {
            assert!(
                mirror.chi_squared < 1e-12,
                "a link-3 mirror misses the torques by χ² {:e}",
                mirror.chi_squared
            );
        }
        mirrored += usize::from(found.iter().any(|m| m.inside_cone));
    }
    println!(
        "link 3: {mirrored} of {} swinging pushes have an exact mirror inside the cone at every sample",
        pushes.len()
    );
    assert!(mirrored > 0 && mirrored < pushes.len());
}

/// On link 4 the same construction misses the torques beyond the noise over every swinging push — its
/// Σ (Δτ/σ)² exceeds the 99.9 % quantile of χ² with the point's two degrees of freedom (τ₄ sees the lever
/// from joint 4, which moves against S as q₄ swings): the shoulder floor is link 3's alone.
#[test]
fn no_swinging_link_4_push_has_a_shoulder_mirror() {
    let model = common::iiwa_full();
    let pushes = pushes(model, 4);
    let mut hidden = 0;
    let mut least = f64::INFINITY;
    for push in &pushes {
        let found = mirrors(model, push);
        for mirror in found.iter().filter(|m| m.inside_cone) {
            least = least.min(mirror.chi_squared);
        }
        hidden += usize::from(
            found
                .iter()
                .any(|m| m.inside_cone && m.chi_squared <= 13.816),
        );
    }
    println!(
        "link 4: {hidden} of {} swinging pushes have a shoulder mirror inside the cone that the noise hides; \
         the least χ² of one is {least:.0}",
        pushes.len()
    );
    assert_eq!(hidden, 0);
}

/// One call's constraint on a point of link k from the moment about S alone, with the force free from call
/// to call: e(p) = mᵀ(p − s), m = R_kᵀ M_S, s = S in link k's frame, of variance (p − s)ᵀC(p − s),
/// C = R_kᵀ E⁻¹ Σ_τ E⁻ᵀ R_k (E the rows e_1..e_3).
struct MomentTerm {
    moment: Vector3<f64>,
    covariance: nalgebra::Matrix3<f64>,
    shoulder: Point3<f64>,
}

impl MomentTerm {
    fn new(kin: &Kinematics, tau: &[f64], link: usize) -> Option<Self> {
        let rows = nalgebra::Matrix3::from_rows(&[
            kin.joint_axis(1).transpose(),
            kin.joint_axis(2).transpose(),
            kin.joint_axis(3).transpose(),
        ]);
        let inverse = rows.try_inverse()?;
        let noise = nalgebra::Matrix3::from_diagonal(&Vector3::from_fn(|i, _| {
            IIWA_TORQUE_SIGMA[i].powi(2)
        }));
        let pose = kin.link_pose(link);
        let to_link = pose.rotation.to_rotation_matrix().into_inner().transpose();
        Some(Self {
            moment: to_link * inverse * Vector3::new(tau[0], tau[1], tau[2]),
            covariance: to_link * inverse * noise * inverse.transpose() * to_link.transpose(),
            shoulder: pose.inverse_transform_point(&shoulder(kin)),
        })
    }

    fn chi_squared(&self, p: &Point3<f64>) -> f64 {
        let lever = p - self.shoulder;
        let e = self.moment.dot(&lever);
        e * e / lever.dot(&(self.covariance * lever)).max(1e-300)
    }
}

/// What the wrong tracked contacts of swinging link-3/4 pushes are (run alone, in release:
/// `cargo test --release -p contact-core --features sim --test shoulder_mirrors -- --ignored --nocapture`).
/// A scored sample (0.3 s into the push until its force falls) is wrong when the tracked point lies more
/// than 1 cm from the truth; it is then on another link, at an exact mirror inside the cone (within 1 cm of
/// one), or elsewhere on the link, where the moments about S summed since the onset with the force free
/// from call to call — all the torques say of a point on links 3–4 whatever the force does — are asked
/// whether they reject it against the truth (Σχ²(p̂) − Σχ²(p) above χ²₂(0.999) = 13.8).
#[test]
#[ignore = "diagnosis: minutes in release"]
fn wrong_tracked_contacts_on_links_3_and_4() {
    let truth_model = common::iiwa_full();
    let model = common::iiwa_2k();
    for link in [3, 4] {
        let protocol = TrackingProtocol {
            links: vec![link],
            seeds: vec![1],
            ..TrackingProtocol::default()
        };
        let pushes = push_truths(truth_model, &protocol);
        let (first, last) = (300, 900);
        let (mut scored, mut wrong, mut other_link, mut at_mirror) = (0, 0, 0, 0);
        let (mut judged, mut rejected) = (0, 0);
        let mut excess = Vec::new();
        let mut mirrored_pushes = 0;
        for push in &pushes {
            let exact: Vec<Point3<f64>> = mirrors(truth_model, push)
                .into_iter()
                .filter(|m| m.inside_cone && m.chi_squared < 13.816)
                .map(|m| m.point_local)
                .collect();
            mirrored_pushes += usize::from(!exact.is_empty());
            let mut estimator =
                contact_core::Estimator::new(model, contact_core::presets::iiwa::config())
                    .expect("valid config");
            let mut kin = Kinematics::new(model);
            let mut terms = Vec::new();
            for (i, (q, tau, _)) in push.samples.iter().enumerate() {
                let Ok(estimate) = estimator.estimate(q, tau) else {
                    continue;
                };
                kin.update(model, q);
                if estimate.kind() != contact_core::Kind::NoContact {
                    terms.extend(MomentTerm::new(&kin, tau, link));
                }
                if !(first..last).contains(&i) {
                    continue;
                }
                scored += 1;
                let Some(tracked) = estimate.tracked() else {
                    continue;
                };
                let pose = kin.link_pose(link);
                let local = pose.inverse_transform_point(&tracked.point);
                if tracked.link == link && (local - push.point_local).norm() <= 0.01 {
                    continue;
                }
                wrong += 1;
                if tracked.link != link {
                    other_link += 1;
                    continue;
                }
                if exact.iter().any(|m| (m - local).norm() <= 0.01) {
                    at_mirror += 1;
                    continue;
                }
                if i % 20 == 0 {
                    let sum = |p: &Point3<f64>| terms.iter().map(|t| t.chi_squared(p)).sum::<f64>();
                    let d = sum(&local) - sum(&push.point_local);
                    judged += 1;
                    rejected += usize::from(d > 13.816);
                    excess.push(d);
                }
            }
        }
        excess.sort_by(f64::total_cmp);
        let median = excess.get(excess.len() / 2).copied().unwrap_or(f64::NAN);
        println!(
            "link {link}: {} pushes ({mirrored_pushes} with an exact mirror inside the cone); of {scored} scored \
             samples {wrong} wrong (> 1 cm): {other_link} on another link, {at_mirror} at an exact mirror, \
             the rest on the link elsewhere — of {judged} of those judged, the moments since the onset reject \
             {rejected} against the truth (median Σχ² excess {median:.0})",
            pushes.len()
        );
    }
}
