//! The planar estimator of chapter 3 against physics computed here, independently of the crate: joint
//! positions from (1.8), torques τ_i = (p − O_i) × F (1.5)–(1.7), inward normals from each outline's
//! orientation, and the friction cone (1.9).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::time::Instant;

use contact_core::EstimateError;
use contact_core::planar::{
    PlanarArm, PlanarConfig, PlanarContact, PlanarEstimator, PlanarKind, PlanarProtocol, PlanarRow,
    Polyline, evaluate_planar,
};
use nalgebra::{Point2, Vector2};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

struct Counting;

thread_local! {
    /// Allocations made by this thread: the tests run on parallel threads and must not count each other's.
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

const MU: f64 = 0.5;
const FORCE: f64 = 100.0;

/// A convex stadium around the segment [0, L] of radius r, counter-clockwise, 2·(half + 1) nodes.
fn stadium(length: f64, radius: f64, half: usize) -> Polyline {
    let mut nodes = Vec::new();
    for (centre, start) in [(length, -0.5), (0.0, 0.5)] {
        for i in 0..=half {
            let a = std::f64::consts::PI * (start + i as f64 / half as f64);
            nodes.push(Point2::new(centre + radius * a.cos(), radius * a.sin()));
        }
    }
    Polyline::closed(nodes)
}

/// Four links of the iiwa's planar proportions, stadium outlines of 16 segments.
fn bar_arm() -> PlanarArm {
    let lengths = [0.36, 0.42, 0.40, 0.126];
    let surfaces = lengths.iter().map(|&l| stadium(l, 0.07, 7)).collect();
    PlanarArm::new(&lengths, surfaces, None).unwrap()
}

fn cross(a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

fn rotate(theta: f64, v: &Vector2<f64>) -> Vector2<f64> {
    let (s, c) = theta.sin_cos();
    Vector2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

/// O_1 … O_{n+1} and θ_1 … θ_n (1.8).
fn kinematics(arm: &PlanarArm, q: &[f64]) -> (Vec<Point2<f64>>, Vec<f64>) {
    let (mut joints, mut thetas) = (vec![Point2::origin()], Vec::new());
    let mut theta = 0.0;
    for ((qi, offset), length) in q.iter().zip(arm.joint_offsets()).zip(arm.link_lengths()) {
        theta += qi + offset;
        let last = *joints.last().unwrap();
        joints.push(last + rotate(theta, &Vector2::new(*length, 0.0)));
        thetas.push(theta);
    }
    (joints, thetas)
}

/// τ = J_kᵀ(p) F (1.5)–(1.7), zero past k.
fn torques(joints: &[Point2<f64>], n: usize, truth: &Truth) -> Vec<f64> {
    (0..n)
        .map(|i| {
            if i < truth.link {
                cross(&(truth.point - joints[i]), &truth.force)
            } else {
                0.0
            }
        })
        .collect()
}

#[derive(Clone, Copy, Debug)]
struct Truth {
    link: usize,
    point: Point2<f64>,
    force: Vector2<f64>,
}

/// A contact on `link` (from 1), uniform along its outline, with a force of |F| = 100 N whose angle to the
/// inward normal is uniform within `cone_fraction` of atan μ.
fn random_contact(
    rng: &mut ChaCha8Rng,
    arm: &PlanarArm,
    q: &[f64],
    link: usize,
    cone_fraction: f64,
) -> Truth {
    let nodes = arm.surface(link).unwrap().nodes();
    let m = nodes.len();
    let area: f64 = (0..m)
        .map(|i| cross(&nodes[i].coords, &nodes[(i + 1) % m].coords))
        .sum();
    let lengths: Vec<f64> = (0..m)
        .map(|i| (nodes[(i + 1) % m] - nodes[i]).norm())
        .collect();
    let mut u = rng.random_range(0.0..lengths.iter().sum::<f64>());
    let mut i = 0;
    while u > lengths[i] {
        u -= lengths[i];
        i += 1;
    }
    let (a, b) = (nodes[i], nodes[(i + 1) % m]);
    let local = a + (b - a) * (u / lengths[i]).clamp(0.02, 0.98);
    let d = (b - a).normalize();
    let inward = Vector2::new(-d.y, d.x) * area.signum();
    let (joints, thetas) = kinematics(arm, q);
    let angle = cone_fraction * MU.atan() * rng.random_range(-1.0..1.0);
    Truth {
        link,
        point: joints[link - 1] + rotate(thetas[link - 1], &local.coords),
        force: FORCE * rotate(thetas[link - 1] + angle, &inward),
    }
}

/// Where the line through `a` along `d` enters link `link`'s outline at `q` (the crossing whose inward
/// normal has d·n > 0).
fn entry_point(
    arm: &PlanarArm,
    q: &[f64],
    link: usize,
    a: &Point2<f64>,
    d: &Vector2<f64>,
) -> Point2<f64> {
    let (joints, thetas) = kinematics(arm, q);
    let nodes: Vec<Point2<f64>> = arm
        .surface(link)
        .unwrap()
        .nodes()
        .iter()
        .map(|s| joints[link - 1] + rotate(thetas[link - 1], &s.coords))
        .collect();
    let m = nodes.len();
    let area: f64 = (0..m)
        .map(|i| cross(&nodes[i].coords, &nodes[(i + 1) % m].coords))
        .sum();
    (0..m)
        .find_map(|i| {
            let (s, e) = (nodes[i], nodes[(i + 1) % m]);
            let inward = Vector2::new(-(e - s).y, (e - s).x) * area.signum();
            // s + u (e − s) = a + t d.
            let denominator = cross(&(e - s), d);
            let u = cross(&(a - s), d) / denominator;
            ((0.0..=1.0).contains(&u) && d.dot(&inward) > 0.0).then(|| s + u * (e - s))
        })
        .unwrap()
}

/// A configuration whose first three joints are never within 0.1 rad of collinear, so links 3 and 4 have
/// rank(J^w_k) = 3.
fn random_configuration(rng: &mut ChaCha8Rng) -> Vec<f64> {
    (0..4)
        .map(|i| {
            loop {
                let q: f64 = rng.random_range(-2.0..2.0);
                if i != 1 || q.sin().abs() > 0.1 {
                    break q;
                }
            }
        })
        .collect()
}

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

fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    // Box–Muller.
    let (u, v): (f64, f64) = (rng.random_range(f64::EPSILON..1.0), rng.random());
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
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

/// No estimate allocates: 10⁴ calls over unique, singular (all three kinds), noisy, undetected and refused
/// inputs, with and without history.
#[test]
fn planar_estimate_never_allocates() {
    let arm = bar_arm();
    let mut estimator = PlanarEstimator::new(
        &arm,
        PlanarConfig::new(MU)
            .unwrap()
            .with_torque_sigma(0.5)
            .unwrap(),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut inputs = Vec::new();
    for i in 0..10_000 {
        let mut q = random_configuration(&mut rng);
        if i % 5 == 1 {
            (q[1], q[2]) = (0.0, 0.0);
        }
        let truth = random_contact(&mut rng, &arm, &q, 1 + i % 4, 1.0);
        let (joints, _) = kinematics(&arm, &q);
        let mut tau = torques(&joints, 4, &truth);
        match i % 7 {
            0 => tau.iter_mut().for_each(|t| *t += 0.5 * gaussian(&mut rng)),
            1 => tau = vec![0.0; 4],
            2 => tau[1] = f64::NAN,
            3 => tau.push(1.0),
            _ => {}
        }
        inputs.push((q, tau));
    }
    let before = allocations();
    let mut contacts = 0;
    for (i, (q, tau)) in inputs.iter().enumerate() {
        if i % 11 == 0 {
            estimator.clear_history();
        }
        if let Ok(estimate) = estimator.estimate(q, tau) {
            contacts += usize::from(estimate.contact.is_some());
        }
    }
    assert_eq!(allocations() - before, 0);
    assert!(contacts > 5000, "{contacts}");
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

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -5.0f64..5.0,
        2 => -500.0f64..500.0,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(0.0),
        1 => Just(1e300),
        1 => Just(-1e300),
        1 => any::<f64>(),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, ..ProptestConfig::default() })]

    /// Any input gives a typed error or a well-formed estimate, never a panic; the history carries on.
    #[test]
    fn planar_any_input_gives_error_or_estimate(
        q in prop::collection::vec(any_f64(), 0..7),
        tau in prop::collection::vec(any_f64(), 0..7),
        noisy in any::<bool>(),
    ) {
        let arm = bar_arm();
        let config = if noisy { PlanarConfig::new(MU).unwrap().with_torque_sigma(0.5).unwrap() } else { PlanarConfig::default() };
        let mut estimator = PlanarEstimator::new(&arm, config);
        for _ in 0..3 {
            match estimator.estimate(&q, &tau) {
                Ok(e) => {
                    prop_assert!(q.len() == 4 && tau.len() == 4);
                    prop_assert!(q.iter().chain(&tau).all(|v| v.is_finite()));
                    if let Some((k_min, k_max)) = e.links {
                        prop_assert!(1 <= k_min && k_min <= k_max && k_max <= 4);
                    }
                    if let Some(c) = e.contact {
                        prop_assert!((1..=4).contains(&c.link) && (1..=3).contains(&c.rank));
                    }
                    prop_assert!(estimator.candidates().iter().all(|c| (1..=4).contains(&c.link)));
                }
                Err(EstimateError::QLength { expected: 4, got }) => prop_assert_eq!(got, q.len()),
                Err(EstimateError::TauLength { expected: 4, got }) => {
                    prop_assert_eq!(q.len(), 4);
                    prop_assert_eq!(got, tau.len());
                }
                Err(EstimateError::QNotFinite { index, .. }) => prop_assert!(!q[index].is_finite()),
                Err(EstimateError::TauNotFinite { index, .. }) => prop_assert!(!tau[index].is_finite()),
                Err(e) => prop_assert!(false, "unexpected {e:?}"),
            }
        }
    }
}
