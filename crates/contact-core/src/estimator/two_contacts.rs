//! Two contacts (Algorithm 16, §4.5.2; `Config::multiple_contacts`): contacts appear one after another, and
//! the first does not move or change while the second acts. As published (tracking off), the previous
//! call's selection is held and subtracted when a call's selection fails its χ² test.
//!
//! **With tracking**, the first's point stays fixed on its link and its force fixed in the world
//! ([`HeldContact`]).
//!
//! A tracked contact that has settled (`contact_tracking`) and stops explaining the call's torques — its
//! residual at the carried point and force fails χ²(n) at 99.9 % — may have been joined by a second. It
//! becomes the pending first for [`PENDING_CALLS`] calls (the second may still be under its detection
//! thresholds, and the bank, taking the sum in, soon has no settled hypothesis): its torques J_a(p_a)ᵀF_a
//! are subtracted — the first as it was before the second's rise (the tracker's snapshots), or as it was
//! held before if the second faded out and back — and the rest r = τ − J_aᵀF_a is identified as one
//! contact. If a contact explains r within its χ² test, is not the first itself (another link, or farther
//! than a cell), and explains more of r than noise would by χ²(5) at 99.9 % (the likelihood ratio of its
//! five parameters), the first is held and the tracker starts over on r, following the second. While one
//! is held, every call:
//!
//! - the second ends (r under the detection thresholds for [`QUIET_CALLS`] calls in a row; meanwhile the
//!   held contact answers alone): the first is followed alone again, from where it was held;
//! - the first ends (the tracker's settled second explains τ but not r): the second is followed alone on τ;
//! - neither explains (r's contact fails its test for [`UNEXPLAINED_CALLS`] calls in a row): the track starts
//!   over from τ;
//! - no contact at all (every |τ_i| under its threshold): both end;
//! - else the estimate is the second, tracked on r, and [`Estimate::held`](crate::Estimate::held) the first.

use nalgebra::{Matrix3, Point3, Vector3};

use super::Estimator;
use super::contact_tracking::Track;
use super::posterior::CELL_RADIUS;
use crate::estimate::{Candidate, Kind, Origin};
use crate::kinematics::Kinematics;
use crate::model::MAX_JOINTS;
use crate::wrench::chi2_bound;

/// Calls in a row in which the torques the held contact leaves are not explained by one contact, after
/// which the two are given up and the track starts over from the call's torques: the first ended while
/// the second had not settled, or a third joined.
const UNEXPLAINED_CALLS: usize = 50;

/// Calls a settled contact that stopped explaining the torques is kept as the first of two, while no second
/// is found in the torques it leaves: a second contact's 0.1 s rise passes the detection thresholds within.
const PENDING_CALLS: usize = 200;

/// Calls in a row in which the torques the held contact leaves stay under the detection thresholds before
/// the second counts as ended: a second rising or falling through them dips under on noise.
const QUIET_CALLS: usize = 50;

/// A settled contact that stopped explaining the torques, kept as the first of two (`PENDING_CALLS`).
#[derive(Clone, Copy, Debug)]
pub(super) struct Pending {
    first: HeldContact,
    calls_left: usize,
}

/// A contact the tracker had settled on, held while a second one is tracked on the torques it leaves
/// (Algorithm 16: contacts appear one after another, and the first stays as it was before the second
/// appeared). Its point stays fixed on its link and its force fixed in the world — as the thesis's example,
/// a load's weight at the flange, and a hand pushing its way. Not re-estimated meanwhile: with both forces
/// free, the torques trade one against the other (two links' Jacobians share most of their rows), and the
/// held force drifts off by tens of newtons in a second.
#[derive(Clone, Copy, Debug)]
pub(crate) struct HeldContact {
    /// The hypothesis as held: link, face, point (link frame) and its covariance.
    track: Track,
    /// World frame, and its covariance.
    force: Vector3<f64>,
    force_covariance: Matrix3<f64>,
}

impl HeldContact {
    pub(super) fn new(track: &Track, kin: &Kinematics) -> Self {
        let rotation = kin
            .link_pose(track.link)
            .rotation
            .to_rotation_matrix()
            .into_inner();
        Self {
            track: *track,
            force: rotation * track.force,
            force_covariance: rotation
                * track.covariance.fixed_view::<3, 3>(0, 0)
                * rotation.transpose(),
        }
    }

    /// Its point in the world frame at the configuration `kin` holds.
    fn point(&self, kin: &Kinematics) -> Point3<f64> {
        kin.link_pose(self.track.link) * self.track.point
    }

    /// τ − J_k(p)ᵀF: the torques the held contact leaves to others, into `rest`.
    pub fn subtract(&self, kin: &Kinematics, tau: &[f64], rest: &mut [f64]) {
        kin.joint_torques(self.track.link, &self.point(kin), &self.force, rest);
        for (r, t) in rest.iter_mut().zip(tau) {
            *r = t - *r;
        }
    }

    /// Whether `other` is the same contact: its link, within a cell radius.
    pub fn same_as(&self, other: &HeldContact, kin: &Kinematics) -> bool {
        self.track.link == other.track.link
            && (self.point(kin) - other.point(kin)).norm() <= CELL_RADIUS
    }

    /// Whether `c` is this contact itself — its link, within a cell radius — rather than another one.
    pub fn is(&self, kin: &Kinematics, c: &Candidate) -> bool {
        c.link == self.track.link && (self.point(kin) - c.point).norm() <= CELL_RADIUS
    }

    /// As the estimate's held candidate, with the residual of both contacts together.
    pub fn candidate(&self, kin: &Kinematics, residual: f64) -> Candidate {
        Candidate {
            link: self.track.link,
            point: self.point(kin),
            force: self.force,
            face: self.track.face,
            residual,
            covariance: None,
            origin: Origin::History,
            approximate: false,
            probability: 1.0,
        }
    }

    /// As a hypothesis of the bank at the configuration `kin` holds, settled.
    pub(super) fn track(&self, kin: &Kinematics, born: usize) -> Track {
        let rotation = kin
            .link_pose(self.track.link)
            .rotation
            .to_rotation_matrix()
            .into_inner();
        let mut covariance = self.track.covariance;
        covariance.fixed_view_mut::<3, 2>(0, 3).fill(0.0);
        covariance.fixed_view_mut::<2, 3>(3, 0).fill(0.0);
        covariance
            .fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(rotation.transpose() * self.force_covariance * rotation));
        Track {
            force: rotation.transpose() * self.force,
            covariance,
            log_weight: 0.0,
            born,
            ..self.track
        }
    }
}

impl Estimator<'_> {
    /// Algorithm 16 as published (tracking off), on a call whose selection fails its χ² test: the previous
    /// call's selection (the history's latest) is subtracted and the rest identified as one contact. If that
    /// explains the rest, the estimate is the second with the first as [`Estimate::held`](crate::Estimate::held)
    /// and true is returned; otherwise the single-contact estimate of `tau` stands.
    pub(super) fn split_held_selection(&mut self, tau: &[f64]) -> bool {
        let n = self.model.n_joints();
        let Some(held) = self.history.latest(&self.kin) else {
            return false;
        };
        let mut rest = [0.0; MAX_JOINTS];
        self.kin
            .joint_torques(held.link, &held.point, &held.force, &mut rest[..n]);
        for (r, t) in rest[..n].iter_mut().zip(tau) {
            *r = t - *r;
        }
        if self.identify(&rest[..n], false) && self.explained() {
            let residual = self.estimate.selected().map_or(0.0, |c| c.residual);
            self.estimate.held = Some(Candidate {
                link: held.link,
                point: held.point,
                force: held.force,
                face: held.face,
                residual,
                covariance: None,
                origin: Origin::History,
                approximate: false,
                probability: 1.0,
            });
            return true;
        }
        self.identify(tau, true);
        false
    }

    /// One call of two-contact tracking on `tau` (module docs).
    pub(super) fn track_two_contacts(&mut self, tau: &[f64]) {
        let n = self.model.n_joints();
        let mut rest = [0.0; MAX_JOINTS];
        if self.below_thresholds(tau) {
            // No contact at all, so neither is held: the track ends as for one contact.
            self.held = None;
            self.pending = None;
            self.restored = None;
            self.track(tau);
            return;
        }
        if let Some(held) = self.held {
            held.subtract(&self.kin, tau, &mut rest[..n]);
            let released = self.tracker_explains(tau) && !self.tracker_explains(&rest[..n]);
            if released {
                self.held = None;
                self.track(tau);
                return;
            }
            if self.below_thresholds(&rest[..n]) {
                self.quiet += 1;
                if self.quiet > QUIET_CALLS {
                    self.held = None;
                    self.tracker.restore(&held, &self.kin);
                    self.restored = Some(held);
                    self.track(tau);
                } else {
                    self.answer_held_alone(&held, tau, &rest[..n]);
                }
                return;
            }
            self.quiet = 0;
            self.track(&rest[..n]);
            if self.explained() {
                self.unexplained = 0;
            } else {
                self.unexplained += 1;
            }
            if self.unexplained > UNEXPLAINED_CALLS {
                self.held = None;
                self.tracker.clear();
                self.track(tau);
                return;
            }
            let residual = self.estimate.selected().map_or(0.0, |c| c.residual);
            self.estimate.held = Some(held.candidate(&self.kin, residual));
            return;
        }
        // A settled contact that stops explaining the torques is kept as the first for a while: the second
        // may still be under its detection thresholds, and the bank loses its settled hypothesis meanwhile.
        let settled = self.tracker.hold(&self.kin);
        if let Some(settled) = settled {
            // The first as it was held before, if this is it: the track has since taken in the calls in
            // which the second faded in or out.
            let first = self
                .restored
                .filter(|r| r.same_as(&settled, &self.kin))
                .unwrap_or(settled);
            if self.tracker_explains(tau) {
                self.pending = None;
            } else if self.pending.is_none() {
                self.pending = Some(Pending {
                    first,
                    calls_left: PENDING_CALLS,
                });
            }
        }
        if let Some(Pending { first, calls_left }) = self.pending {
            first.subtract(&self.kin, tau, &mut rest[..n]);
            // Algorithm 16's test as a likelihood ratio: the second's five parameters must explain more of
            // the rest than χ²(5) at 99.9 % allows for noise (and the first's own error).
            let unexplained = self.weighted_square(&rest[..n]);
            let second = self.identify(&rest[..n], false)
                && self.explained()
                && self.estimate.selected().is_some_and(|c| {
                    !first.is(&self.kin, c) && unexplained - c.residual > chi2_bound(5)
                });
            if second {
                self.tracker.clear();
                self.unsearched = 0;
                self.update_tracker(&rest[..n]);
                let residual = self.estimate.selected().map_or(0.0, |c| c.residual);
                self.estimate.held = Some(first.candidate(&self.kin, residual));
                self.held = Some(first);
                self.pending = None;
                self.unexplained = 0;
                self.quiet = 0;
                return;
            }
            self.pending = (calls_left > 1).then_some(Pending {
                first,
                calls_left: calls_left - 1,
            });
        }
        self.track(tau);
    }

    /// The estimate of a call whose torques the held contact explains alone while the second may be fading
    /// in or out (`QUIET_CALLS`): the held contact is the one candidate, its k-range the call's, and the
    /// second's bank waits.
    fn answer_held_alone(&mut self, held: &HeldContact, tau: &[f64], rest: &[f64]) {
        let residual = self.weighted_square(rest);
        let range = self.k_range_of(tau);
        self.estimate.clear();
        self.estimate.kind = Kind::Unique;
        self.estimate.k_range = range.map(|r| (r.k_min, r.k_max));
        self.estimate.push(held.candidate(&self.kin, residual));
        self.estimate.selected = Some(0);
    }

    /// Whether the tracker's settled contact explains `tau` at its carried point and force, within
    /// χ²(n) at 99.9 %; false while none is settled.
    fn tracker_explains(&self, tau: &[f64]) -> bool {
        self.tracker
            .settled_residual(&self.tracking_input(tau))
            .is_some_and(|r| r <= chi2_bound(self.model.n_joints()))
    }
}
