//! Where the torques since a contact's onset put its point when nothing is assumed of how its force evolves:
//! the yardstick the tracker is measured against on the links whose single samples leave the point free,
//! for arms whose first three axes meet at a shoulder point S (the iiwa's, the Panda's).
//!
//! About S the first three torques fix the moment M_S = (p − S) × F of a contact anywhere beyond link 2
//! (§4.3.1: the first three rows of (4.2) read e_iᵀM_S = τ_i; `solution_set`), whatever the force. So every
//! call s constrains the point,
//! in the frame of the touched link k, where the point is fixed:
//!
//! ```text
//! e_s(p) = m_sᵀ(p − s_s) = 0,   m_s = R_kᵀ M_S(s),  s_s = S in the frame of link k.
//! ```
//!
//! Given p, M_S fixes F up to its component along p − S, and the rows beyond the third (link 4's τ₄) then fix
//! that component: with the force free from call to call they say nothing more about p, so e_s is all that
//! a call says of the point on links 3 and 4. With the torques' noise Σ_τ, M_S has the covariance
//! C_s = E⁻¹ Σ_τ E⁻ᵀ (E the rows e_iᵀ), and e_s(p) the variance v_s(p) = (p − s_s)ᵀ R_kᵀC_sR_k (p − s_s), so
//!
//! ```text
//! χ²(p) = Σ_s e_s(p)² / v_s(p)
//! ```
//!
//! is, at each point, the least over every call's force of the calls' squared deviations (the profile of
//! the force out of the likelihood of the moments). It is summed at every face centroid of the link (a
//! yardstick, not an estimator: its cost is the faces' per call), and the centroid of least χ² is what
//! a batch estimator that assumes nothing of the force's evolution answers. Where the force turns in the link
//! frame (the arm moves under a push, the hand turns it) the planes e_s(p) = 0 turn with it and the least
//! closes in on the line from S through the contact; along that line a longer lever with a smaller force
//! gives the same moment, so only the force's own evolution, its prior or its cone, which the yardstick
//! ignores, can tell them apart. Where the force does not turn (a still arm, a steady hand) the least lies
//! anywhere on one curve. No confidence set is drawn from χ²: with a free force per call the nuisance
//! parameters grow with the calls (Neyman and Scott's problem), and differences of χ² are not χ²(2).

use nalgebra::{Matrix3, Point3, Vector3};

use crate::kinematics::Kinematics;
use crate::model::LinkSurface;
use crate::solution_set::shoulder_point;

/// The summed shoulder constraints of one contact on one link, at its face centroids.
#[derive(Clone, Debug)]
pub(crate) struct ShoulderInformation<'s> {
    link: usize,
    surface: &'s LinkSurface,
    /// The contact's true point (link frame), which the answer is measured against.
    truth: Point3<f64>,
    /// χ² at each face centroid.
    at_faces: Vec<f64>,
    calls: usize,
}

/// One call's constraint e(p) = mᵀ(p − s) = 0 on a contact of link k, in the link's frame.
#[derive(Clone, Copy, Debug)]
struct MomentTerm {
    /// R_kᵀ M_S.
    moment: Vector3<f64>,
    /// R_kᵀ C R_k, the covariance of `moment`.
    covariance: Matrix3<f64>,
    shoulder: Point3<f64>,
}

impl MomentTerm {
    /// The call at configuration `kin` with torques `tau` of noise σ `sigma` on link k ≥ 3; `None` where the
    /// first three axes do not meet or are dependent (the stretched pose's q₂ = 0 aligns axes 1 and 3), or a
    /// number is not finite.
    fn new(kin: &Kinematics, tau: &[f64], sigma: &[f64], link: usize) -> Option<Self> {
        let (shoulder, t, sigma) = (shoulder_point(kin)?, tau.get(..3)?, sigma.get(..3)?);
        if link < 3 || link > kin.n_joints() {
            return None;
        }
        let rows = Matrix3::from_rows(&[
            kin.joint_axis(1).transpose(),
            kin.joint_axis(2).transpose(),
            kin.joint_axis(3).transpose(),
        ]);
        let inverse = rows.try_inverse()?;
        let noise = Matrix3::from_diagonal(&Vector3::new(
            sigma[0] * sigma[0],
            sigma[1] * sigma[1],
            sigma[2] * sigma[2],
        ));
        let pose = kin.link_pose(link);
        let to_link = pose.rotation.to_rotation_matrix().into_inner().transpose();
        let moment = to_link * inverse * Vector3::new(t[0], t[1], t[2]);
        let covariance = to_link * inverse * noise * inverse.transpose() * to_link.transpose();
        let finite = moment
            .iter()
            .chain(covariance.iter())
            .all(|x| x.is_finite());
        finite.then(|| Self {
            moment,
            covariance,
            shoulder: pose.inverse_transform_point(&shoulder),
        })
    }

    /// e(p)²/v(p) at `p` (link frame); 0 at the shoulder itself.
    fn chi_squared(&self, p: &Point3<f64>) -> f64 {
        let lever = p - self.shoulder;
        let variance = lever.dot(&(self.covariance * lever));
        let e = self.moment.dot(&lever);
        if variance > 0.0 {
            e * e / variance
        } else {
            0.0
        }
    }
}

impl<'s> ShoulderInformation<'s> {
    /// The constraints of a contact at `truth` (link frame) on link k ≥ 3, whose surface is `surface`; none
    /// summed yet.
    pub fn new(link: usize, surface: &'s LinkSurface, truth: Point3<f64>) -> Self {
        Self {
            link,
            surface,
            truth,
            at_faces: vec![0.0; surface.face_count()],
            calls: 0,
        }
    }

    /// Adds the call at configuration `kin` with torques `tau` of noise σ `sigma` (see [`MomentTerm::new`]).
    pub fn add(&mut self, kin: &Kinematics, tau: &[f64], sigma: &[f64]) {
        let Some(term) = MomentTerm::new(kin, tau, sigma, self.link) else {
            return;
        };
        for (f, chi) in self.at_faces.iter_mut().enumerate() {
            *chi += term.chi_squared(&self.surface.centroid(f));
        }
        self.calls += 1;
    }

    /// Distance from the true point of the centroid of least χ² \[m\]; `None` before the first call.
    pub fn least_error(&self) -> Option<f64> {
        if self.calls == 0 {
            return None;
        }
        let (nearest, _) = self
            .at_faces
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(b.1))?;
        Some((self.surface.centroid(nearest) - self.truth).norm())
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;

    use super::*;
    use crate::RobotModel;

    /// Noise-free torques of a fixed contact at 400 poses that turn the link (0.4 s of a swing at 1 kHz):
    /// the true point has χ² 0 and the least, and as the force turns in the link frame the centroids of
    /// small χ² close in on the line from S through it (S is fixed in link 3's frame), which is all the
    /// moments can tell: along that line a longer lever and a smaller force give the same moment. After one
    /// call they lie along a whole curve.
    #[test]
    fn turning_poses_narrow_a_link_3_contact_to_its_line_through_the_shoulder() {
        let model = RobotModel::iiwa14_2k().expect("bundled model");
        let surface = model.surface(3).expect("link 3 has a surface");
        let face = surface.face_count() / 3;
        let point = surface.centroid(face);
        let inward = -surface.normal(face);
        let sigma = [0.8, 0.8, 0.5, 0.5, 0.1, 0.1, 0.1];
        let world_force = Vector3::new(20.0, -30.0, 40.0);
        let mut kin = Kinematics::new(&model);
        let mut calls = |n: usize| {
            let mut information = ShoulderInformation::new(3, surface, point);
            for step in 0..n {
                let t = step as f64 * 0.005;
                let q = [
                    0.3 + t,
                    0.8 - 0.5 * t,
                    0.2 + 0.7 * t,
                    -1.0 + 0.3 * t,
                    0.0,
                    0.5,
                    0.0,
                ];
                kin.update(&model, &q);
                let pose = kin.link_pose(3);
                // A force fixed in the world turns in the link frame as the link turns; it pushes in.
                let mut force = world_force;
                if pose.inverse_transform_vector(&force).dot(&inward) < 0.0 {
                    force = -force;
                }
                let mut tau = [0.0; 7];
                kin.joint_torques(3, &(pose * point), &force, &mut tau);
                information.add(&kin, &tau, &sigma);
            }
            let shoulder = shoulder_point(&kin).expect("the iiwa has a shoulder point");
            (
                information,
                kin.link_pose(3).inverse_transform_point(&shoulder),
            )
        };
        let (information, shoulder) = calls(400);
        let at_truth = information.at_faces[face];
        assert!(at_truth < 1e-9, "χ² at the truth: {at_truth}");
        assert_eq!(information.least_error(), Some(0.0));
        let ray = (point - shoulder).normalize();
        let off_the_line = |information: &ShoulderInformation| {
            // Within the 99 % quantile of χ²(2) of the least: the set of a regular two-parameter fit.
            let least = information
                .at_faces
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min);
            (0..surface.face_count())
                .filter(|&f| information.at_faces[f] - least <= 9.21)
                .map(|f| (surface.centroid(f) - shoulder).cross(&ray).norm())
                .fold(0.0, f64::max)
        };
        let (one, _) = calls(1);
        let (narrow, wide) = (off_the_line(&information), off_the_line(&one));
        assert!(
            narrow < 0.01 && wide > 0.05,
            "farthest centroid of small χ² from the line: {:.1} mm after 400 calls, {:.1} mm after one",
            narrow * 1e3,
            wide * 1e3
        );
    }

    /// At the stretched pose axes 1 and 3 align and M_S is not determined: the call adds nothing.
    #[test]
    fn a_stretched_call_adds_nothing() {
        let model = RobotModel::iiwa14_2k().expect("bundled model");
        let surface = model.surface(3).expect("link 3 has a surface");
        let mut kin = Kinematics::new(&model);
        kin.update(&model, &[0.3, 0.0, 0.2, 0.0, 0.0, 0.0, 0.0]);
        let mut information = ShoulderInformation::new(3, surface, surface.centroid(0));
        information.add(&kin, &[1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 0.0], &[0.8; 7]);
        assert_eq!(information.least_error(), None);
    }
}
