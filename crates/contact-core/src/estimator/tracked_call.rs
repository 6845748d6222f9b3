//! One call with the contact tracker (`Config::tracking`): the tracker alone on a contact it explains between
//! single-sample searches (`Config::search_every`), or the single-sample identification with the tracker fed
//! its candidates; and whether the call's contact explains its torques.

use nalgebra::Point3;

use super::contact_tracking::{EvidenceCache, TrackingInput, link_evidence};
use super::evidence::ForceModel;
use super::surface_fit::weighted_residual;
use super::{Estimator, passes_chi2};
use crate::estimate::{Candidate, Estimate, MAX_CANDIDATES, Origin, PLAUSIBLE};
use crate::kinematics::Kinematics;
use crate::model::{MAX_JOINTS, RobotModel};
use crate::wrench::chi2_bound;

impl Estimator<'_> {
    /// One tracked call of a single contact on `tau`: the tracker alone on a contact it explains, or the
    /// single-sample identification with the tracker fed its candidates (the single sample runs without
    /// Hypothesis 8's prior: the tracker carries the calls before forward, and the prior would count their
    /// evidence twice). Returns whether a contact was detected; without one the track ends.
    pub(super) fn track(&mut self, tau: &[f64]) -> bool {
        if self.follow_tracked_contact(tau) {
            return true;
        }
        self.unsearched = 0;
        if !self.identify(tau, false) {
            self.tracker.clear();
            self.searched_points.clear();
            return false;
        }
        self.update_tracker(tau);
        self.searched_points.record(&self.kin, &self.estimate);
        true
    }

    /// What the tracker reads of a call with torques `tau`.
    pub(super) fn tracking_input<'a>(&'a self, tau: &'a [f64]) -> TrackingInput<'a> {
        tracking_input(self.model, &self.kin, &self.weights, self.force_model, tau)
    }

    /// The tracker through a searched call's candidates on `tau`, into the estimate.
    pub(super) fn update_tracker(&mut self, tau: &[f64]) {
        let input = tracking_input(self.model, &self.kin, &self.weights, self.force_model, tau);
        self.tracker.update(&input, &mut self.estimate);
    }

    /// Whether the estimate's contact explains the call's torques: the selected candidate passes the χ²
    /// test, or the tracker followed its contact alone (which it does only within that test).
    pub(super) fn explained(&self) -> bool {
        let n = self.model.n_joints();
        !self.estimate.searched() || self.estimate.selected().is_some_and(|c| passes_chi2(c, n))
    }

    /// The tracker alone between single-sample searches (`Config::search_every`): when its most probable
    /// hypothesis, past its first calls, explains the torques within the χ² test of n joints at 99.9 % and a
    /// contact is detected, the estimate is the bank's; otherwise nothing happens and the full call runs.
    /// Returns whether it answered.
    fn follow_tracked_contact(&mut self, tau: &[f64]) -> bool {
        let n = self.model.n_joints();
        if self.unsearched + 1 >= self.config.search_every.max(1) {
            return false;
        }
        let input = tracking_input(self.model, &self.kin, &self.weights, self.force_model, tau);
        let mut evidence = [None; MAX_JOINTS + 1];
        let explained = self
            .tracker
            .followed_residual(&input, &mut evidence)
            .is_some_and(|r| r <= chi2_bound(n));
        // The k-range only where the tracker answers: a call it does not explain is searched, and the
        // search finds its own.
        let Some(range) = explained.then(|| self.k_range_of(tau)).flatten() else {
            return false;
        };
        self.tracker.answer_alone(
            &input,
            (range.k_min, range.k_max),
            &self.searched_points,
            &mut evidence,
            &mut self.estimate,
        );
        self.unsearched += 1;
        true
    }
}

/// The plausible candidates (probability at least [`PLAUSIBLE`]) of the last single-sample search, their
/// points in their links' frames. On the calls the tracker answers alone (`Config::search_every`) each is
/// refitted at the call's torques and joins the estimate after the tracked contact: where a sample leaves
/// the point free along a curve, the bank can sit on the wrong part of it with a force the sample's other
/// members do not need, and the force limits read the least force of them all (`Estimate::least_force`),
/// as on a searched call.
#[derive(Clone, Copy, Debug)]
pub(super) struct SearchedPoints {
    /// (link, face, point in the link frame, the search's probability).
    points: [(usize, usize, Point3<f64>, f64); MAX_CANDIDATES],
    len: usize,
}

impl Default for SearchedPoints {
    fn default() -> Self {
        Self {
            points: [(0, 0, Point3::origin(), 0.0); MAX_CANDIDATES],
            len: 0,
        }
    }
}

impl SearchedPoints {
    /// None recorded: the track ended.
    fn clear(&mut self) {
        self.len = 0;
    }

    /// The searched `estimate`'s plausible candidates, their points moved into their links' frames.
    fn record(&mut self, kin: &Kinematics, estimate: &Estimate) {
        self.len = 0;
        for c in estimate
            .candidates()
            .iter()
            .filter(|c| c.probability >= PLAUSIBLE)
        {
            let local = kin.link_pose(c.link).inverse_transform_point(&c.point);
            self.points[self.len] = (c.link, c.face, local, c.probability);
            self.len += 1;
        }
    }

    /// Each recorded point with the force inside its face's cone that best explains the call's torques there
    /// (`evidence`: the call's links' evidence so far), into `estimate` after what it holds (as many as it
    /// has room for).
    pub(super) fn refit(
        &self,
        input: &TrackingInput,
        evidence: &mut EvidenceCache,
        estimate: &mut Estimate,
    ) {
        for &(link, face, local, probability) in &self.points[..self.len] {
            let (Some(surface), Some(link_evidence)) = (
                input.model.surface(link).filter(|s| face < s.face_count()),
                link_evidence(evidence, input, link),
            ) else {
                continue;
            };
            let Some(fit) = link_evidence.fit(&local, &-surface.normal(face)) else {
                continue;
            };
            let pose = input.kin.link_pose(link);
            let (point, force) = (pose * local, pose.rotation * fit.force);
            estimate.push(Candidate {
                link,
                point,
                force,
                face,
                residual: weighted_residual(
                    input.kin,
                    link,
                    &point,
                    &force,
                    input.tau,
                    input.weights,
                ),
                covariance: None,
                origin: Origin::LastSearch,
                approximate: true,
                probability,
            });
        }
    }
}

/// What the tracker reads of a call with torques `tau`, from the estimator's fields it reads rather than
/// from the estimator: so the tracker, beside them, can be borrowed mutably to write the estimate.
fn tracking_input<'a>(
    model: &'a RobotModel,
    kin: &'a Kinematics,
    weights: &'a [f64; MAX_JOINTS],
    force_model: ForceModel,
    tau: &'a [f64],
) -> TrackingInput<'a> {
    TrackingInput {
        model,
        kin,
        tau,
        weights: &weights[..model.n_joints()],
        force_model,
    }
}
