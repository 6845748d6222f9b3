//! Recording a candidate: refined by Algorithm 13 for the enhanced method, with its residual over all
//! joints; and the history's candidate of Hypothesis 8.

use nalgebra::Matrix6;

use super::surface_fit::weighted_residual;
use super::{Estimator, MAX_SET_FORCE, Method, prior_information};
use crate::estimate::{Candidate, Origin};
use crate::history::Prediction;
use crate::model::LinkSurface;
use crate::refine::{FaceContact, Prior, RefineSettings, refine};

impl Estimator<'_> {
    /// Hypothesis 8: Algorithm 13 from the predicted contact with a prior on it, so that where the torques
    /// leave a set of solutions (d ≥ 2, or several intersections) the one nearest to the prediction wins, and
    /// a held contact's estimate gathers the information of the calls before.
    pub(super) fn candidate_from_prediction(&mut self, prediction: &Prediction, tau: &[f64]) {
        let Some(surface) = self.model.surface(prediction.link) else {
            return;
        };
        let n = self.model.n_joints();
        let settings = RefineSettings {
            max_iterations: self.config.max_refine_iterations,
            tolerance: self.config.refine_tolerance,
            prior: Some(Prior {
                point: prediction.point,
                force: prediction.force,
                information: prior_information(prediction.covariance.as_ref()),
            }),
        };
        let start = FaceContact {
            point: prediction.point,
            force: prediction.force,
            face: prediction.face,
        };
        let k = prediction.link;
        if let Some((c, covariance)) = refine(
            &self.kin,
            surface,
            k,
            tau,
            &self.weights[..n],
            start,
            &settings,
        ) {
            self.push_candidate(k, c, Some(covariance), Origin::History, false, tau);
        }
    }

    /// Records a candidate on link k, refined by Algorithm 13 first when the method is enhanced.
    pub(super) fn add_candidate(
        &mut self,
        k: usize,
        surface: &LinkSurface,
        start: FaceContact,
        conventional_covariance: Option<Matrix6<f64>>,
        approximate: bool,
        tau: &[f64],
    ) {
        let n = self.model.n_joints();
        let refined = match self.config.method {
            Method::Conventional | Method::Approach1 => {
                Some((start, conventional_covariance, Origin::Conventional))
            }
            Method::Enhanced => refine(
                &self.kin,
                surface,
                k,
                tau,
                &self.weights[..n],
                start,
                &RefineSettings {
                    max_iterations: self.config.max_refine_iterations,
                    tolerance: self.config.refine_tolerance,
                    prior: None,
                },
            )
            .filter(|(c, _)| c.force.norm() <= MAX_SET_FORCE)
            .map(|(c, cov)| (c, Some(cov), Origin::Enhanced))
            // Near a kinematic singularity the face-constrained iteration can run off to a force no contact
            // exerts; the unrefined member then stands.
            .or(Some((start, None, Origin::Conventional))),
        };
        if let Some((c, covariance, origin)) = refined {
            self.push_candidate(k, c, covariance, origin, approximate, tau);
        }
    }

    /// Adds a candidate on link k with its residual over all n joints.
    pub(super) fn push_candidate(
        &mut self,
        k: usize,
        c: FaceContact,
        covariance: Option<Matrix6<f64>>,
        origin: Origin,
        approximate: bool,
        tau: &[f64],
    ) {
        let n = self.model.n_joints();
        let residual = weighted_residual(&self.kin, k, &c.point, &c.force, tau, &self.weights[..n]);
        self.estimate.push(Candidate {
            link: k,
            point: c.point,
            force: c.force,
            face: c.face,
            residual,
            covariance,
            origin,
            approximate,
            probability: 0.0,
        });
    }
}
