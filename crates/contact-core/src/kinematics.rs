//! Forward kinematics into a preallocated workspace: joint origins p_i, axes e_i and link poses, and the
//! Jacobians built from them — the point Jacobian J_k (1.13) and the extended Jacobian J_k^w (4.3).
//!
//! Model/Data split as in Pinocchio: [`RobotModel`] is immutable, [`Kinematics`] is the per-thread scratch
//! that one call of [`Kinematics::update`] fills without allocating. Joint and link indices are 1-based as
//! in the thesis; like slice indexing, an index outside 1..=[`MAX_JOINTS`] panics (the estimator only
//! passes indices of the model's chain).

use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3, Vector6};

use crate::model::{MAX_JOINTS, RobotModel};

/// World-frame joint origins, axes and body poses at one configuration.
#[derive(Clone, Debug)]
pub struct Kinematics {
    n: usize,
    origins: [Point3<f64>; MAX_JOINTS],
    axes: [Vector3<f64>; MAX_JOINTS],
    poses: [Isometry3<f64>; MAX_JOINTS],
}

impl Kinematics {
    /// A workspace sized for `model` (all poses identity until the first update).
    pub fn new(model: &RobotModel) -> Self {
        Self {
            n: model.n_joints(),
            origins: [Point3::origin(); MAX_JOINTS],
            axes: [Vector3::zeros(); MAX_JOINTS],
            poses: [Isometry3::identity(); MAX_JOINTS],
        }
    }

    /// Forward kinematics at q. The caller guarantees `q.len() == model.n_joints()` (the estimator validates
    /// input first); extra entries are ignored and missing ones leave later joints untouched.
    pub fn update(&mut self, model: &RobotModel, q: &[f64]) {
        let mut parent = Isometry3::identity();
        for (i, (joint, &qi)) in model.joints().iter().zip(q).enumerate() {
            let frame = parent * joint.placement;
            self.origins[i] = Point3::from(frame.translation.vector);
            self.axes[i] = frame.rotation * joint.axis;
            let rotation = UnitQuaternion::from_axis_angle(&Unit::new_unchecked(joint.axis), qi);
            parent = frame * Isometry3::from_parts(Translation3::identity(), rotation);
            self.poses[i] = parent;
        }
    }

    /// n, the number of joints of the model the workspace was built for.
    pub fn n_joints(&self) -> usize {
        self.n
    }
    /// p_i, the origin of joint i (1-based) in the world frame.
    pub fn joint_origin(&self, i: usize) -> Point3<f64> {
        self.origins[i - 1]
    }
    /// e_i, the unit axis of joint i (1-based) in the world frame.
    pub fn joint_axis(&self, i: usize) -> Vector3<f64> {
        self.axes[i - 1]
    }
    /// Pose of link k (1-based) in the world frame.
    pub fn link_pose(&self, k: usize) -> &Isometry3<f64> {
        &self.poses[k - 1]
    }

    /// Column i (1-based) of the point Jacobian (1.13): e_i × (p − p_i).
    pub fn point_jacobian_column(&self, i: usize, p: &Point3<f64>) -> Vector3<f64> {
        self.axes[i - 1].cross(&(p - self.origins[i - 1]))
    }

    /// Column i (1-based) of the extended Jacobian (4.3) about reference point p⁰: [e_i × (p⁰ − p_i); e_i].
    pub fn extended_jacobian_column(&self, i: usize, p0: &Point3<f64>) -> Vector6<f64> {
        let linear = self.point_jacobian_column(i, p0);
        let e = self.axes[i - 1];
        Vector6::new(linear.x, linear.y, linear.z, e.x, e.y, e.z)
    }

    /// τ = J_k(q, p)ᵀ F (1.11) written into `tau[..n]`; joints after k feel nothing.
    pub fn joint_torques(&self, k: usize, p: &Point3<f64>, force: &Vector3<f64>, tau: &mut [f64]) {
        for (i, t) in tau.iter_mut().enumerate().take(self.n) {
            *t = if i < k {
                self.point_jacobian_column(i + 1, p).dot(force)
            } else {
                0.0
            };
        }
    }
}
