//! The enhanced method's decision by evidence, in its stages: the evidence of every link of the k-range
//! (`evidence`), its modes (`modes`), the χ²-thick set grown from them (`thick_set`) and its posterior cut
//! into cells, the most probable selected (`posterior`).

use nalgebra::Point3;

use super::evidence::LinkEvidence;
use super::thick_set::{self, SetContext, Start};
use super::{Estimator, NEW_CONTACT, Stage, modes, posterior, prior_information};
use crate::history::Prediction;
use crate::model::MAX_JOINTS;
use crate::wrench::chi2_bound;

impl Estimator<'_> {
    /// The enhanced method's decision (`modes`, `thick_set`, `posterior`): the surface fit on every link of
    /// the k-range from the geometric candidates and the seed faces, the χ²-thick set grown from those modes
    /// (and from the faces of a region link's curve of exact solutions, `line_hits::CurveStarts`),
    /// its posterior cut into cells — the candidates, most probable first — and the selection of the most
    /// probable. The history's prediction, when there is one, is a prior on the contact point.
    pub(super) fn decide_by_evidence(
        &mut self,
        k_min: usize,
        k_max: usize,
        tau: &[f64],
        prediction: Option<&Prediction>,
    ) {
        let n = self.model.n_joints();
        self.load_evidence(k_min, k_max, tau);
        let bound = chi2_bound(n.saturating_sub(3));
        let stage = Stage {
            model: self.model,
            kin: &self.kin,
            tau,
            weights: &self.weights[..n],
            config: &self.config,
            evidence: &self.evidence,
            region_links: self.region_links,
        };
        modes::collect(&stage, self.estimate.candidates(), bound, &mut self.modes);
        let set = SetContext::new(&stage, self.modes.as_slice(), bound);
        let mode_starts = self.modes.as_slice().iter().map(|m| Start {
            link: m.link,
            face: m.face,
            forced: true,
        });
        let seed_starts = self.modes.seed_starts[..self.modes.n_seed_starts]
            .iter()
            .map(|&(link, face)| Start {
                link,
                face,
                forced: false,
            });
        let curve_starts =
            self.curve_starts.faces[..self.curve_starts.len]
                .iter()
                .map(|&(link, face)| Start {
                    link,
                    face,
                    forced: false,
                });
        let truncated = thick_set::grow(
            &set,
            mode_starts.chain(curve_starts).chain(seed_starts),
            &mut self.thick_set,
            &mut self.estimate,
        );
        // The history's prior on the point, against the uniform prior over the k-range's area: a Gaussian
        // about the prediction, mixed with the chance that the touch ended and another began within one
        // call — so that evidence of a new contact elsewhere outweighs it instead of being held off by it.
        let area: f64 = (k_min..=k_max)
            .filter_map(|k| self.model.surface(k))
            .map(|s| s.total_area())
            .sum();
        let history_information = prediction.map(|p| {
            let information = prior_information(p.covariance.as_ref());
            let point = information.fixed_view::<3, 3>(3, 3).into_owned();
            // The Gaussian's density on the surface over the uniform one: A λ̄ / 2π, λ̄ the mean information.
            let peak = area * point.trace() / (3.0 * std::f64::consts::TAU);
            (p.point, point, peak)
        });
        let log_prior = |_: usize, x: &Point3<f64>| {
            history_information.map_or(0.0, |(p, information, peak)| {
                let d = x - p;
                let gaussian = peak * (-0.5 * d.dot(&(information * d))).exp();
                (NEW_CONTACT + (1.0 - NEW_CONTACT) * gaussian).ln()
            })
        };
        let len = self.modes.len;
        let log_mass = posterior::rank(
            self.model,
            &self.kin,
            &mut self.modes.modes[..len],
            bound,
            &self.thick_set.log_mass,
            &self.thick_set.parent,
            log_prior,
            &mut self.posterior,
            &mut self.estimate,
        );
        self.estimate.log_evidence = log_mass - area.ln();
        self.estimate.truncated = truncated;
        posterior::candidates(
            &stage,
            self.modes.as_slice(),
            &self.posterior,
            &mut self.estimate,
        );
    }

    /// The evidence of each link of the k-range that has a surface.
    pub(super) fn load_evidence(&mut self, k_min: usize, k_max: usize, tau: &[f64]) {
        let n = self.model.n_joints();
        self.evidence = [None; MAX_JOINTS + 1];
        for k in k_min.max(1)..=k_max.min(n) {
            if self.model.surface(k).is_some() {
                self.evidence[k] = Some(LinkEvidence::new(
                    &self.kin,
                    tau,
                    &self.weights[..n],
                    k,
                    self.force_model,
                ));
            }
        }
    }
}
