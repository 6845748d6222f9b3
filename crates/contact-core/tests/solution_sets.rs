//! Noise-free truth lies in the reported set (§4.3): for contacts on iiwa links 3–7 — random forces in the
//! friction cone, forces along the normal, forces through a joint axis — the nearest candidate point or
//! solution-set segment is within 1 µm of the truth. In the stretched pose q2 = q4 = q6 = 0, where axes 1,
//! 3, 5, 7 coincide and no shoulder point is defined, the exact set is curves on the surface and the estimate
//! reports the faces near them (a surface region, grown within a work budget): the truth lies on or within
//! 5 mm of them unless the estimate says the budget cut the set short. With Table 4.8 noise, the χ²-thick
//! set still holds the truth on the links whose sets are broadest (3–4), even where the budget cuts it, and
//! on links 5–7, where the friction cone cuts it into pieces.

mod common;

use contact_core::evaluation::{Family, LinkSummary, Protocol, evaluate};
use contact_core::sim::{Contact, ForceDirection, Simulator};
use contact_core::{Estimate, Estimator, IIWA_TORQUE_SIGMA, Kinematics, Method};
use nalgebra::Point3;

fn distance_to_segment(p: &Point3<f64>, a: &Point3<f64>, b: &Point3<f64>) -> f64 {
    let ab = b - a;
    let t = if ab.norm_squared() > 0.0 {
        ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + ab * t - p).norm()
}

/// Distance from the truth to the nearest reported member on the true link (0 on a member face).
fn distance_to_set(e: &Estimate, c: &Contact) -> f64 {
    if e.faces()
        .iter()
        .any(|f| f.link == c.link && f.face == c.face)
    {
        return 0.0;
    }
    let points = e
        .candidates()
        .iter()
        .filter(|x| x.link == c.link)
        .map(|x| (x.point - c.point).norm());
    let segments = e
        .segments()
        .iter()
        .filter(|s| s.link == c.link)
        .map(|s| distance_to_segment(&c.point, &s.a, &s.b));
    points.chain(segments).fold(f64::INFINITY, f64::min)
}

#[derive(Clone, Copy, Debug)]
enum Case {
    Random,
    Normal,
    ThroughAxis,
}

#[test]
fn the_truth_is_in_the_reported_set() {
    let model = common::iiwa_2k();
    let config = common::independent();
    let mu = config.friction;
    let mut estimator = Estimator::new(model, config).unwrap();
    let mut sim = Simulator::new(model, 3);
    let mut kin = Kinematics::new(model);
    let mut failures = Vec::new();
    let mut checked = 0;
    for i in 0..2000 {
        let link = 3 + i % 5;
        let case = [Case::Random, Case::Normal, Case::ThroughAxis][(i / 5) % 3];
        let q = sim.random_configuration(0.05);
        let direction = match case {
            Case::Normal => ForceDirection::Normal,
            _ => ForceDirection::FrictionCone { mu },
        };
        let mut contact = sim.contact(&q, link, 100.0, direction).unwrap();
        if let Case::ThroughAxis = case {
            // Aim at the nearest point of axis `link`, if that direction is inside the cone.
            kin.update(model, &q);
            let (o, e) = (kin.joint_origin(link), kin.joint_axis(link));
            let foot = o + e * e.dot(&(contact.point - o));
            let aim = (foot - contact.point).normalize() * 100.0;
            if !contact_core::friction::in_friction_cone(&contact.inward_normal, &aim, mu) {
                continue;
            }
            contact.force = aim;
        }
        let tau = sim.torques(&q, &contact);
        let estimate = estimator.estimate(&q, &tau).unwrap();
        let Some((k_min, k_max)) = estimate.k_range() else {
            continue; // a zero-torque case (Table 4.4): nothing to find
        };
        if !(k_min..=k_max).contains(&link) || link < 3 {
            failures.push(format!("{case:?} link {link}: k-range ({k_min}, {k_max})"));
            continue;
        }
        checked += 1;
        // The truth is a member: the least force of the set is at most its 100 N, up to how the force
        // varies inside a segment between the end forces the set reports.
        let least = estimate.least_force();
        if least.is_none_or(|f| f > 110.0) {
            failures.push(format!(
                "{case:?} link {link}: {:?} least force {least:?} N",
                estimate.kind()
            ));
        }
        let d = distance_to_set(estimate, &contact);
        if d > 1e-6 {
            failures.push(format!(
                "{case:?} link {link}: {:?} {d:.2e} m, {} dropped, {} segments",
                estimate.kind(),
                estimate.dropped(),
                estimate.segments().len()
            ));
        }
    }
    println!(
        "{checked} cases, misses: {:#?}",
        &failures[..failures.len().min(30)]
    );
    assert!(checked > 1000);
    assert!(failures.is_empty());
}

#[test]
fn the_stretched_pose_reports_the_surface_region_around_the_truth() {
    let model = common::iiwa_2k();
    let config = common::independent();
    let mu = config.friction;
    let mut estimator = Estimator::new(model, config).unwrap();
    let mut sim = Simulator::new(model, 4);
    let (mut held, mut cut, mut misses) = (0, 0, Vec::new());
    for i in 0..200 {
        let mut q = sim.random_configuration(0.05);
        (q[1], q[3], q[5]) = (0.0, 0.0, 0.0);
        let link = 4 + i % 4;
        let contact = sim
            .contact(&q, link, 100.0, ForceDirection::FrictionCone { mu })
            .unwrap();
        let tau = sim.torques(&q, &contact);
        let estimate = estimator.estimate(&q, &tau).unwrap();
        let Some((k_min, k_max)) = estimate.k_range() else {
            continue; // a zero-torque case (Table 4.4)
        };
        if !(k_min..=k_max).contains(&link) {
            continue;
        }
        assert_eq!(
            estimate.kind(),
            contact_core::Kind::SurfaceRegion,
            "case {i}"
        );
        let d = distance_to_set(estimate, &contact);
        if d <= 5e-3 {
            held += 1;
        } else if estimate.truncated() || estimate.dropped() > 0 {
            cut += 1;
        } else {
            misses.push(format!(
                "{i} link {link}: {} faces, {d:.2e} m",
                estimate.faces().len()
            ));
        }
    }
    println!(
        "stretched: the truth within 5 mm of the set in {held} cases, {cut} cut short by the budget, \
         misses {misses:#?}"
    );
    // Measured at 194 held, 4 cut short and none missed of 200. Before the thick set crossed bridges: 182
    // held, 8 cut short and 10 missed, pieces of the thin curves of a clean stretched pose on links 6–7
    // that the friction cone cut off from every start.
    assert!(held >= 188, "only {held} cases held the truth");
    assert!(cut <= 8, "{cut} of {held} cut short");
    assert!(misses.len() <= 4, "{held} held, missed: {misses:#?}");
}

/// `contactid eval`'s protocol on `links` (every family, the truth on the full-resolution mesh, Table 4.8
/// noise), the enhanced method's summary over all of them, printed.
fn noisy_protocol(links: &[usize], cases: usize, seed: u64) -> LinkSummary {
    let protocol = Protocol {
        cases,
        links: links.to_vec(),
        families: Family::ALL.to_vec(),
        noise: Some(IIWA_TORQUE_SIGMA.to_vec()),
        force: 100.0,
        mu: 0.5,
        seed,
    };
    let evaluation = evaluate(
        common::iiwa_2k(),
        common::iiwa_full(),
        &common::independent(),
        &[Method::Enhanced],
        &protocol,
    )
    .unwrap();
    let all = evaluation.rows.last().unwrap().clone();
    println!(
        "links {links:?}: the truth within 5 mm of the set in {:.1} % of the detected cases, {:.1} % truncated",
        100.0 * all.covered,
        100.0 * all.truncated
    );
    all
}

#[test]
fn noisy_broad_sets_hold_the_truth_where_the_budget_cuts_them() {
    // Links 3–4: their sets are the broadest, and a quarter to a half of them exceed the face budget.
    let all = noisy_protocol(&[3, 4], 400, 1);
    assert!(all.truncated > 0.1, "{all:?}");
    // Measured at 98.9 % and 99.5 % on links 3 and 4 over `contactid eval`'s 1000 cases. A walk that
    // drained each start's piece before the next one's held 95.7 % and 97.0 %, and 97.2 % here (98.7 % now).
    assert!(all.covered >= 0.98, "{all:?}");
}

#[test]
fn noisy_sets_reach_the_pieces_the_friction_cone_cuts_off() {
    // Links 5–7: there the misses of a walk through members alone were mostly pieces of the set the
    // friction cone had cut off from every start.
    let all = noisy_protocol(&[5, 6, 7], 600, 2);
    // Measured at 97.8 % here (98.6 % over 3000 cases of `contactid eval --links 5,6,7`); without bridges
    // 93.5 % (94.8 %).
    assert!(all.covered >= 0.97, "{all:?}");
}

#[test]
fn on_the_full_resolution_mesh_the_set_is_grown_in_patches_and_holds_the_truth_as_on_the_2k_mesh() {
    // The estimator on the full-resolution surfaces (about 14k faces per link), whose sets are grown over
    // patches of 1/2048 of each link's area: their members cover several faces each, and the set holds the
    // truth and runs out of budget as often as on the 2k mesh, where a patch is one face.
    let full = common::iiwa_full();
    for k in 1..=7 {
        let s = full.surface(k).unwrap();
        assert!(
            s.face_count() > 2048 && s.patch_count() <= 2048 * 5 / 4,
            "link {k}: {s:?}"
        );
        let covered: usize = (0..s.patch_count()).map(|p| s.patch_faces(p).len()).sum();
        assert_eq!(
            covered,
            s.face_count(),
            "link {k}: the patches cut every face once"
        );
    }
    let protocol = Protocol {
        cases: 200,
        links: vec![3, 4],
        families: Family::ALL.to_vec(),
        noise: Some(IIWA_TORQUE_SIGMA.to_vec()),
        force: 100.0,
        mu: 0.5,
        seed: 3,
    };
    let summary = |model| {
        let e = evaluate(
            model,
            full,
            &common::independent(),
            &[Method::Enhanced],
            &protocol,
        )
        .unwrap();
        e.rows.last().unwrap().clone()
    };
    let (coarse, fine) = (summary(common::iiwa_2k()), summary(full));
    println!(
        "covered {:.3} / {:.3}, truncated {:.3} / {:.3} (2k / full)",
        coarse.covered, fine.covered, coarse.truncated, fine.truncated
    );
    assert!(fine.covered >= coarse.covered - 0.02, "{fine:?}");
    assert!(fine.truncated <= coarse.truncated + 0.05, "{fine:?}");
}
