//! Estimation history for Hypothesis 8 (§4.5.1): the last selected contacts in a fixed-capacity ring
//! buffer, and the contact they predict for the current configuration.
//!
//! Entries are kept in the frame of the touched link: a hand that grasps the arm stays where it is on the
//! link while the link moves, so the link frame is where the contact point is (nearly) constant and where a
//! slide along the surface is (nearly) linear in time. The prediction is the least-squares line through
//! the buffered points of the last link, evaluated one step ahead.

use nalgebra::{Matrix3, Matrix6, Point3, Vector3};

use crate::kinematics::Kinematics;
use crate::model::RobotModel;

/// Upper bound on the history length.
pub const MAX_HISTORY: usize = 16;

#[derive(Clone, Copy, Debug, Default)]
struct Entry {
    link: usize,
    face: usize,
    point: Point3<f64>,
    force: Vector3<f64>,
    /// cov(F, p) in the link frame, when the estimate had one.
    covariance: Option<Matrix6<f64>>,
}

/// A contact of the history in the world frame, on face `face` of `link`: the one it predicts now, or the
/// latest one held.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Prediction {
    pub link: usize,
    pub face: usize,
    pub point: Point3<f64>,
    pub force: Vector3<f64>,
    /// cov(F, p) of the latest estimate of the run, in the world frame.
    pub covariance: Option<Matrix6<f64>>,
}

/// cov(F, p) expressed in a frame rotated by `r`: both 3-blocks turn with it.
fn rotate(covariance: &Matrix6<f64>, r: &Matrix3<f64>) -> Matrix6<f64> {
    let mut block = Matrix6::zeros();
    block.fixed_view_mut::<3, 3>(0, 0).copy_from(r);
    block.fixed_view_mut::<3, 3>(3, 3).copy_from(r);
    block * covariance * block.transpose()
}

#[derive(Clone, Debug)]
pub(crate) struct History {
    entries: [Entry; MAX_HISTORY],
    capacity: usize,
    len: usize,
    /// Slot the next entry goes to.
    next: usize,
}

impl History {
    /// `capacity` is clamped to [`MAX_HISTORY`]; 0 keeps no history.
    pub fn new(capacity: usize) -> Self {
        Self {
            entries: [Entry::default(); MAX_HISTORY],
            capacity: capacity.min(MAX_HISTORY),
            len: 0,
            next: 0,
        }
    }

    pub fn clear(&mut self) {
        self.len = 0;
        self.next = 0;
    }

    /// Records a selected contact given in the world frame at the configuration held by `kin`.
    pub fn push(
        &mut self,
        kin: &Kinematics,
        link: usize,
        face: usize,
        point: &Point3<f64>,
        force: &Vector3<f64>,
        covariance: Option<&Matrix6<f64>>,
    ) {
        if self.capacity == 0 {
            return;
        }
        let pose = kin.link_pose(link);
        let to_link = pose.rotation.inverse().to_rotation_matrix();
        self.entries[self.next] = Entry {
            link,
            face,
            point: pose.inverse_transform_point(point),
            force: pose.inverse_transform_vector(force),
            covariance: covariance.map(|c| rotate(c, to_link.matrix())),
        };
        self.next = (self.next + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    /// The latest entry as it stands at the configuration held by `kin` (world frame): the contact held
    /// since the previous call (Algorithm 16).
    pub fn latest(&self, kin: &Kinematics) -> Option<Prediction> {
        if self.len == 0 {
            return None;
        }
        let e = self.back(0);
        let pose = kin.link_pose(e.link);
        Some(Prediction {
            link: e.link,
            face: e.face,
            point: pose * e.point,
            force: pose.rotation * e.force,
            covariance: self.latest_covariance(kin),
        })
    }

    /// The latest entry's covariance in the world frame.
    fn latest_covariance(&self, kin: &Kinematics) -> Option<Matrix6<f64>> {
        let e = self.back(0);
        let to_world = kin.link_pose(e.link).rotation.to_rotation_matrix();
        e.covariance.map(|c| rotate(&c, to_world.matrix()))
    }

    /// Entry `age` steps back (0 = the latest).
    fn back(&self, age: usize) -> &Entry {
        &self.entries[(self.next + self.capacity - 1 - age) % self.capacity]
    }

    /// Least-squares linear extrapolation, one step ahead, of the latest run of entries on the same link;
    /// the point is then put back on that link's surface (nearest point). `None` without history.
    pub fn predict(&self, model: &RobotModel, kin: &Kinematics) -> Option<Prediction> {
        if self.len == 0 {
            return None;
        }
        let link = self.back(0).link;
        let run = (0..self.len)
            .take_while(|&age| self.back(age).link == link)
            .count();
        // Fit x(s) = a + b s over s = −age; evaluate at s = 1.
        let m = run as f64;
        let s_mean = -(m - 1.0) / 2.0;
        let (mut p_mean, mut f_mean) = (Vector3::zeros(), Vector3::zeros());
        for age in 0..run {
            p_mean += self.back(age).point.coords / m;
            f_mean += self.back(age).force / m;
        }
        let (mut sxx, mut sxp, mut sxf) = (0.0, Vector3::zeros(), Vector3::zeros());
        for age in 0..run {
            let ds = -(age as f64) - s_mean;
            let e = self.back(age);
            sxx += ds * ds;
            sxp += (e.point.coords - p_mean) * ds;
            sxf += (e.force - f_mean) * ds;
        }
        let lead = 1.0 - s_mean;
        // The slope only when the points show it: a held contact's estimates scatter with the noise, and
        // extrapolating that scatter makes the prediction random-walk away. The velocity b = sxp/sxx is kept
        // when |b|² exceeds 4× its variance s²/sxx · 3 (s² the scatter about the fitted line per axis).
        let velocity = sxp / sxx.max(f64::MIN_POSITIVE);
        let scatter: f64 = (0..run)
            .map(|age| {
                let ds = -(age as f64) - s_mean;
                (self.back(age).point.coords - p_mean - velocity * ds).norm_squared()
            })
            .sum();
        let significant = run > 2 && velocity.norm_squared() * sxx * (m - 2.0) > 4.0 * scatter;
        let (point, force) = if sxx > 0.0 && significant {
            (p_mean + sxp * (lead / sxx), f_mean + sxf * (lead / sxx))
        } else {
            (p_mean, f_mean)
        };
        let surface = model.surface(link)?;
        let (face, on_surface, _) = surface.closest_point(&Point3::from(point));
        let pose = kin.link_pose(link);
        Some(Prediction {
            link,
            face,
            point: pose * on_surface,
            force: pose.rotation * force,
            covariance: self.latest_covariance(kin),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> &'static RobotModel {
        static MODEL: std::sync::OnceLock<RobotModel> = std::sync::OnceLock::new();
        MODEL.get_or_init(|| RobotModel::iiwa14_2k().expect("bundled model"))
    }

    #[test]
    fn a_fixed_grasp_is_predicted_where_it_is_and_a_slide_one_step_ahead() {
        let model = model();
        let mut kin = Kinematics::new(model);
        let surface = model.surface(6).unwrap();
        let mut history = History::new(4);
        assert!(history.predict(model, &kin).is_none());
        // Three estimates sliding along the surface of link 6 while the arm moves.
        for step in 0..3 {
            let q = [0.1 * step as f64, 0.5, 0.0, -1.0, 0.2, 0.3, 0.0];
            kin.update(model, &q);
            let pose = kin.link_pose(6);
            let local = Point3::new(0.0, 0.05, 0.01 * step as f64);
            history.push(
                &kin,
                6,
                0,
                &(pose * local),
                &(pose.rotation * Vector3::x()),
                None,
            );
        }
        let q = [0.3, 0.5, 0.0, -1.0, 0.2, 0.3, 0.0];
        kin.update(model, &q);
        let p = history.predict(model, &kin).unwrap();
        let pose = kin.link_pose(6);
        // The extrapolated local point (0, 0.05, 0.03), put on the surface.
        let (_, expected, _) = surface.closest_point(&Point3::new(0.0, 0.05, 0.03));
        assert!((p.point - pose * expected).norm() < 1e-12);
        assert!((p.force - pose.rotation * Vector3::x()).norm() < 1e-12);
        assert_eq!(p.link, 6);
    }

    #[test]
    fn the_ring_forgets_the_oldest_and_a_new_link_starts_a_new_run() {
        let model = model();
        let mut kin = Kinematics::new(model);
        kin.update(model, &[0.0; 7]);
        let mut history = History::new(2);
        for z in [0.0, 0.01, 0.02] {
            let p = kin.link_pose(7) * Point3::new(0.0, 0.0, z);
            history.push(&kin, 7, 0, &p, &Vector3::z(), None);
        }
        assert_eq!(history.len, 2);
        // Entries at z = 0.01, 0.02 predict 0.03 (before projection onto the surface).
        let oldest = history.back(1).point.z;
        assert!((oldest - 0.01).abs() < 1e-12);
        let p = kin.link_pose(5) * Point3::new(0.0, 0.05, 0.1);
        history.push(&kin, 5, 0, &p, &Vector3::x(), None);
        assert_eq!(history.predict(model, &kin).unwrap().link, 5);
        history.clear();
        assert!(history.predict(model, &kin).is_none());
        let mut none = History::new(0);
        none.push(&kin, 7, 0, &p, &Vector3::x(), None);
        assert!(none.predict(model, &kin).is_none());
    }
}
