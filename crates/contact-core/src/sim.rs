//! Ground-truth contact simulator (deterministic for a seed): random configurations inside the joint limits,
//! touchable surface points sampled by area, forces inside the friction cone, τ = J_kᵀ F (1.11) and
//! per-joint Gaussian noise ε_i (Table 4.8). Tests, benches, the CLI and the evaluation all draw from it.

use nalgebra::{Point3, Unit, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::kinematics::Kinematics;
use crate::model::RobotModel;

/// How the simulated force is directed relative to the surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ForceDirection {
    /// Along the inward normal.
    Normal,
    /// Uniform over the spherical cap of the friction cone of coefficient μ around the inward normal.
    FrictionCone {
        /// The friction coefficient μ: the cone's half-angle is atan μ.
        mu: f64,
    },
}

/// A simulated contact with its true parameters, all in the world frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Contact {
    /// Link index k, 1..=n.
    pub link: usize,
    /// Face of link k's surface holding the point.
    pub face: usize,
    /// Application point p, world frame \[m\].
    pub point: Point3<f64>,
    /// The same point in the link frame \[m\].
    pub point_local: Point3<f64>,
    /// Force F, world frame \[N\], pushing into the link.
    pub force: Vector3<f64>,
    /// Inward unit surface normal at the point.
    pub inward_normal: Vector3<f64>,
}

impl Contact {
    /// The surface point of link k that [`LinkSurface::sample`](crate::model::LinkSurface::sample) maps the
    /// uniforms `u` to, at the configuration held by `kin`, with a unit force along the inward normal.
    /// `None` if link k has no surface.
    pub fn at_sample(
        model: &RobotModel,
        kin: &Kinematics,
        link: usize,
        u: [f64; 3],
    ) -> Option<Self> {
        let surface = model.surface(link)?;
        let (face, local) = surface.sample(u);
        let pose = kin.link_pose(link);
        let inward = -(pose.rotation * surface.normal(face));
        Some(Self {
            link,
            face,
            point: pose * local,
            point_local: local,
            force: inward,
            inward_normal: inward,
        })
    }
}

/// Seeded random source of configurations, contacts and noise.
pub struct Simulator<'m> {
    model: &'m RobotModel,
    rng: ChaCha8Rng,
    kin: Kinematics,
}

impl<'m> Simulator<'m> {
    /// A simulator for `model` whose draws are fixed by `seed` (ChaCha8).
    pub fn new(model: &'m RobotModel, seed: u64) -> Self {
        Self {
            model,
            rng: ChaCha8Rng::seed_from_u64(seed),
            kin: Kinematics::new(model),
        }
    }

    /// Uniform q inside the joint limits (continuous joints: [−π, π]), shrunk by `margin` \[rad\] on each side.
    pub fn random_configuration(&mut self, margin: f64) -> Vec<f64> {
        self.model
            .joints()
            .iter()
            .map(|j| {
                let lo = j.lower.max(-std::f64::consts::PI) + margin;
                let hi = j.upper.min(std::f64::consts::PI) - margin;
                if lo < hi {
                    self.rng.random_range(lo..hi)
                } else {
                    0.5 * (lo + hi)
                }
            })
            .collect()
    }

    /// A point on the touchable surface of link k sampled by area, and a force of `magnitude` \[N\] into it.
    /// Returns `None` if link k has no surface.
    pub fn contact(
        &mut self,
        q: &[f64],
        link: usize,
        magnitude: f64,
        direction: ForceDirection,
    ) -> Option<Contact> {
        self.kin.update(self.model, q);
        let u = [self.uniform(), self.uniform(), self.uniform()];
        let mut contact = Contact::at_sample(self.model, &self.kin, link, u)?;
        let dir = match direction {
            ForceDirection::Normal => contact.inward_normal,
            ForceDirection::FrictionCone { mu } => self.cone_direction(&contact.inward_normal, mu),
        };
        contact.force = dir * magnitude;
        Some(contact)
    }

    /// τ = J_kᵀ F at q for `contact`.
    pub fn torques(&mut self, q: &[f64], contact: &Contact) -> Vec<f64> {
        self.kin.update(self.model, q);
        let mut tau = vec![0.0; self.model.n_joints()];
        self.kin
            .joint_torques(contact.link, &contact.point, &contact.force, &mut tau);
        tau
    }

    /// Adds independent N(0, σ_i²) noise to each torque.
    pub fn add_noise(&mut self, tau: &mut [f64], sigma: &[f64]) {
        for (t, &s) in tau.iter_mut().zip(sigma) {
            *t += s * self.standard_normal();
        }
    }

    /// A uniform sample in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.rng.random::<f64>()
    }

    /// A standard normal sample (Box–Muller).
    pub fn standard_normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]: ln is finite
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// Uniform direction on the cap {d : ∠(d, axis) ≤ atan μ}: cos θ uniform on [cos α, 1].
    fn cone_direction(&mut self, axis: &Vector3<f64>, mu: f64) -> Vector3<f64> {
        let cos_alpha = mu.atan().cos();
        let cos_theta = 1.0 - self.uniform() * (1.0 - cos_alpha);
        let sin_theta = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
        let phi = std::f64::consts::TAU * self.uniform();
        let local = Vector3::new(sin_theta * phi.cos(), sin_theta * phi.sin(), cos_theta);
        let rotation = UnitQuaternion::rotation_between(&Vector3::z(), axis).unwrap_or_else(|| {
            UnitQuaternion::from_axis_angle(
                &Unit::new_normalize(Vector3::x()),
                std::f64::consts::PI,
            )
        });
        rotation * local
    }
}
