//! The posterior over the faces of the links whose single samples leave the contact point free, given every
//! call since the contact's onset: one Kalman filter over the force per face (a Rao–Blackwellised
//! point-mass filter over the surface). Where the tracker's hypotheses are born when one sample cannot
//! place them.
//!
//! On link k of an arm with k < 5 joints before it, one sample's k torques are fewer than a contact's five
//! parameters (F and the point's two surface coordinates): each sample leaves a curve of the surface (about
//! the shoulder point: the plane through S normal to M_S = r × F, §4.3.1) and the curve turns as the force
//! turns in the link frame. The point lies on all of them, and the force walks slowly from call to call.
//!
//! **Model.** The tracker's own (`contact_tracking`): a point p fixed on the link, the force F_s (link frame)
//! a random walk F_s = F_{s−1} + w_s, w_s ~ N(0, σ_w² I) ([`FORCE_DRIFT`]), starting from the force prior
//! N(0, σ_F² I), and τ_s = J_k(p)ᵀF_s + ε_s (1.11). Given p the model is linear and Gaussian in F, so a
//! Kalman filter over F gives the exact marginal likelihood ln p(τ_1..t | k, p) — the force prior and the
//! Occam factor counted once per contact, the force's steadiness counted at every call. Evaluated at every
//! face's centroid, it is the posterior over the faces under the uniform prior by area,
//! ln P(f | τ_1..t) = ln A_f + ln p(τ_1..t | k, c_f) + const. The friction cone (1.17) enters as in the
//! tracker: after each update the force's mean goes to its nearest point in the cone, so that a face whose
//! force must leave the cone pays in the calls that follow.
//!
//! **Blocks.** The filter steps once per [`BLOCK`] calls, with the force held over the block and the walk's
//! variance of the block's calls added before: the block's calls are then one quadratic in the wrench
//! (the evidence G, h, t summed over them, `LinkEvidence::add`), so a face's step costs what one call's does,
//! r(F) = t − 2 bᵀF + FᵀNF with N = B(p)ᵀ G B(p), b = B(p)ᵀ h (`evidence`). With the prior N(m, S̄) of the
//! block (S̄ = S + B σ_w² I, Λ = S̄⁻¹) the step is
//!
//! ```text
//! S' = (N + Λ)⁻¹,   m' = m + S' g,   g = b − N m,
//! ln p(block | p, earlier) = −½ [r(m) − gᵀ S' g] − ½ ln det(S̄) − ½ ln det(N + Λ).
//! ```
//!
//! **Bounded work.** A call adds its evidence to the block's sums of each filtered link (one 6×6 update
//! each) and steps its share of the faces, so that every face takes the block before within the next
//! [`BLOCK`] calls: about (faces of the filtered links)/[`BLOCK`] face steps per call. The filtered links are
//! those of the k-range at the onset on which a sample leaves the point free; a link the k-range leaves
//! later is dropped (its torques rule it out).
//!
//! **Pruning.** A face whose log posterior falls more than [`PRUNED`] = 1000 below the best face's at the
//! end of a step is no longer stepped, so that the work follows the faces the calls still allow rather than
//! the mesh: a point a few centimetres off the curve a call allows misses its torques by σ or more, a
//! block of such calls costs it tens to hundreds of nats, and within a few blocks most of a link's faces
//! are that far behind. Births read the [`FACE_BIRTHS`](super::contact_tracking) best faces and weigh them
//! within ±ln 10³ of the most probable hypothesis's face (`contact_tracking`), so a pruned face changes
//! nothing unless every block after it gained it a thousand nats on the best; its score is then reported as
//! that floor. On `contactid eval-tracking --search-every 32` (60 pushes a link) the tracked point's
//! medians are the same within 0.6 mm on links 4–7, swinging or still (link 3's 71.6 → 68.2 mm swinging,
//! link 4's p90 102.6 → 107.0 mm), where a floor of 100 costs links 3 and 4 several millimetres; the
//! instructions of `Estimator::estimate` over a 10 s `random` log go down by 15 % (2350 M → 1994 M).

use nalgebra::{Matrix3, Point3, Vector3};

use super::evidence::{ForceModel, LinkEvidence};
use super::hypothesis_update::FORCE_DRIFT;
use crate::model::{LinkSurface, MAX_JOINTS, RobotModel};
use crate::numerics::Spd3;

/// Calls per step of the filter: a force held over 32 ms, within the walk's 1.1 N over the block, and a
/// face's step every 32 calls.
pub(crate) const BLOCK: usize = 32;
/// Contact parameters one sample must fix to place the point: the force's three and the point's two.
pub(crate) const CONTACT_PARAMETERS: usize = 5;
/// How far below the best face's log posterior, at the end of a step, a face is pruned: no longer stepped
/// (module docs, **Pruning**).
const PRUNED: f64 = 1000.0;

/// Whether one sample's torques leave a contact on link k free along a curve of its surface: fewer torques
/// than a contact's parameters.
pub(crate) fn leaves_the_point_free(k: usize) -> bool {
    k < CONTACT_PARAMETERS
}

/// One face's filter: the force's mean and covariance (link frame) after the blocks it has taken, and the
/// log marginal likelihood of their calls.
#[derive(Clone, Copy, Debug)]
struct FaceState {
    force: Vector3<f64>,
    covariance: Matrix3<f64>,
    log_marginal: f64,
    /// ln A_f, the face's prior by area (up to the constant of the links' total area).
    log_area: f64,
    /// Fell more than [`PRUNED`] behind the best face at the end of a step: no longer stepped.
    pruned: bool,
}

impl FaceState {
    /// The face's log posterior, ln A_f + ln p(τ_1..t | k, c_f), up to a constant shared by the filtered
    /// faces (module docs).
    fn score(&self) -> f64 {
        self.log_marginal + self.log_area
    }
}

/// A face and its log posterior (up to a constant shared by the filtered faces).
#[derive(Clone, Copy, Debug)]
pub(crate) struct ScoredFace {
    pub link: usize,
    pub face: usize,
    pub score: f64,
    /// The face's force mean, link frame.
    pub force: Vector3<f64>,
}

/// The filters of every face of the links that leave the point free, allocated with the estimator.
pub(crate) struct FaceFilter {
    /// Per link (index k): the filter of each face; empty for links a sample places the point on.
    faces: Vec<Vec<FaceState>>,
    /// The links filtered in this contact.
    filtered: [bool; MAX_JOINTS + 1],
    /// The evidence summed over the block under way, and over the block the faces are taking.
    block: [Option<LinkEvidence>; MAX_JOINTS + 1],
    block_calls: usize,
    taking: [Option<LinkEvidence>; MAX_JOINTS + 1],
    taking_calls: usize,
    /// The next face (link, face) to take `taking`; `None` when every face has.
    cursor: Option<(usize, usize)>,
    /// Steps every face of the filtered links has taken, and whether the last one just completed.
    steps: usize,
    step_ended: bool,
    /// The best face's log posterior at the end of the last step, and how far below it a face is pruned
    /// ([`PRUNED`]).
    best_score: f64,
    pruned_below: f64,
    /// Face steps per call, and the force prior's variance σ_F².
    share: usize,
    prior_variance: f64,
    calls: usize,
}

impl FaceFilter {
    pub fn new(model: &RobotModel, force_model: ForceModel) -> Self {
        let surface = |k: usize| model.surface(k).filter(|_| leaves_the_point_free(k));
        let unset = |s: &LinkSurface, face: usize| FaceState {
            force: Vector3::zeros(),
            covariance: Matrix3::zeros(),
            log_marginal: 0.0,
            log_area: s.area(face).ln(),
            pruned: false,
        };
        let faces: Vec<Vec<FaceState>> = (0..=MAX_JOINTS)
            .map(|k| {
                surface(k).map_or_else(Vec::new, |s| {
                    (0..s.face_count()).map(|f| unset(s, f)).collect()
                })
            })
            .collect();
        let total: usize = faces.iter().map(Vec::len).sum();
        Self {
            faces,
            filtered: [false; MAX_JOINTS + 1],
            block: [None; MAX_JOINTS + 1],
            block_calls: 0,
            taking: [None; MAX_JOINTS + 1],
            taking_calls: 0,
            cursor: None,
            steps: 0,
            step_ended: false,
            best_score: f64::NEG_INFINITY,
            pruned_below: PRUNED,
            share: total.div_ceil(BLOCK),
            prior_variance: 1.0 / force_model.prior_information,
            calls: 0,
        }
    }

    /// The contact ended: the next one starts from the prior.
    pub fn clear(&mut self) {
        self.filtered = [false; MAX_JOINTS + 1];
        self.block = [None; MAX_JOINTS + 1];
        self.block_calls = 0;
        self.cursor = None;
        self.steps = 0;
        self.step_ended = false;
        self.calls = 0;
    }

    /// Adds this call's evidence and steps this call's share of faces; `k_range` is the call's.
    pub fn add(
        &mut self,
        model: &RobotModel,
        k_range: (usize, usize),
        mut evidence: impl FnMut(usize) -> Option<LinkEvidence>,
    ) {
        self.step_ended = false;
        for k in 0..=MAX_JOINTS {
            let onset = self.calls == 0 && k_range.0 <= k && k <= k_range.1;
            if onset && !self.faces[k].is_empty() {
                self.filtered[k] = true;
            }
            if k < k_range.0 {
                self.filtered[k] = false;
            }
        }
        self.calls += 1;
        for k in 0..=MAX_JOINTS {
            if !self.filtered[k] {
                continue;
            }
            let Some(call) = evidence(k) else {
                continue;
            };
            match &mut self.block[k] {
                Some(sum) => sum.add(&call),
                empty => *empty = Some(call),
            }
        }
        self.block_calls += 1;
        self.step_share(model);
        if self.cursor.is_none() && self.block_calls >= BLOCK {
            self.taking = self.block;
            self.taking_calls = self.block_calls;
            self.block = [None; MAX_JOINTS + 1];
            self.block_calls = 0;
            self.cursor = Some((0, 0));
        }
    }

    /// Whether every face just took one more block.
    pub fn step_ended(&self) -> bool {
        self.step_ended
    }

    /// Steps up to `share` faces through the block they are taking.
    fn step_share(&mut self, model: &RobotModel) {
        let walk = self.taking_calls as f64 * FORCE_DRIFT * FORCE_DRIFT;
        let first = self.steps == 0;
        let under_way = self.cursor.is_some();
        let mut left = self.share;
        while let Some((k, face)) = self.cursor {
            if left == 0 {
                return;
            }
            let count = self.faces[k].len();
            let (Some(evidence), true, Some(surface)) =
                (self.taking[k], self.filtered[k], model.surface(k))
            else {
                // A link without this block's evidence is not followed: its faces would fall behind the
                // others' (and in the first step keep a contact before's states).
                self.filtered[k] = false;
                self.cursor = next_link(k, &self.faces);
                continue;
            };
            let end = count.min(face + left);
            for f in face..end {
                let state = &mut self.faces[k][f];
                if first {
                    *state = FaceState {
                        force: Vector3::zeros(),
                        covariance: Matrix3::from_diagonal_element(self.prior_variance),
                        log_marginal: 0.0,
                        pruned: false,
                        ..*state
                    };
                } else if state.pruned {
                    continue;
                }
                step(
                    state,
                    &evidence,
                    &surface.centroid(f),
                    &-surface.normal(f),
                    walk,
                );
            }
            left -= end - face;
            self.cursor = if end == count {
                next_link(k, &self.faces)
            } else {
                Some((k, end))
            };
        }
        // The cursor ran off the last link on this call: every face has taken the block.
        if under_way {
            self.steps += 1;
            self.step_ended = true;
            self.prune();
        }
    }

    /// Marks the faces more than `pruned_below` behind the best at the end of a step, and keeps the best
    /// score.
    fn prune(&mut self) {
        let filtered = &self.filtered;
        let live = self
            .faces
            .iter()
            .enumerate()
            .filter(|(k, _)| filtered[*k])
            .flat_map(|(_, states)| states.iter().filter(|s| !s.pruned));
        self.best_score = live.map(FaceState::score).fold(f64::NEG_INFINITY, f64::max);
        let floor = self.best_score - self.pruned_below;
        for (k, states) in self.faces.iter_mut().enumerate() {
            if !filtered[k] {
                continue;
            }
            for state in states.iter_mut() {
                // A NaN score (an undefined step) is left as it was: −∞ already.
                if state.score() < floor {
                    state.pruned = true;
                }
            }
        }
    }

    /// The best `out.len()` faces by log posterior, at least `spacing` \[m\] apart on one link (centroids,
    /// link frame) and passing `admit`; returns how many were written. Faces are compared only when each has
    /// taken the same blocks, at the end of a step.
    pub fn best(
        &self,
        model: &RobotModel,
        spacing: f64,
        admit: impl Fn(usize, usize) -> bool,
        out: &mut [ScoredFace],
    ) -> usize {
        let mut len = 0;
        if self.steps == 0 {
            return 0;
        }
        for (k, states) in self.faces.iter().enumerate() {
            let Some(surface) = model.surface(k).filter(|_| self.filtered[k]) else {
                continue;
            };
            for (face, state) in states.iter().enumerate().filter(|(_, s)| !s.pruned) {
                let score = state.score();
                // A face no better than the worst of a full list changes nothing: skip it before the
                // costlier tests (most faces, as the list fills with the best).
                let full = len == out.len();
                if !score.is_finite()
                    || full && out[..len].iter().all(|s| s.score >= score)
                    || !admit(k, face)
                {
                    continue;
                }
                let centroid = surface.centroid(face);
                let near = out[..len].iter().position(|s| {
                    s.link == k && (surface.centroid(s.face) - centroid).norm() < spacing
                });
                let candidate = ScoredFace {
                    link: k,
                    face,
                    score,
                    force: state.force,
                };
                match near {
                    Some(i) if out[i].score < score => out[i] = candidate,
                    Some(_) => {}
                    None if len < out.len() => {
                        out[len] = candidate;
                        len += 1;
                    }
                    None => {
                        let worst = (0..len).min_by(|&a, &b| out[a].score.total_cmp(&out[b].score));
                        if let Some(w) = worst.filter(|&w| out[w].score < score) {
                            out[w] = candidate;
                        }
                    }
                }
            }
        }
        out[..len].sort_unstable_by(|a, b| b.score.total_cmp(&a.score));
        len
    }

    /// The log posterior of `face` of link k (as [`best`](Self::best) scores it), if k is filtered.
    pub fn score(&self, k: usize, face: usize) -> Option<f64> {
        // Only a filtered link's faces are scored (a link is filtered only if it has faces), and only once
        // every face has taken a step.
        if self.filtered.get(k) != Some(&true) || self.steps == 0 {
            return None;
        }
        let state = self.faces.get(k)?.get(face)?;
        // A pruned face's score is at most the floor it fell under.
        let score = if state.pruned {
            self.best_score - self.pruned_below
        } else {
            state.score()
        };
        Some(score).filter(|s| s.is_finite())
    }
}

/// The first face of the link after k that has faces, if any.
fn next_link(k: usize, faces: &[Vec<FaceState>]) -> Option<(usize, usize)> {
    (k + 1..faces.len())
        .find(|&next| !faces[next].is_empty())
        .map(|next| (next, 0))
}

/// One face's filter through a block of calls whose summed evidence is `evidence` (module docs), with the
/// walk's variance `walk` of the block's calls; `inward` is the face's inward normal. A step that is
/// undefined (non-finite or singular) leaves the face impossible.
fn step(
    state: &mut FaceState,
    evidence: &LinkEvidence,
    point: &Point3<f64>,
    inward: &Vector3<f64>,
    walk: f64,
) {
    let predicted = state.covariance + Matrix3::from_diagonal_element(walk);
    let stepped = (|| {
        let prior = Spd3::factor(&predicted, 0.0)?;
        let information = prior.inverse();
        let (normal, rhs, total) = evidence.quadratic(point);
        let posterior = Spd3::factor(&(normal + information), 0.0)?;
        let m = state.force;
        let gradient = rhs - normal * m;
        let step = posterior.solve(&gradient);
        let residual = (total - 2.0 * rhs.dot(&m) + m.dot(&(normal * m))).max(0.0);
        let log_block =
            -0.5 * (residual - gradient.dot(&step)) - 0.5 * (prior.log_det() + posterior.log_det());
        let covariance = posterior.inverse();
        let force = evidence.nearest_in_cone(inward, &(m + step));
        let finite =
            log_block.is_finite() && force.iter().chain(covariance.iter()).all(|x| x.is_finite());
        finite.then_some(FaceState {
            force,
            covariance: (covariance + covariance.transpose()) * 0.5,
            log_marginal: state.log_marginal + log_block,
            ..*state
        })
    })();
    *state = stepped.unwrap_or(FaceState {
        log_marginal: f64::NEG_INFINITY,
        ..*state
    });
}

#[cfg(test)]
mod tests {
    use nalgebra::{DMatrix, DVector};

    use super::*;
    use crate::kinematics::Kinematics;
    use crate::sim::Simulator;
    use crate::{IIWA_TORQUE_SIGMA, RobotModel};

    /// Call s of a contact at the centroid of `face` of link k while the arm swings about `start` (so the
    /// link frames turn under the calls): its exact torques, the kinematics in `kin`. The force steps by
    /// `step` per block and axis.
    fn swinging_contact(
        model: &RobotModel,
        kin: &mut Kinematics,
        start: &[f64],
        (k, face): (usize, usize),
        s: usize,
        step: f64,
    ) -> [f64; 7] {
        let q: Vec<f64> = start
            .iter()
            .enumerate()
            .map(|(j, q)| q + 0.3 * (0.05 * s as f64 * (1.0 + j as f64 * 0.3)).sin())
            .collect();
        kin.update(model, &q);
        let point = kin.link_pose(k) * model.surface(k).unwrap().centroid(face);
        let force =
            Vector3::new(40.0, -20.0, 30.0) + Vector3::new(step, step, -step) * (s / BLOCK) as f64;
        let mut tau = [0.0; 7];
        kin.joint_torques(k, &point, &force, &mut tau);
        tau
    }

    /// Pruning leaves what births read: at the end of every step, against the filter that steps every face,
    /// the faces still stepped hold the same states to the bit, the best face is the same, and every face
    /// no longer stepped stays more than half of [`PRUNED`] behind the best (a face's lag wanders by tens
    /// of nats from block to block); and within a few blocks most faces are no longer stepped (here 153
    /// of 3994 after twelve blocks). The second and third births may differ: `best` keeps faces apart
    /// greedily, in the order it meets them, and a face it no longer meets can change which of two near
    /// ones it keeps.
    #[test]
    fn pruning_keeps_the_best_faces_and_steps_only_those_the_calls_allow() {
        let model = RobotModel::iiwa14_2k().unwrap();
        let mut sim = Simulator::new(&model, 5);
        let mut kin = Kinematics::new(&model);
        let weights = IIWA_TORQUE_SIGMA.map(|s| 1.0 / (s * s));
        let forces = ForceModel {
            cone: (-1.0, 0.0),
            ..ForceModel::new(100.0, 0.5)
        };
        let mut pruning = FaceFilter::new(&model, forces);
        let mut every = FaceFilter::new(&model, forces);
        every.pruned_below = f64::INFINITY;
        let start = sim.random_configuration(0.0);
        let unscored = ScoredFace {
            link: 0,
            face: 0,
            score: f64::NEG_INFINITY,
            force: Vector3::zeros(),
        };
        let mut closest = f64::INFINITY;
        for s in 0..12 * BLOCK {
            // A steady push and the sensors' noise: the filter's own model.
            let mut tau = swinging_contact(&model, &mut kin, &start, (4, 640), s, 0.0);
            sim.add_noise(&mut tau, &IIWA_TORQUE_SIGMA);
            for filter in [&mut pruning, &mut every] {
                filter.add(&model, (3, 7), |k| {
                    Some(LinkEvidence::new(&kin, &tau, &weights, k, forces))
                });
            }
            if !pruning.step_ended() {
                continue;
            }
            let (mut kept, mut all) = ([unscored; 3], [unscored; 3]);
            pruning.best(&model, 0.02, |_, _| true, &mut kept);
            every.best(&model, 0.02, |_, _| true, &mut all);
            assert_eq!(
                (kept[0].link, kept[0].face, kept[0].score),
                (all[0].link, all[0].face, all[0].score)
            );
            for k in 3..=4 {
                for (f, state) in pruning.faces[k].iter().enumerate() {
                    let reference = every.faces[k][f];
                    let score = reference.score();
                    if state.pruned {
                        closest = closest.min(every.best_score - score);
                    }
                    assert!(
                        !state.pruned || score < every.best_score - PRUNED / 2.0,
                        "link {k} face {f} pruned, now at {score} against the best {}",
                        every.best_score
                    );
                    assert!(
                        state.pruned
                            || (state.log_marginal, state.force, state.covariance)
                                == (
                                    reference.log_marginal,
                                    reference.force,
                                    reference.covariance
                                ),
                        "link {k} face {f}"
                    );
                }
            }
        }
        let (live, faces) = (3..=4).fold((0, 0), |(live, faces), k| {
            let states = &pruning.faces[k];
            (
                live + states.iter().filter(|s| !s.pruned).count(),
                faces + states.len(),
            )
        });
        println!("{live} of {faces} faces of links 3–4 still stepped; closest {closest}");
        assert!(live * 10 < faces, "{live} of {faces} faces still stepped");
    }

    /// The filter's log marginal of a face is the Gaussian density of every torque since the onset under
    /// its model, computed directly: τ (stacked over the calls) ~ N(0, Σ_τ + A C Aᵀ), A_s = J_k(p)ᵀ R_s for
    /// the link's rotation R_s at call s, and C the covariance of the link-frame force over the blocks
    /// (cov(F_i, F_j) = (σ_F² + min(i, j) B σ_w²) I, block i counted from 1), up to the constant of Σ_τ.
    #[test]
    fn a_face_s_log_marginal_is_the_gaussian_density_of_the_torques_since_the_onset() {
        let model = RobotModel::iiwa14_2k().unwrap();
        let mut sim = Simulator::new(&model, 3);
        let mut kin = Kinematics::new(&model);
        let weights = IIWA_TORQUE_SIGMA.map(|s| 1.0 / (s * s));
        let prior_sigma = 150.0;
        // A cone that admits every force: no projection, so the filter must equal the density exactly.
        let forces = ForceModel {
            cone: (-1.0, 0.0),
            ..ForceModel::new(prior_sigma, 0.5)
        };
        let mut filter = FaceFilter::new(&model, forces);
        let start = sim.random_configuration(0.0);
        let blocks = 2;
        let calls = 3 * BLOCK;
        let (mut rows, mut torques) = (Vec::new(), Vec::new());
        let probe = [(3, 17), (3, 1200), (4, 640)];
        for s in 0..calls {
            // A contact at the first probe whose force steps by 5 N per block, plus a deterministic
            // stand-in for noise: the walk's share of the density is then far above the tolerance.
            let mut tau = swinging_contact(&model, &mut kin, &start, probe[0], s, 5.0);
            for (i, t) in tau.iter_mut().enumerate() {
                *t += 0.3 * ((s * 7 + i) as f64 * 0.7).sin();
            }
            filter.add(&model, (3, 7), |k| {
                Some(LinkEvidence::new(&kin, &tau, &weights, k, forces))
            });
            if s < blocks * BLOCK {
                rows.push(
                    probe
                        .map(|(k, f)| {
                            let pose = kin.link_pose(k);
                            let point = pose * model.surface(k).unwrap().centroid(f);
                            let rotation = pose.rotation.to_rotation_matrix().into_inner();
                            let mut a = DMatrix::zeros(7, 3);
                            for i in 1..=k {
                                let row =
                                    kin.point_jacobian_column(i, &point).transpose() * rotation;
                                a.row_mut(i - 1).copy_from(&row);
                            }
                            a
                        })
                        .to_vec(),
                );
                torques.extend_from_slice(&tau);
            }
        }
        // The third block is complete but not yet taken: the faces have taken the first two.
        assert_eq!(filter.steps, blocks);
        let (n, t) = (7, blocks * BLOCK);
        let walk = BLOCK as f64 * FORCE_DRIFT * FORCE_DRIFT;
        let tau = DVector::from_column_slice(&torques);
        let mut direct = Vec::new();
        for (j, _) in probe.iter().enumerate() {
            let mut a = DMatrix::zeros(n * t, 3 * blocks);
            for (s, call) in rows.iter().enumerate() {
                a.view_mut((n * s, 3 * (s / BLOCK)), (n, 3))
                    .copy_from(&call[j]);
            }
            let mut c = DMatrix::zeros(3 * blocks, 3 * blocks);
            for i in 0..blocks {
                for l in 0..blocks {
                    let v = prior_sigma * prior_sigma + (i.min(l) + 1) as f64 * walk;
                    for d in 0..3 {
                        c[(3 * i + d, 3 * l + d)] = v;
                    }
                }
            }
            let mut cov = &a * c * a.transpose();
            for s in 0..t {
                for i in 0..n {
                    cov[(n * s + i, n * s + i)] += 1.0 / weights[i];
                }
            }
            let log_det_noise: f64 = (0..t * n).map(|r| -(weights[r % n]).ln()).sum();
            let cholesky = cov.cholesky().unwrap();
            let quadratic = tau.dot(&cholesky.solve(&tau));
            let log_det = 2.0 * cholesky.l().diagonal().iter().map(|d| d.ln()).sum::<f64>();
            direct.push(-0.5 * quadratic - 0.5 * (log_det - log_det_noise));
        }
        for (j, &(k, f)) in probe.iter().enumerate() {
            let filtered = filter.faces[k][f].log_marginal;
            assert!(
                (filtered - direct[j]).abs() < 1e-6,
                "link {k} face {f}: filter {filtered} against {}",
                direct[j]
            );
        }
    }
}
