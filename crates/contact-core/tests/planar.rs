//! The planar estimator of chapter 3 against physics computed here, independently of the crate
//! (`common::planar`): exact recovery, the singular sets of §3.3, the history of Fig. 3.8, noise against
//! Table 3.8 and the time of Table 3.7. Its allocations are counted in `allocations.rs`, arbitrary input in
//! `robustness.rs`.

mod common;

use std::time::Instant;

use common::planar::*;
use contact_core::planar::{
    PlanarArm, PlanarConfig, PlanarContact, PlanarEstimator, PlanarKind, PlanarProtocol, PlanarRow,
    evaluate_planar,
};
use nalgebra::{Point2, Vector2};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Noise-free, every non-singular case on links 3 and 4 is recovered exactly.
#[test]
fn planar_non_singular_cases_are_exact() {
    for arm in [bar_arm(), PlanarArm::iiwa().unwrap()] {
        non_singular_cases_are_exact(&arm);
    }
}

fn non_singular_cases_are_exact(arm: &PlanarArm) {
    let mut estimator = PlanarEstimator::new(arm, PlanarConfig::default());
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for case in 0..2000 {
        let q = random_configuration(&mut rng);
        let truth = random_contact(&mut rng, arm, &q, 3 + case % 2, 0.95);
        let (joints, _) = kinematics(arm, &q);
        let tau = torques(&joints, 4, &truth);
        estimator.clear_history();
        let estimate = estimator.estimate(&q, &tau).unwrap();
        assert_eq!(
            estimate.kind,
            PlanarKind::Unique,
            "case {case}: {truth:?} {estimate:?}"
        );
        let contact = estimate.contact.unwrap();
        assert_eq!(contact.link, truth.link);
        assert!(
            (contact.point - truth.point).norm() < 1e-9,
            "case {case}: {truth:?} {contact:?}"
        );
        assert!(
            (contact.force - truth.force).norm() < 1e-9,
            "case {case}: {truth:?} {contact:?}"
        );
    }
}

/// The truth is a member of the reported set: a point or interval on its link holds it, and where the link's
/// hypothesis gives one force per point, that force is the truth's.
fn assert_truth_in_set(estimator: &PlanarEstimator, truth: &Truth, what: &str) {
    let member = estimator
        .candidates()
        .iter()
        .find(|c| c.link == truth.link && (c.nearest_to(&truth.point) - truth.point).norm() < 1e-9);
    assert!(
        member.is_some(),
        "{what}: {truth:?} not in {:?}",
        estimator.candidates()
    );
    if let Some(force) = estimator.force_at(truth.link, &truth.point) {
        assert!(
            (force - truth.force).norm() < 1e-6 * FORCE,
            "{what}: {force} vs {truth:?}"
        );
    }
}

/// The chosen contact is a member of the set: (p̂, F̂) reproduces the exact torques, τ = J_kᵀ(p̂) F̂ with
/// nothing past its link, p̂ is on its link's outline and F̂ is inside the friction cone there.
fn assert_consistent(arm: &PlanarArm, q: &[f64], tau: &[f64], contact: &PlanarContact, what: &str) {
    let (joints, thetas) = kinematics(arm, q);
    let k = contact.link;
    let scale = 1.0 + tau.iter().fold(0.0_f64, |m, t| m.max(t.abs()));
    for (i, &t) in tau.iter().enumerate() {
        let predicted = if i < k {
            cross(&(contact.point - joints[i]), &contact.force)
        } else {
            0.0
        };
        assert!(
            (predicted - t).abs() < 1e-9 * scale,
            "{what}: τ_{} = {t}, J_kᵀF gives {predicted}",
            i + 1
        );
    }
    let nodes: Vec<Point2<f64>> = arm
        .surface(k)
        .unwrap()
        .nodes()
        .iter()
        .map(|s| joints[k - 1] + rotate(thetas[k - 1], &s.coords))
        .collect();
    let m = nodes.len();
    let area: f64 = (0..m)
        .map(|i| cross(&nodes[i].coords, &nodes[(i + 1) % m].coords))
        .sum();
    let inside_cone = (0..m).any(|i| {
        let (a, b) = (nodes[i], nodes[(i + 1) % m]);
        let d = b - a;
        let t = ((contact.point - a).dot(&d) / d.norm_squared()).clamp(0.0, 1.0);
        let on_segment = (a + t * d - contact.point).norm() < 1e-9;
        let inward = Vector2::new(-d.y, d.x).normalize() * area.signum();
        let angle = cross(&inward, &contact.force)
            .atan2(inward.dot(&contact.force))
            .abs();
        on_segment && angle <= MU.atan() + 1e-9
    });
    assert!(
        inside_cone,
        "{what}: {contact:?} is not on link {k}'s outline inside its cone"
    );
}

/// §3.3.2: forces on links 1 and 2 are explained by links up to 3 (Table 3.2, 1.a and 2.a); the set spans
/// those links and holds the truth — on link 1 as pencils (rank 1), on link 2 as the pencil (rank 2).
#[test]
fn planar_link_index_ambiguity_holds_the_truth() {
    let arm = bar_arm();
    let mut estimator = PlanarEstimator::new(&arm, PlanarConfig::default());
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for case in 0..400 {
        let q = random_configuration(&mut rng);
        let truth = random_contact(&mut rng, &arm, &q, 1 + case % 2, 0.95);
        let (joints, _) = kinematics(&arm, &q);
        let tau = torques(&joints, 4, &truth);
        estimator.clear_history();
        let estimate = estimator.estimate(&q, &tau).unwrap();
        let (k_min, k_max) = estimate.links.unwrap();
        assert_eq!(k_min, truth.link, "case {case}");
        assert_eq!(
            k_max, 3,
            "case {case}: three equations always fit a line through two zero-torque joints"
        );
        assert_truth_in_set(&estimator, &truth, &format!("case {case}"));
        let contact = estimate.contact.unwrap();
        assert_consistent(&arm, &q, &tau, &contact, &format!("case {case}"));
    }
}

/// §3.3.1, Statement 4: with joints 1–4 in line (q₂ = q₃ = 0) J^w_4 has rank 2 and the set is a pencil;
/// the truth is in it with its force.
#[test]
fn planar_collinear_joints_give_a_pencil_holding_the_truth() {
    let arm = bar_arm();
    let mut estimator = PlanarEstimator::new(&arm, PlanarConfig::default());
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for case in 0..400 {
        let q = [
            rng.random_range(-2.0..2.0),
            0.0,
            0.0,
            rng.random_range(-2.0..2.0),
        ];
        let truth = random_contact(&mut rng, &arm, &q, 4, 0.95);
        let (joints, _) = kinematics(&arm, &q);
        let tau = torques(&joints, 4, &truth);
        estimator.clear_history();
        let estimate = estimator.estimate(&q, &tau).unwrap();
        assert_eq!(estimate.links, Some((4, 4)), "case {case}");
        assert_eq!(estimate.kind, PlanarKind::Pencil, "case {case}");
        let contact = estimate.contact.unwrap();
        assert_eq!(contact.rank, 2);
        assert_truth_in_set(&estimator, &truth, &format!("case {case}"));
        assert_consistent(&arm, &q, &tau, &contact, &format!("case {case}"));
    }
}

/// Statement 3 and Fig. 3.2: on a one-link and a two-link arm every contact is singular (rank 1, rank 2);
/// the set holds the truth and Hypotheses 2–3 choose a member of it.
#[test]
fn planar_short_arms_are_rank_deficient_and_hold_the_truth() {
    for (n, kind) in [(1, PlanarKind::Pencils), (2, PlanarKind::Pencil)] {
        let lengths = [0.5, 0.4][..n].to_vec();
        let surfaces = lengths.iter().map(|&l| stadium(l, 0.07, 7)).collect();
        let arm = PlanarArm::new(&lengths, surfaces, None).unwrap();
        let mut estimator = PlanarEstimator::new(&arm, PlanarConfig::default());
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for case in 0..300 {
            let q: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
            let truth = random_contact(&mut rng, &arm, &q, n, 0.95);
            let (joints, _) = kinematics(&arm, &q);
            let tau = torques(&joints, n, &truth);
            estimator.clear_history();
            let estimate = estimator.estimate(&q, &tau).unwrap();
            let what = format!("{n} links, case {case}");
            assert_eq!(estimate.kind, kind, "{what}");
            assert_truth_in_set(&estimator, &truth, &what);
            assert_consistent(&arm, &q, &tau, &estimate.contact.unwrap(), &what);
        }
    }
}

/// Fig. 3.4: a force on link 4 whose action line passes through joints 3 and 4, so τ₃ = τ₄ = 0 and the
/// torques alone say k ∈ {2, 3, 4}. The set holds the truth, and Hypothesis 1 (the link nearest the tool)
/// recovers it.
#[test]
fn planar_action_line_through_joint_axes_holds_the_truth() {
    let arm = bar_arm();
    let mut estimator = PlanarEstimator::new(&arm, PlanarConfig::default());
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for case in 0..400 {
        let mut q = random_configuration(&mut rng);
        // Link 4 turned by less than the cone's half-angle from link 3, so the line O₃O₄ enters link 4's
        // rounded base end inside the cone.
        q[3] = rng.random_range(-0.4..0.4);
        let (joints, _) = kinematics(&arm, &q);
        let direction = (joints[3] - joints[2]).normalize();
        // Where the line O₃O₄ enters link 4's outline pushing along it: on the base cap, whose centre O₄
        // the line passes, so the cap's normal there is along the line and inside any cone.
        let truth = Truth {
            link: 4,
            point: entry_point(&arm, &q, 4, &joints[3], &direction),
            force: FORCE * direction,
        };
        let tau = torques(&joints, 4, &truth);
        assert!(tau[2].abs() < 1e-12 && tau[3].abs() < 1e-12);
        estimator.clear_history();
        let estimate = estimator.estimate(&q, &tau).unwrap();
        assert_eq!(estimate.links, Some((2, 4)), "case {case}");
        assert_eq!(
            estimate.kind,
            PlanarKind::LinkAmbiguous,
            "case {case}: {:?}",
            estimator.candidates()
        );
        assert_truth_in_set(&estimator, &truth, &format!("case {case}"));
        let contact = estimate.contact.unwrap();
        assert_consistent(&arm, &q, &tau, &contact, &format!("case {case}"));
        assert_eq!(contact.link, 4);
        assert!((contact.point - truth.point).norm() < 1e-9, "case {case}");
        assert!((contact.force - truth.force).norm() < 1e-9);
    }
}

/// Table 3.8: (σ N·m, force N, direction deg, position cm, non-intersection %).
const TABLE_3_8: [(f64, f64, f64, f64, f64); 5] = [
    (0.0, 1e-13, 1e-14, 1e-13, 0.0),
    (0.1, 0.41, 0.33, 0.93, 0.0),
    (0.5, 2.08, 1.53, 4.63, 0.51),
    (1.0, 4.23, 2.89, 8.23, 6.86),
    (2.0, 8.31, 5.96, 12.42, 25.51),
];

/// Table 3.8's protocol ([`evaluate_planar`]) with `cases` per level, printed with the thesis's figures.
fn print_noise_table(name: &str, arm: &PlanarArm, cases: usize) -> Vec<PlanarRow> {
    let protocol = PlanarProtocol {
        cases,
        ..PlanarProtocol::thesis(10)
    };
    assert_eq!(protocol.sigmas, TABLE_3_8.map(|row| row.0));
    let rows = evaluate_planar(arm, &protocol).unwrap();
    println!("{name}: {cases} cases per level, |F| = {FORCE} N, μ = {MU}, links 3–4");
    println!(
        "σ N·m | force N (thesis) | direction ° (thesis) | position cm (thesis) | non-int. % (thesis) | fallback % | undetected % | none %"
    );
    for (row, &(sigma, f, d, p, miss)) in rows.iter().zip(&TABLE_3_8) {
        let e = &row.errors;
        println!(
            "{sigma:5.1} | {:7.3e} ({f:5.2}) | {:7.3e} ({d:5.2}) | {:7.3e} ({p:5.2}) | {:6.2} ({miss:5.2}) | {:.2} | {:.3} | {:.2}",
            e.force,
            e.direction,
            100.0 * e.position,
            100.0 * row.non_intersection,
            100.0 * row.fallback,
            100.0 * row.undetected,
            100.0 * row.missing
        );
    }
    rows
}

/// With noise: every detected contact gets an estimate (the non-intersection rate becomes 0), the direction
/// and position errors are no worse than Table 3.8's at every level, and the force amplitude error stays
/// within 25 % of it: it is the same closed form (3.13), whose conditioning depends on the configurations
/// and arm, which the thesis does not give. The cases and torques are [`evaluate_planar`]'s; the physics it
/// draws them from is checked against this file's own by the noise-free row, exact as in
/// `planar_non_singular_cases_are_exact`.
#[test]
fn planar_noise_against_table_3_8_and_no_misses() {
    for (name, arm) in [
        ("stadium arm", bar_arm()),
        ("planar iiwa", PlanarArm::iiwa().unwrap()),
    ] {
        noise_against_table_3_8(name, &arm);
    }
}

fn noise_against_table_3_8(name: &str, arm: &PlanarArm) {
    let rows = print_noise_table(name, arm, 4000);
    for (row, &(sigma, force, direction, position, _)) in rows.iter().zip(&TABLE_3_8).skip(1) {
        let e = &row.errors;
        assert_eq!(
            row.missing, 0.0,
            "σ = {sigma}: detected contacts without an estimate"
        );
        assert!(e.direction <= direction, "σ = {sigma}: {} °", e.direction);
        assert!(
            100.0 * e.position <= position,
            "σ = {sigma}: {} m",
            e.position
        );
        assert!(e.force <= 1.25 * force, "σ = {sigma}: {} N", e.force);
    }
    assert!(rows[2].undetected == 0.0 && rows[1].fallback < rows[2].fallback);
    let exact = &rows[0];
    assert!(exact.errors.cases == exact.cases && exact.fallback == 0.0);
    assert!(exact.errors.position < 1e-9 && exact.errors.force < 1e-9);
}

/// The force amplitude error is the noise the torques carry, not the estimator's: where it picks the true
/// link and its line meets the surface (`Unique`), its mean ||F̂| − |F|| is the first-order floor of any
/// unbiased estimate from τ_1 … τ_k. With θ = [F; M_z] about the base, τ = Aθ + noise, rows
/// a_i = [O_{i,y}, −O_{i,x}, 1] as τ_i = (0 − O_i) × F + M_z (3.1)–(3.2), cov(θ̂) = σ²(AᵀA)⁻¹ (Gauss–Markov: no unbiased linear
/// estimate does better), so |F̂| − |F| ≈ uᵀ(F̂ − F) with u = F/|F| has mean absolute value
/// σ √(2/π) √([u; 0]ᵀ(AᵀA)⁻¹[u; 0]). Averaged over all 10⁴ cases of the protocol (seed 1, as
/// `eval --planar`) the floor is printed next to Table 3.8's figure: it depends on the configurations and the
/// arm, which the thesis does not give.
#[test]
fn planar_force_amplitude_error_is_the_noise_floor() {
    let arm = PlanarArm::iiwa().unwrap();
    let sigma = 0.5;
    let protocol = PlanarProtocol {
        sigmas: vec![0.0, sigma],
        ..PlanarProtocol::thesis(1)
    };
    let cases = protocol.draw(&arm, 1).unwrap();
    let mut estimator = PlanarEstimator::new(&arm, protocol.config(sigma).unwrap());
    let (mut floor_all, mut floor_unique, mut error_unique, mut unique) = (0.0, 0.0, 0.0, 0);
    for case in &cases {
        let (joints, _) = kinematics(&arm, &case.q);
        let normal = joints[..case.link]
            .iter()
            .map(|o| nalgebra::Vector3::new(o.y, -o.x, 1.0))
            .fold(nalgebra::Matrix3::zeros(), |m, a| m + a * a.transpose());
        let u = case.force.normalize();
        let u = nalgebra::Vector3::new(u.x, u.y, 0.0);
        let variance = (u.transpose() * normal.try_inverse().unwrap() * u)[0];
        let floor = sigma * (2.0 / std::f64::consts::PI).sqrt() * variance.sqrt();
        floor_all += floor;
        estimator.clear_history();
        let estimate = estimator.estimate(&case.q, &case.tau).unwrap();
        if let (PlanarKind::Unique, Some(contact)) = (estimate.kind, estimate.contact)
            && contact.link == case.link
        {
            floor_unique += floor;
            error_unique += (contact.force.norm() - case.force.norm()).abs();
            unique += 1;
        }
    }
    let (floor_all, floor_unique, error_unique) = (
        floor_all / cases.len() as f64,
        floor_unique / unique as f64,
        error_unique / unique as f64,
    );
    // The floor is linear in σ: this protocol's at each level of Table 3.8 against the thesis's figure.
    for &(level, thesis, ..) in &TABLE_3_8[1..] {
        let floor = floor_all * level / sigma;
        println!("σ = {level} N·m: floor {floor:.3} N over all cases, Table 3.8: {thesis} N");
    }
    println!(
        "σ = {sigma} N·m: {unique} of {} cases unique on the true link: error {error_unique:.3} N, floor \
         {floor_unique:.3} N",
        cases.len()
    );
    assert!(unique > cases.len() / 2, "{unique}");
    // The standard error of the mean over ~8000 cases is about 1 %.
    assert!(
        (error_unique / floor_unique - 1.0).abs() < 0.05,
        "error {error_unique} N against the floor {floor_unique} N"
    );
}

/// Σ_i (τ_i − [J_k(p)ᵀF]_i)² over the n joints (1.5)–(1.7) of the force at `point` of link `link` that
/// explains `tau` best within the cone of half-angle atan μ about `inward`: the unconstrained least squares
/// if it lies in the cone, else the better of the least squares along its two edges.
fn least_misfit_in_cone(
    joints: &[Point2<f64>],
    tau: &[f64],
    link: usize,
    point: &Point2<f64>,
    inward: &Vector2<f64>,
) -> f64 {
    let rows: Vec<Vector2<f64>> = (0..link)
        .map(|i| {
            let r = point - joints[i];
            Vector2::new(-r.y, r.x)
        })
        .collect();
    let misfit = |f: &Vector2<f64>| -> f64 {
        let near: f64 = rows
            .iter()
            .zip(tau)
            .map(|(a, t)| (t - a.dot(f)).powi(2))
            .sum();
        near + tau[link..].iter().map(|t| t * t).sum::<f64>()
    };
    let normal = rows
        .iter()
        .fold(nalgebra::Matrix2::zeros(), |m, a| m + a * a.transpose());
    let rhs = rows
        .iter()
        .zip(tau)
        .fold(Vector2::zeros(), |b, (a, t)| b + a * *t);
    let half = MU.atan();
    if let Some(f) = normal.try_inverse().map(|inverse| inverse * rhs)
        && f.dot(inward) >= f.norm() * half.cos()
    {
        return misfit(&f);
    }
    [-half, half]
        .iter()
        .map(|&angle| {
            let edge = rotate(angle, inward);
            let along = (rhs.dot(&edge) / edge.dot(&(normal * edge))).max(0.0);
            misfit(&(edge * along))
        })
        .fold(f64::INFINITY, f64::min)
}

/// With noise, a line that misses its link's surface inside the cone (`Nearest`) is answered by the least
/// squares on that surface: no point of the chosen link's outline, with its best force inside the cone,
/// explains the torques better. Checked against a dense search over the outline (400 points per segment,
/// each with its exact best force in the cone, the residual computed from (1.5)–(1.7) here) on the cases
/// whose best fit passes δ_w, where the fallback reports that fit.
#[test]
fn planar_fallback_is_the_least_squares_contact_on_the_surface() {
    let arm = PlanarArm::iiwa().unwrap();
    let sigma = 1.0;
    let config = PlanarConfig::new(MU)
        .unwrap()
        .with_torque_sigma(sigma)
        .unwrap();
    let residual_tolerance = 3.0 * sigma;
    let mut estimator = PlanarEstimator::new(&arm, config);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut checked = 0;
    for case in 0..3000 {
        let q = random_configuration(&mut rng);
        let truth = random_contact(&mut rng, &arm, &q, 3 + case % 2, 1.0);
        let (joints, thetas) = kinematics(&arm, &q);
        let mut tau = torques(&joints, 4, &truth);
        tau.iter_mut()
            .for_each(|t| *t += sigma * gaussian(&mut rng));
        estimator.clear_history();
        let estimate = estimator.estimate(&q, &tau).unwrap();
        let (PlanarKind::Nearest, Some(contact)) = (estimate.kind, estimate.contact) else {
            continue;
        };
        let k = contact.link;
        let (origin, theta) = (joints[k - 1], thetas[k - 1]);
        let searched = arm
            .segments(k)
            .iter()
            .flat_map(|segment| {
                let inward = rotate(theta, &segment.inward);
                (0..=400).map(move |j| {
                    let local = segment.start + (segment.end - segment.start) * (j as f64 / 400.0);
                    (origin + rotate(theta, &local.coords), inward)
                })
            })
            .map(|(p, inward)| least_misfit_in_cone(&joints, &tau, k, &p, &inward))
            .fold(f64::INFINITY, f64::min);
        if searched.sqrt() > residual_tolerance {
            continue;
        }
        let reported: f64 = (0..4)
            .map(|i| {
                let felt = if i < k {
                    cross(&(contact.point - joints[i]), &contact.force)
                } else {
                    0.0
                };
                (tau[i] - felt).powi(2)
            })
            .sum();
        assert!(
            reported <= searched * (1.0 + 1e-9) + 1e-12,
            "case {case}: the fallback's misfit {reported} exceeds the search's {searched}"
        );
        checked += 1;
    }
    assert!(checked >= 50, "only {checked} fallback cases checked");
}

/// Fig. 3.8: a grasped point on link 4 whose action line passes through joint 4 (k ∈ {3, 4}) in three
/// samples, the third with joints 1–4 in line (rank(J^w_k) = 2). Hypothesis 1 and then the history keep
/// link 4, and the two-sample history, constrained to the pencil's set, recovers the truth exactly where
/// the heuristics alone (Hypotheses 2–3) cannot.
#[test]
fn planar_figure_3_8_history_crosses_the_singularity() {
    let arm = bar_arm();
    let mut estimator = PlanarEstimator::new(&arm, PlanarConfig::default());
    // The middle of a segment of link 4's rounded base end, pushing towards joint 4, the cap's centre:
    // along the segment's normal.
    let nodes = arm.surface(4).unwrap().nodes();
    let local = nodes[10] + (nodes[11] - nodes[10]) / 2.0;
    // Link 4 folded back over link 3, so the line also enters link 3's end cap (around joint 4) along its
    // normal: the torques fit a point on link 3 as well as the truth on link 4.
    let poses = [
        [0.4, 0.5, 0.3, 2.2],
        [0.2, 0.25, 0.15, 2.2],
        [0.0, 0.0, 0.0, 2.2],
    ];
    let truth_at = |q: &[f64; 4]| {
        let (joints, thetas) = kinematics(&arm, q);
        let point = joints[3] + rotate(thetas[3], &local.coords);
        let force = FORCE * (joints[3] - point).normalize();
        (
            joints,
            Truth {
                link: 4,
                point,
                force,
            },
        )
    };
    for (t, q) in poses.iter().enumerate() {
        let (joints, truth) = truth_at(q);
        let tau = torques(&joints, 4, &truth);
        let estimate = estimator.estimate(q, &tau).unwrap();
        let contact = estimate.contact.unwrap();
        assert_eq!(estimate.links, Some((3, 4)), "sample {t}");
        assert_eq!(contact.link, 4, "sample {t}");
        assert!(
            (contact.point - truth.point).norm() < 1e-9,
            "sample {t}: {contact:?} {truth:?}"
        );
        assert!(
            (contact.force - truth.force).norm() < 1e-9,
            "sample {t}: {contact:?} {truth:?}"
        );
        assert_truth_in_set(&estimator, &truth, &format!("sample {t}"));
        let expected = if t < 2 {
            PlanarKind::LinkAmbiguous
        } else {
            PlanarKind::Pencil
        };
        assert_eq!(estimate.kind, expected, "sample {t}");
    }
    let (joints, truth) = truth_at(&poses[2]);
    let mut fresh = PlanarEstimator::new(&arm, PlanarConfig::default());
    let alone = fresh
        .estimate(&poses[2], &torques(&joints, 4, &truth))
        .unwrap();
    assert!(
        (alone.contact.unwrap().point - truth.point).norm() > 1e-3,
        "{alone:?}"
    );
}

/// The time of one estimate on the planar iiwa (links 3–4, no history), exact and with 0.5 N·m noise:
/// Table 3.7 reports 0.19 / 0.21 / 0.78 µs (min / mean / max) for the thesis's implementation. Printed with
/// `--nocapture`; the bound only catches a gross regression (the machine is shared).
#[test]
fn planar_estimate_time() {
    let arm = PlanarArm::iiwa().unwrap();
    for sigma in [0.0, 0.5] {
        let config = PlanarConfig::new(MU).unwrap();
        let config = if sigma > 0.0 {
            config.with_torque_sigma(sigma).unwrap()
        } else {
            config
        };
        let mut estimator = PlanarEstimator::new(&arm, config);
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let inputs: Vec<_> = (0..1000)
            .map(|i| {
                let q = random_configuration(&mut rng);
                let truth = random_contact(&mut rng, &arm, &q, 3 + i % 2, 1.0);
                let (joints, _) = kinematics(&arm, &q);
                let mut tau = torques(&joints, 4, &truth);
                tau.iter_mut()
                    .for_each(|t| *t += sigma * gaussian(&mut rng));
                (q, tau)
            })
            .collect();
        // The mean over a loop without clock reads, the quantiles from a second loop timing each call.
        let calls = 200_000;
        let mut checksum = 0.0;
        let start = Instant::now();
        for (q, tau) in inputs.iter().cycle().take(calls) {
            estimator.clear_history();
            let estimate = estimator.estimate(q, tau).unwrap();
            checksum += estimate.contact.map_or(0.0, |c| c.point.x);
        }
        let mean = start.elapsed().as_secs_f64() / calls as f64;
        let mut times: Vec<f64> = inputs
            .iter()
            .cycle()
            .take(calls / 10)
            .map(|(q, tau)| {
                let one = Instant::now();
                estimator.clear_history();
                let estimate = estimator.estimate(q, tau).unwrap();
                checksum += estimate.contact.map_or(0.0, |c| c.point.y);
                one.elapsed().as_secs_f64()
            })
            .collect();
        times.sort_by(f64::total_cmp);
        let quantile = |f: f64| times[((times.len() - 1) as f64 * f) as usize] * 1e6;
        println!(
            "planar estimate (iiwa, σ = {sigma} N·m): mean {:.3} µs over {calls} calls; per call (with a clock \
             read) min {:.2}, median {:.2}, 99.9 % {:.2}, max {:.2} µs; checksum {checksum:.1}",
            mean * 1e6,
            quantile(0.0),
            quantile(0.5),
            quantile(0.999),
            quantile(1.0),
        );
        assert!(mean < 10e-6);
    }
}
