//! Rigid-body dynamics of the chain, M(q) q̈ + C(q, q̇) q̇ + g(q) = τ, into a preallocated workspace:
//! inverse dynamics (RNEA), gravity torques, the joint-space mass matrix (CRBA), the Coriolis matrix and
//! forward dynamics (a Cholesky solve of M).
//!
//! Everything is computed with spatial vectors in the world frame (Featherstone's notation, Plücker
//! coordinates at the world origin): a motion (ω, v) holds the angular velocity and the velocity of the body
//! point at the origin, a force (n, f) the moment about the origin and the force. Revolute joint i of world
//! axis zᵢ through oᵢ has motion subspace Sᵢ = (zᵢ, oᵢ × zᵢ), which moves with body i: Ṡᵢ = Vᵢ × Sᵢ. World-frame
//! spatial inertias add, so the composite inertia of bodies i…n is a plain sum. Model/Data split as in
//! Pinocchio: [`RobotModel`] holds the inertias, [`Dynamics`] is the scratch; no call allocates.

use nalgebra::{Cholesky, Matrix3, SMatrix, Vector3};

use crate::kinematics::Kinematics;
use crate::model::{Inertia, MAX_JOINTS, RobotModel};

/// Standard gravity along −z of the base frame \[m/s²\] (Pinocchio's default too).
pub const GRAVITY: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);

/// A spatial motion (ω, v) or force (n, f) at the world origin.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Spatial {
    angular: Vector3<f64>,
    linear: Vector3<f64>,
}

impl Spatial {
    const ZERO: Spatial = Spatial {
        angular: Vector3::new(0.0, 0.0, 0.0),
        linear: Vector3::new(0.0, 0.0, 0.0),
    };

    fn scaled(self, s: f64) -> Spatial {
        Spatial {
            angular: self.angular * s,
            linear: self.linear * s,
        }
    }

    fn plus(self, other: Spatial) -> Spatial {
        Spatial {
            angular: self.angular + other.angular,
            linear: self.linear + other.linear,
        }
    }

    fn minus(self, other: Spatial) -> Spatial {
        self.plus(other.scaled(-1.0))
    }

    /// Motion × motion: (ω × ω′, ω × v′ + v × ω′).
    fn cross_motion(self, m: Spatial) -> Spatial {
        Spatial {
            angular: self.angular.cross(&m.angular),
            linear: self.angular.cross(&m.linear) + self.linear.cross(&m.angular),
        }
    }

    /// Motion ×* force: (ω × n + v × f, ω × f).
    fn cross_force(self, f: Spatial) -> Spatial {
        Spatial {
            angular: self.angular.cross(&f.angular) + self.linear.cross(&f.linear),
            linear: self.angular.cross(&f.linear),
        }
    }

    /// The power of force `self` on motion `m` (the pairing of the dual spaces).
    fn dot(self, m: Spatial) -> f64 {
        self.angular.dot(&m.angular) + self.linear.dot(&m.linear)
    }
}

/// A spatial inertia at the world origin: mass m, first moment h = m c, rotational inertia about the
/// origin I_O = I_c − m [c]×².
#[derive(Clone, Copy, Debug, PartialEq)]
struct WorldInertia {
    mass: f64,
    first_moment: Vector3<f64>,
    rotational: Matrix3<f64>,
}

impl WorldInertia {
    const ZERO: WorldInertia = WorldInertia {
        mass: 0.0,
        first_moment: Vector3::new(0.0, 0.0, 0.0),
        rotational: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// Body inertia `body` (in the body frame) on a body at `pose`.
    fn new(body: &Inertia, pose: &nalgebra::Isometry3<f64>) -> Self {
        let world = body.transformed(pose);
        let c = world.com;
        let c_cross = c.cross_matrix();
        WorldInertia {
            mass: world.mass,
            first_moment: c * world.mass,
            rotational: world.rotational - c_cross * c_cross * world.mass,
        }
    }

    fn plus(&self, other: &WorldInertia) -> WorldInertia {
        WorldInertia {
            mass: self.mass + other.mass,
            first_moment: self.first_moment + other.first_moment,
            rotational: self.rotational + other.rotational,
        }
    }

    /// The momentum I·m of motion m: (I_O ω + h × v, m v − h × ω).
    fn times(&self, m: Spatial) -> Spatial {
        Spatial {
            angular: self.rotational * m.angular + self.first_moment.cross(&m.linear),
            linear: m.linear * self.mass - self.first_moment.cross(&m.angular),
        }
    }
}

/// Why a dynamics call was refused.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum DynamicsError {
    /// A joint-space argument does not have one entry per joint.
    #[error("{what} has {got} entries, the robot has {expected} joints")]
    Length {
        /// The argument's name (`q`, `v`, `a`, …).
        what: &'static str,
        /// The model's number of joints n.
        expected: usize,
        /// The argument's length.
        got: usize,
    },
    /// A joint-space argument holds a NaN or infinite value.
    #[error("{what}[{index}] (joint {}) = {value} is not finite", .index + 1)]
    NotFinite {
        /// The argument's name (`q`, `v`, `a`, …).
        what: &'static str,
        /// The index of the value (joint `index + 1`).
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// The mass matrix M(q) is not positive definite (its Cholesky factorisation failed).
    #[error(
        "the mass matrix is not positive definite (a body without mass and inertia at the chain's end?)"
    )]
    SingularMassMatrix,
}

/// Checks that `x`, named `what` in the error, holds n finite values.
pub(crate) fn check_joint_values(
    what: &'static str,
    n: usize,
    x: &[f64],
) -> Result<(), DynamicsError> {
    if x.len() != n {
        return Err(DynamicsError::Length {
            what,
            expected: n,
            got: x.len(),
        });
    }
    match x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        Some((index, &value)) => Err(DynamicsError::NotFinite { what, index, value }),
        None => Ok(()),
    }
}

/// The joint-space n × n matrices, in the top-left corner of a fixed-size matrix.
pub type JointMatrix = SMatrix<f64, MAX_JOINTS, MAX_JOINTS>;

/// Per-thread dynamics workspace for one model.
#[derive(Clone, Debug)]
pub struct Dynamics {
    n: usize,
    gravity: Vector3<f64>,
    kin: Kinematics,
    /// Body inertias in the world frame at the last configuration.
    inertias: [WorldInertia; MAX_JOINTS],
    /// Motion subspaces Sᵢ and body velocities Vᵢ.
    subspaces: [Spatial; MAX_JOINTS],
    velocities: [Spatial; MAX_JOINTS],
}

impl Dynamics {
    /// A workspace for `model`, with gravity [`GRAVITY`] and no configuration placed yet.
    pub fn new(model: &RobotModel) -> Self {
        Self {
            n: model.n_joints(),
            gravity: GRAVITY,
            kin: Kinematics::new(model),
            inertias: [WorldInertia::ZERO; MAX_JOINTS],
            subspaces: [Spatial::ZERO; MAX_JOINTS],
            velocities: [Spatial::ZERO; MAX_JOINTS],
        }
    }

    /// Gravity in the base frame \[m/s²\], [`GRAVITY`] unless set.
    pub fn set_gravity(&mut self, gravity: Vector3<f64>) {
        self.gravity = gravity;
    }

    fn check(&self, what: &'static str, x: &[f64]) -> Result<(), DynamicsError> {
        check_joint_values(what, self.n, x)
    }

    /// Kinematics, motion subspaces and world inertias at q.
    fn place(&mut self, model: &RobotModel, q: &[f64]) {
        self.kin.update(model, q);
        for i in 0..self.n {
            let z = self.kin.joint_axis(i + 1);
            let o = self.kin.joint_origin(i + 1).coords;
            self.subspaces[i] = Spatial {
                angular: z,
                linear: o.cross(&z),
            };
            let body = model.inertia(i + 1).copied().unwrap_or(Inertia::ZERO);
            self.inertias[i] = WorldInertia::new(&body, self.kin.link_pose(i + 1));
        }
    }

    /// Body velocities Vᵢ = Vᵢ₋₁ + Sᵢ q̇ᵢ.
    fn propagate_velocities(&mut self, v: &[f64]) {
        let mut velocity = Spatial::ZERO;
        for ((s, out), &vi) in self.subspaces.iter().zip(&mut self.velocities).zip(v) {
            velocity = velocity.plus(s.scaled(vi));
            *out = velocity;
        }
    }

    /// RNEA into `tau` after [`place`](Self::place) and the velocities: Aᵢ = Aᵢ₋₁ + Sᵢ q̈ᵢ + Vᵢ × Sᵢ q̇ᵢ
    /// from A₀ = −g (gravity as a base acceleration), Fᵢ = Iᵢ Aᵢ + Vᵢ ×* Iᵢ Vᵢ, τᵢ = Sᵢ · Σ_{k≥i} F_k.
    fn rnea(&mut self, v: &[f64], a: Option<&[f64]>, with_gravity: bool, tau: &mut [f64]) {
        let base = if with_gravity {
            -self.gravity
        } else {
            Vector3::zeros()
        };
        let mut acceleration = Spatial {
            angular: Vector3::zeros(),
            linear: base,
        };
        let mut forces = [Spatial::ZERO; MAX_JOINTS];
        for i in 0..self.n {
            let s = self.subspaces[i];
            let velocity = self.velocities[i];
            let joint_acceleration = a.map_or(0.0, |a| a[i]);
            acceleration = acceleration
                .plus(s.scaled(joint_acceleration))
                .plus(velocity.cross_motion(s.scaled(v[i])));
            let inertia = &self.inertias[i];
            forces[i] = inertia
                .times(acceleration)
                .plus(velocity.cross_force(inertia.times(velocity)));
        }
        let mut transmitted = Spatial::ZERO;
        for i in (0..self.n).rev() {
            transmitted = transmitted.plus(forces[i]);
            tau[i] = transmitted.dot(self.subspaces[i]);
        }
    }

    /// Inverse dynamics τ = M(q) q̈ + C(q, q̇) q̇ + g(q) (the recursive Newton–Euler algorithm).
    pub fn inverse_dynamics(
        &mut self,
        model: &RobotModel,
        q: &[f64],
        v: &[f64],
        a: &[f64],
        tau: &mut [f64],
    ) -> Result<(), DynamicsError> {
        self.check("q", q)?;
        self.check("v", v)?;
        self.check("a", a)?;
        self.check_output(tau)?;
        self.place(model, q);
        self.propagate_velocities(v);
        self.rnea(v, Some(a), true, tau);
        Ok(())
    }

    /// The gravity torques g(q).
    pub fn gravity(
        &mut self,
        model: &RobotModel,
        q: &[f64],
        tau: &mut [f64],
    ) -> Result<(), DynamicsError> {
        self.check("q", q)?;
        self.check_output(tau)?;
        self.place(model, q);
        self.velocities = [Spatial::ZERO; MAX_JOINTS];
        let zero = [0.0; MAX_JOINTS];
        self.rnea(&zero[..self.n], None, true, tau);
        Ok(())
    }

    /// The Coriolis and centrifugal torques C(q, q̇) q̇ (no gravity).
    pub fn coriolis_torques(
        &mut self,
        model: &RobotModel,
        q: &[f64],
        v: &[f64],
        tau: &mut [f64],
    ) -> Result<(), DynamicsError> {
        self.check("q", q)?;
        self.check("v", v)?;
        self.check_output(tau)?;
        self.place(model, q);
        self.propagate_velocities(v);
        self.rnea(v, None, false, tau);
        Ok(())
    }

    fn check_output(&self, tau: &[f64]) -> Result<(), DynamicsError> {
        if tau.len() == self.n {
            Ok(())
        } else {
            Err(DynamicsError::Length {
                what: "the output",
                expected: self.n,
                got: tau.len(),
            })
        }
    }

    /// The joint-space mass matrix M(q) (composite rigid bodies: M_ij = Sᵢ · I^c_max(i,j) Sⱼ with
    /// I^c_j = Σ_{k≥j} I_k) in the top-left n × n corner; the rest is zero.
    pub fn mass_matrix(
        &mut self,
        model: &RobotModel,
        q: &[f64],
    ) -> Result<JointMatrix, DynamicsError> {
        self.check("q", q)?;
        self.place(model, q);
        Ok(self.placed_mass_matrix())
    }

    fn placed_mass_matrix(&self) -> JointMatrix {
        let mut m = JointMatrix::zeros();
        let mut composite = WorldInertia::ZERO;
        for j in (0..self.n).rev() {
            composite = composite.plus(&self.inertias[j]);
            let force = composite.times(self.subspaces[j]);
            for i in 0..=j {
                let mij = force.dot(self.subspaces[i]);
                m[(i, j)] = mij;
                m[(j, i)] = mij;
            }
        }
        m
    }

    /// The Coriolis matrix C(q, q̇) of the Christoffel symbols, C_ij = Σ_k Γ_ijk q̇_k, so that C q̇ is the
    /// Coriolis and centrifugal torque and Ṁ = C + Cᵀ. Built body by body (Echeandia & Wensing 2021):
    /// C = Σ_k J_kᵀ (I_k J̇_k + B_k J_k) with B_k = ½[(V_k ×*) I_k − I_k (V_k ×) + (I_k V_k) ×̄*], where
    /// J_k = [S₁ … S_k] and (f ×̄*) u = u ×* f.
    pub fn coriolis_matrix(
        &mut self,
        model: &RobotModel,
        q: &[f64],
        v: &[f64],
    ) -> Result<JointMatrix, DynamicsError> {
        self.check("q", q)?;
        self.check("v", v)?;
        self.place(model, q);
        self.propagate_velocities(v);
        Ok(self.placed_coriolis_matrix())
    }

    fn placed_coriolis_matrix(&self) -> JointMatrix {
        let mut c = JointMatrix::zeros();
        for k in 0..self.n {
            let inertia = &self.inertias[k];
            let velocity = self.velocities[k];
            let momentum = inertia.times(velocity);
            for j in 0..=k {
                let s = self.subspaces[j];
                let s_dot = self.velocities[j].cross_motion(s);
                let half = velocity
                    .cross_force(inertia.times(s))
                    .minus(inertia.times(velocity.cross_motion(s)))
                    .plus(s.cross_force(momentum))
                    .scaled(0.5);
                let column = inertia.times(s_dot).plus(half);
                for i in 0..=k {
                    c[(i, j)] += column.dot(self.subspaces[i]);
                }
            }
        }
        c
    }

    /// What the momentum observer needs at (q, q̇), with one kinematics pass and no matrix: the generalized
    /// momentum p = M(q) q̇ and β(q, q̇) = g(q) − Cᵀ(q, q̇) q̇ (De Luca & Mattone 2003: ṗ = τ − β + τ_ext).
    /// With the composite momentum h_j = Σ_{k≥j} I_k V_k of bodies j…n, p_j = S_j · h_j and
    /// (Cᵀ q̇)_j = Ṡ_j · h_j — the B_k terms of [`coriolis_matrix`](Self::coriolis_matrix) vanish against
    /// V_k (B_kᵀ V_k = 0).
    pub fn momentum_terms(
        &mut self,
        model: &RobotModel,
        q: &[f64],
        v: &[f64],
        momentum: &mut [f64],
        beta: &mut [f64],
    ) -> Result<(), DynamicsError> {
        self.check("q", q)?;
        self.check("v", v)?;
        self.check_output(momentum)?;
        self.check_output(beta)?;
        self.place(model, q);
        // g first, from zero velocities; then the velocities.
        self.velocities = [Spatial::ZERO; MAX_JOINTS];
        let zero = [0.0; MAX_JOINTS];
        self.rnea(&zero[..self.n], None, true, beta);
        self.propagate_velocities(v);
        let mut composite = Spatial::ZERO;
        for j in (0..self.n).rev() {
            composite = composite.plus(self.inertias[j].times(self.velocities[j]));
            let s = self.subspaces[j];
            momentum[j] = composite.dot(s);
            beta[j] -= composite.dot(self.velocities[j].cross_motion(s));
        }
        Ok(())
    }

    /// Forward dynamics q̈ = M⁻¹ (τ − C q̇ − g) by a Cholesky factorisation of M.
    pub fn forward_dynamics(
        &mut self,
        model: &RobotModel,
        q: &[f64],
        v: &[f64],
        tau: &[f64],
        a: &mut [f64],
    ) -> Result<(), DynamicsError> {
        self.check("q", q)?;
        self.check("v", v)?;
        self.check("tau", tau)?;
        self.check_output(a)?;
        // One kinematics pass for both the bias C q̇ + g and M.
        self.place(model, q);
        self.propagate_velocities(v);
        let mut bias = [0.0; MAX_JOINTS];
        self.rnea(v, None, true, &mut bias[..self.n]);
        let mut m = self.placed_mass_matrix();
        // The unused corner as identity, so the fixed-size factorisation sees a positive-definite matrix.
        for i in self.n..MAX_JOINTS {
            m[(i, i)] = 1.0;
        }
        let cholesky = Cholesky::new(m).ok_or(DynamicsError::SingularMassMatrix)?;
        let mut rhs = SMatrix::<f64, MAX_JOINTS, 1>::zeros();
        for i in 0..self.n {
            rhs[i] = tau[i] - bias[i];
        }
        let solved = cholesky.solve(&rhs);
        a.copy_from_slice(&solved.as_slice()[..self.n]);
        Ok(())
    }
}
