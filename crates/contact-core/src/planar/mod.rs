//! The planar contact estimator of chapter 3 (Popov 2023): force and application point on a planar serial
//! arm from its joint torques, in closed form, with the singular cases as sets and their resolution.
//!
//! **Problem** (§1.3.1). An n-joint planar arm with joints at O_i (1.8) is pushed on link k at p with force F.
//! Joint i feels τ_i = (p − O_i) × F for i ≤ k and nothing past k (1.5)–(1.7). Find (F, p) with p on the
//! link's surface polyline Ω_k (1.2)–(1.4) and F inside the friction cone around the inward normal,
//! ∠(n_p, F) ≤ atan μ (1.9).
//!
//! **Closed form** (§3.2). The torques fix F and its action line, not the point on it (Statement 1). Solving
//! the extended system for the wrench [F; M_z] about the joints' centroid gives F and the line in closed form
//! (3.13), (3.8) whenever J^w_k has rank 3 (Statement 2); p is then where the line enters Ω_k inside the cone
//! (3.17)–(3.22).
//!
//! **Singular cases** (§3.3), each reported as its set ([`PlanarEstimator::candidates`], [`PlanarKind`]):
//! - the torques fit several links k_min … k_max (3.35) — forces on links 1–2, and action lines through the
//!   axes of the joints past k_min, which then feel zero torque (Fig. 3.4, Table 3.2);
//! - rank(J^w_k) = 2 (k = 2, collinear joints): a pencil of forces through a vertex M (3.28)–(3.30) and
//!   intervals of the surface (3.37)–(3.44);
//! - rank(J^w_k) = 1 (k = 1): pencils at every point (3.24) and intervals (3.45)–(3.50).
//!
//! **Resolution** (§3.4): Hypotheses 1–3 without history, the two-sample history constrained to the set
//! with it (Hypothesis 4, Algorithms 6–8), and the point nearest the line when noise makes it miss.
//!
//! [`PlanarArm::iiwa`] is the planar KUKA iiwa 14 of Fig. 3.7, its outlines cut from the bundled meshes.
//!
//! `evaluate_planar` (feature `sim`) runs the simulation study of §3.5.1 (Tables 3.7, 3.8): errors,
//! non-intersection rate and time of single estimates on random contacts with torque noise.
//!
//! ```
//! use contact_core::planar::{PlanarArm, PlanarConfig, PlanarEstimator, PlanarKind, Polyline};
//! use nalgebra::Point2;
//! let bar = |l: f64| Polyline::closed(vec![
//!     Point2::new(0.0, -0.05), Point2::new(l, -0.05), Point2::new(l, 0.05), Point2::new(0.0, 0.05),
//! ]);
//! let arm = PlanarArm::new(&[0.4, 0.4, 0.3], vec![bar(0.4), bar(0.4), bar(0.3)], None)?;
//! let mut estimator = PlanarEstimator::new(&arm, PlanarConfig::default());
//! // 10 N pushing down (−y) on the top face of link 3 at 0.15 m along it, with q = (0.3, 0.4, −0.5).
//! let q = [0.3, 0.4, -0.5];
//! let (t1, t2, t3) = (0.3_f64, 0.7_f64, 0.2_f64);
//! let joints = [Point2::new(0.0, 0.0), Point2::new(0.4 * t1.cos(), 0.4 * t1.sin()),
//!     Point2::new(0.4 * t1.cos() + 0.4 * t2.cos(), 0.4 * t1.sin() + 0.4 * t2.sin())];
//! let (c, s) = (t3.cos(), t3.sin());
//! let p = joints[2] + nalgebra::Vector2::new(0.15 * c - 0.05 * s, 0.15 * s + 0.05 * c);
//! let f = nalgebra::Vector2::new(10.0 * s, -10.0 * c);
//! let tau: Vec<f64> = joints.iter().map(|o| (p - o).perp(&f)).collect();
//! let estimate = estimator.estimate(&q, &tau)?;
//! assert_eq!(estimate.kind, PlanarKind::Unique);
//! let contact = estimate.contact.unwrap();
//! assert!((contact.point - p).norm() < 1e-9 && (contact.force - f).norm() < 1e-9);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod application_points;
mod arm;
mod closed_form;
mod estimator;
#[cfg(feature = "sim")]
mod evaluation;
mod history;
mod iiwa;
mod outline;
mod resolution;
mod singular;
mod surface_fit;

pub use application_points::Candidate;
pub use arm::{
    LinkFrame, MAX_SEGMENTS_PER_LINK, PlanarArm, PlanarArmError, Polyline, SurfaceSegment,
};
pub use estimator::{
    PlanarConfig, PlanarConfigError, PlanarContact, PlanarEstimate, PlanarEstimator, PlanarKind,
};
#[cfg(feature = "sim")]
pub use evaluation::{
    PlanarCase, PlanarErrors, PlanarEvaluationError, PlanarProtocol, PlanarRow, TABLE_3_8_SIGMAS,
    evaluate_planar,
};
pub use iiwa::{IIWA_SEGMENTS, PlanarIiwaError};
