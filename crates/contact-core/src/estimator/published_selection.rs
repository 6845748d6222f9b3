//! The kind of answer every method reports (§4.3.1), and the published methods' selection by the thesis's
//! rules (Hypotheses 5–8) with normalised point likelihoods as their candidates' probabilities.

use super::{Estimator, Method, passes_chi2};
use crate::estimate::{Candidate, Kind, Origin};
use crate::history::Prediction;

impl Estimator<'_> {
    /// The kind of answer (§4.3.1 "Resume of singular cases"), from the geometric candidates and sets:
    /// exact intersections count as unique or multiple, else the smallest rank deficiency of a set decides.
    pub(super) fn classify(&mut self, any_line: bool, k_max: usize) {
        let ambiguous = self.ambiguous_links;
        let region = self.region_links != 0;
        let e = &mut self.estimate;
        let exact = e
            .candidates()
            .iter()
            .filter(|c| {
                matches!(
                    c.origin,
                    Origin::Conventional | Origin::Enhanced | Origin::Approach1
                ) && !c.approximate
                    && ambiguous & (1 << c.link) == 0
            })
            .count();
        // Segments of d = 1 are the noise band of a line that missed the surface: no singular set.
        let set_d = e
            .segments()
            .iter()
            .map(|s| s.rank_deficiency)
            .filter(|&d| d >= 2)
            .min();
        e.kind = match (exact, set_d) {
            (1, _) => Kind::Unique,
            (2.., _) => Kind::Multiple,
            (0, Some(2)) => Kind::PlanePencil,
            (0, Some(_)) => Kind::AmbiguousForce,
            (0, None) if e.n_faces > 0 || region => Kind::SurfaceRegion,
            (0, None) if any_line => Kind::NoIntersection,
            (0, None) if k_max <= 2 || e.len == 0 => Kind::Unidentifiable,
            (0, None) => Kind::NoIntersection,
        };
    }

    /// The published methods' selection (Approach 1 without history: the smallest residual). Candidates
    /// whose residual passes the χ² test ([`passes_chi2`]) come before the others. With a prediction from
    /// history (Hypothesis 8) the nearest to it is selected. Without (Hypotheses 5–7): exact intersections
    /// before approximate (fallback) points, then the largest link index k (the farthest link that explains
    /// the torques), then the smallest residual. Each candidate's probability is its point's likelihood
    /// times its face's area, normalised over the candidates.
    pub(super) fn select(
        &mut self,
        k_min: usize,
        k_max: usize,
        tau: &[f64],
        prediction: Option<&Prediction>,
    ) {
        let n = self.model.n_joints();
        let fails = |c: &Candidate| !passes_chi2(c, n);
        // Approach 1 ranks face centres by residual alone (Algorithm 14, line 21): their discretisation
        // error is what the residual measures.
        let by_residual = self.config.method == Method::Approach1;
        let e = &mut self.estimate;
        e.selected = (0..e.len).min_by(|&a, &b| {
            let (ca, cb) = (&e.candidates[a], &e.candidates[b]);
            let (fa, fb) = (fails(ca), fails(cb));
            let first = fa.cmp(&fb);
            match prediction {
                None if by_residual => ca.residual.total_cmp(&cb.residual),
                Some(p) => first.then(
                    (ca.point - p.point)
                        .norm()
                        .total_cmp(&(cb.point - p.point).norm()),
                ),
                None => first
                    .then(ca.approximate.cmp(&cb.approximate))
                    .then(cb.link.cmp(&ca.link))
                    .then(ca.residual.total_cmp(&cb.residual)),
            }
        });
        self.load_evidence(k_min, k_max, tau);
        let mut total = f64::NEG_INFINITY;
        for c in &mut self.estimate.candidates[..self.estimate.len] {
            let mass = self.evidence[c.link]
                .zip(self.model.surface(c.link))
                .and_then(|(evidence, surface)| {
                    let pose = self.kin.link_pose(c.link);
                    let fit = evidence.fit(
                        &pose.inverse_transform_point(&c.point),
                        &-surface.normal(c.face),
                    )?;
                    Some(fit.log_likelihood + surface.area(c.face).ln())
                });
            c.probability = mass.unwrap_or(f64::NEG_INFINITY);
            total = total.max(c.probability);
        }
        let sum: f64 = self
            .estimate
            .candidates()
            .iter()
            .map(|c| (c.probability - total).exp())
            .sum();
        for c in &mut self.estimate.candidates[..self.estimate.len] {
            c.probability = if sum > 0.0 && total.is_finite() {
                (c.probability - total).exp() / sum
            } else {
                0.0
            };
        }
    }
}
