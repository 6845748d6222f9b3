//! The evidence of every face of the links whose single samples leave the contact point free, summed over the
//! calls of one contact: where the tracker's hypotheses are born when one sample cannot place them.
//!
//! On link k of an arm with k < 5 joints before it, one sample's k torques are fewer than a contact's five
//! parameters (F and the point's two surface coordinates): each sample leaves a curve of the surface (about
//! the shoulder point: the plane through S normal to M_S = r × F, §4.3.1) and the curve turns as the force
//! turns in the link frame. The point lies on all of them. So the log-likelihood of each face, with the
//! force integrated out per sample under its prior (`evidence`), is summed over the calls,
//! L_f(t) = Σ_{s≤t} ln p(τ_s | k, c_f) at the face's centroid c_f, and the faces of largest L_f are where
//! the curves cross.
//!
//! A sum of single-sample likelihoods counts the force prior and the Occam factor once per call; it steers
//! births only. What the calls since the onset hold together — the χ²-thick tracked set, with the prior and
//! the Occam factor counted once — is `tracked_set`, on every link of the k-range and every face.
//!
//! **Bounded work.** A call evaluates every [`STRIDE`]-th face of each such link in the k-range, in turn, so
//! each face is read once per [`STRIDE`] calls; faces are compared by their mean, which estimates
//! L_f(t)/t from the samples that face has seen.

use super::evidence::LinkEvidence;
use crate::model::{MAX_JOINTS, RobotModel};

/// Faces of a link read per call: one in this many.
pub(crate) const STRIDE: usize = 64;
/// Contact parameters one sample must fix to place the point: the force's three and the point's two.
pub(crate) const CONTACT_PARAMETERS: usize = 5;

/// Whether one sample's torques leave a contact on link k free along a curve of its surface: fewer torques
/// than a contact's parameters.
pub(crate) fn leaves_the_point_free(k: usize) -> bool {
    k < CONTACT_PARAMETERS
}

/// Summed log-likelihoods per face, allocated with the estimator.
pub(crate) struct FaceEvidence {
    /// Per link (index k): Σ ln p(τ | k, c_f) and the number of calls that read face f.
    sums: Vec<Vec<f64>>,
    counts: Vec<Vec<u32>>,
    /// Calls since the contact's onset.
    calls: usize,
    empty: bool,
}

/// A face and its mean log-likelihood per call.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ScoredFace {
    pub link: usize,
    pub face: usize,
    pub mean: f64,
}

impl FaceEvidence {
    pub fn new(model: &RobotModel) -> Self {
        let faces = |k: usize| {
            let surface = model.surface(k).filter(|_| leaves_the_point_free(k));
            surface.map_or(0, |s| s.face_count())
        };
        Self {
            sums: (0..=MAX_JOINTS).map(|k| vec![0.0; faces(k)]).collect(),
            counts: (0..=MAX_JOINTS).map(|k| vec![0; faces(k)]).collect(),
            calls: 0,
            empty: true,
        }
    }

    /// The contact ended: the next one sums from nothing.
    pub fn clear(&mut self) {
        if !self.empty {
            self.sums.iter_mut().for_each(|s| s.fill(0.0));
            self.counts.iter_mut().for_each(|c| c.fill(0));
            self.empty = true;
        }
        self.calls = 0;
    }

    /// Adds this call's evidence of its share of faces on the links of `k_range` that have sums.
    pub fn add(
        &mut self,
        model: &RobotModel,
        k_range: (usize, usize),
        mut evidence: impl FnMut(usize) -> Option<LinkEvidence>,
    ) {
        let phase = self.calls % STRIDE;
        self.calls += 1;
        for k in k_range.0..=k_range.1.min(MAX_JOINTS) {
            let (Some(sums), Some(surface)) = (self.sums.get_mut(k), model.surface(k)) else {
                continue;
            };
            if sums.is_empty() {
                continue;
            }
            let Some(link_evidence) = evidence(k) else {
                continue;
            };
            let counts = &mut self.counts[k];
            for face in (phase..sums.len()).step_by(STRIDE) {
                let fit = link_evidence.fit(&surface.centroid(face), &-surface.normal(face));
                if let Some(fit) = fit {
                    sums[face] += fit.log_likelihood;
                    counts[face] += 1;
                    self.empty = false;
                }
            }
        }
    }

    /// Whether a full round over the faces just ended (every face read once more).
    pub fn round_ended(&self) -> bool {
        self.calls > 0 && self.calls.is_multiple_of(STRIDE)
    }

    /// The best `out.len()` faces by mean, at least `spacing` \[m\] apart on one link (centroids, link
    /// frame) and passing `admit`; returns how many were written.
    pub fn best(
        &self,
        model: &RobotModel,
        spacing: f64,
        admit: impl Fn(usize, usize) -> bool,
        out: &mut [ScoredFace],
    ) -> usize {
        let mut len = 0;
        for (k, (sums, counts)) in self.sums.iter().zip(&self.counts).enumerate() {
            let Some(surface) = model.surface(k).filter(|_| !sums.is_empty()) else {
                continue;
            };
            for (face, (&sum, &count)) in sums.iter().zip(counts).enumerate() {
                if count == 0 {
                    continue;
                }
                let mean = sum / f64::from(count);
                // A face no better than the worst of a full list changes nothing: skip it before the
                // costlier tests (most faces, as the list fills with the best).
                let full = len == out.len();
                if full && out[..len].iter().all(|s| s.mean >= mean) || !admit(k, face) {
                    continue;
                }
                let centroid = surface.centroid(face);
                let near = out[..len].iter().position(|s| {
                    s.link == k && (surface.centroid(s.face) - centroid).norm() < spacing
                });
                let candidate = ScoredFace {
                    link: k,
                    face,
                    mean,
                };
                match near {
                    Some(i) if out[i].mean < mean => out[i] = candidate,
                    Some(_) => {}
                    None if len < out.len() => {
                        out[len] = candidate;
                        len += 1;
                    }
                    None => {
                        let worst = (0..len).min_by(|&a, &b| out[a].mean.total_cmp(&out[b].mean));
                        if let Some(w) = worst.filter(|&w| out[w].mean < mean) {
                            out[w] = candidate;
                        }
                    }
                }
            }
        }
        out[..len].sort_unstable_by(|a, b| b.mean.total_cmp(&a.mean));
        len
    }
}
