//! External joint torques from raw joint measurements (thesis §1.2.2, §1.3.2): the generalized-momentum
//! observer of De Luca & Mattone (2003, 2005) and, for comparison, the direct model-based estimate.
//!
//! With p = M(q) q̇ and β(q, q̇) = g(q) − Cᵀ(q, q̇) q̇ the dynamics read ṗ = τ − τ_f − β + τ_ext, so the residual
//!
//! r(t) = K_O (p(t) − p(0) − ∫₀ᵗ (τ − τ_f − β + r) ds)
//!
//! obeys ṙ = K_O (τ_ext − r): each joint's r follows τ_ext through a first-order lag 1/(1 + s/K_O,i), with
//! neither joint accelerations nor the inverse of M. In discrete time the integral advances by explicit Euler
//! with the previous residual, so a step settles with (1 − K_O dt)^k, the continuous time constant 1/K_O
//! to first order in K_O dt.

use crate::dynamics::{Dynamics, DynamicsError, check_joint_values};
use crate::model::{MAX_JOINTS, RobotModel};

/// Joint friction τ_f = F_v q̇ + F_c tanh(q̇ / ε): viscous plus Coulomb, smoothed over |q̇| ≲ ε so that it is
/// defined at rest.
#[derive(Clone, Debug, PartialEq)]
pub struct JointFriction {
    /// F_v, one per joint \[N·m·s/rad\].
    pub viscous: Vec<f64>,
    /// F_c, one per joint \[N·m\].
    pub coulomb: Vec<f64>,
    /// ε \[rad/s\].
    pub smoothing: f64,
}

impl JointFriction {
    /// τ_f of joint i (0-based) at velocity v.
    pub(crate) fn torque(&self, i: usize, v: f64) -> f64 {
        let viscous = self.viscous.get(i).copied().unwrap_or(0.0);
        let coulomb = self.coulomb.get(i).copied().unwrap_or(0.0);
        viscous * v + coulomb * (v / self.smoothing).tanh()
    }
}

/// Why an observer could not be set up.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ObserverError {
    /// A per-joint argument does not have one entry per joint.
    #[error("{what} has {got} entries, the robot has {expected} joints")]
    Length {
        /// The argument's name (`gain`).
        what: &'static str,
        /// The model's number of joints n.
        expected: usize,
        /// The argument's length.
        got: usize,
    },
    /// A gain K_O,i \[1/s\] is not finite and positive, or K_O,i · dt ≥ 1 (the discrete observer is then unstable).
    #[error(
        "gain[{index}] (joint {}) = {value}: gains must be finite and positive, and gain · dt < 1 for \
         stability",
        .index + 1
    )]
    Gain {
        /// The index into `gain` (joint `index + 1`).
        index: usize,
        /// The offending gain \[1/s\].
        value: f64,
    },
    /// The sample period dt \[s\] is not finite and positive.
    #[error("dt = {0}: the sample period must be finite and positive")]
    Period(f64),
    /// A [`JointFriction`] with not one F_v and one F_c per joint, a negative or non-finite one, or ε ≤ 0.
    #[error("friction parameters must be finite and non-negative, the smoothing positive")]
    Friction,
}

/// A source of external joint torques τ_ext from raw joint measurements, one sample at a time.
pub trait ExternalTorqueSource {
    /// τ_ext at this sample from joint positions q, velocities q̇ and measured (motor or joint-sensor)
    /// torques τ. No allocation.
    fn update(
        &mut self,
        q: &[f64],
        v: &[f64],
        tau_measured: &[f64],
    ) -> Result<&[f64], DynamicsError>;

    /// Starts over at (q, q̇), assumed free of contact.
    fn reset(&mut self, q: &[f64], v: &[f64]) -> Result<(), DynamicsError>;
}

/// The generalized-momentum observer, one residual per joint.
#[derive(Clone, Debug)]
pub struct MomentumObserver<'m> {
    model: &'m RobotModel,
    dynamics: Dynamics,
    gain: [f64; MAX_JOINTS],
    dt: f64,
    friction: Option<JointFriction>,
    initial_momentum: [f64; MAX_JOINTS],
    integral: [f64; MAX_JOINTS],
    residual: [f64; MAX_JOINTS],
    started: bool,
}

impl<'m> MomentumObserver<'m> {
    /// An observer of diagonal gain K_O = `gain` \[1/s\] sampled every `dt` \[s\].
    pub fn new(model: &'m RobotModel, gain: &[f64], dt: f64) -> Result<Self, ObserverError> {
        let n = model.n_joints();
        if gain.len() != n {
            return Err(ObserverError::Length {
                what: "gain",
                expected: n,
                got: gain.len(),
            });
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(ObserverError::Period(dt));
        }
        let mut gains = [0.0; MAX_JOINTS];
        for (index, &value) in gain.iter().enumerate() {
            if !(value.is_finite() && value > 0.0 && value * dt < 1.0) {
                return Err(ObserverError::Gain { index, value });
            }
            gains[index] = value;
        }
        Ok(Self {
            model,
            dynamics: Dynamics::new(model),
            gain: gains,
            dt,
            friction: None,
            initial_momentum: [0.0; MAX_JOINTS],
            integral: [0.0; MAX_JOINTS],
            residual: [0.0; MAX_JOINTS],
            started: false,
        })
    }

    /// Subtracts a joint-friction model from the measured torques.
    pub fn with_friction(mut self, friction: JointFriction) -> Result<Self, ObserverError> {
        let n = self.model.n_joints();
        let lengths_ok = friction.viscous.len() == n && friction.coulomb.len() == n;
        let values_ok = friction
            .viscous
            .iter()
            .chain(&friction.coulomb)
            .all(|x| x.is_finite() && *x >= 0.0);
        if !(lengths_ok && values_ok && friction.smoothing.is_finite() && friction.smoothing > 0.0)
        {
            return Err(ObserverError::Friction);
        }
        self.friction = Some(friction);
        Ok(self)
    }

    /// The residual r of the last update (τ_ext after convergence).
    pub fn residual(&self) -> &[f64] {
        &self.residual[..self.model.n_joints()]
    }

    /// The diagonal gain K_O \[1/s\], one per joint.
    pub fn gain(&self) -> &[f64] {
        &self.gain[..self.model.n_joints()]
    }
}

impl ExternalTorqueSource for MomentumObserver<'_> {
    /// The first call after construction starts the observer at that sample (r = 0).
    fn update(
        &mut self,
        q: &[f64],
        v: &[f64],
        tau_measured: &[f64],
    ) -> Result<&[f64], DynamicsError> {
        let n = self.model.n_joints();
        check_joint_values("tau_measured", n, tau_measured)?;
        if !self.started {
            self.reset(q, v)?;
            return Ok(self.residual());
        }
        let (mut momentum, mut beta) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
        self.dynamics
            .momentum_terms(self.model, q, v, &mut momentum[..n], &mut beta[..n])?;
        for i in 0..n {
            let friction = self.friction.as_ref().map_or(0.0, |f| f.torque(i, v[i]));
            self.integral[i] += (tau_measured[i] - friction - beta[i] + self.residual[i]) * self.dt;
            self.residual[i] =
                self.gain[i] * (momentum[i] - self.initial_momentum[i] - self.integral[i]);
        }
        Ok(self.residual())
    }

    fn reset(&mut self, q: &[f64], v: &[f64]) -> Result<(), DynamicsError> {
        let n = self.model.n_joints();
        let mut beta = [0.0; MAX_JOINTS];
        self.dynamics.momentum_terms(
            self.model,
            q,
            v,
            &mut self.initial_momentum[..n],
            &mut beta[..n],
        )?;
        self.integral = [0.0; MAX_JOINTS];
        self.residual = [0.0; MAX_JOINTS];
        self.started = true;
        Ok(())
    }
}

/// The direct estimate τ_ext = M(q) q̈ + C(q, q̇) q̇ + g(q) − τ, q̈ by differencing consecutive
/// velocities: what the model says the motion needs, minus what the motors gave. No lag, but it amplifies
/// velocity noise by 1/dt — the reason for the observer.
#[derive(Clone, Debug)]
pub struct DirectEstimate<'m> {
    model: &'m RobotModel,
    dynamics: Dynamics,
    dt: f64,
    previous_velocity: Option<[f64; MAX_JOINTS]>,
    estimate: [f64; MAX_JOINTS],
}

impl<'m> DirectEstimate<'m> {
    /// A direct estimate for `model` with velocities sampled every `dt` \[s\].
    pub fn new(model: &'m RobotModel, dt: f64) -> Result<Self, ObserverError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(ObserverError::Period(dt));
        }
        Ok(Self {
            model,
            dynamics: Dynamics::new(model),
            dt,
            previous_velocity: None,
            estimate: [0.0; MAX_JOINTS],
        })
    }
}

impl ExternalTorqueSource for DirectEstimate<'_> {
    /// Zero at the first sample (no acceleration yet).
    fn update(
        &mut self,
        q: &[f64],
        v: &[f64],
        tau_measured: &[f64],
    ) -> Result<&[f64], DynamicsError> {
        let n = self.model.n_joints();
        check_joint_values("tau_measured", n, tau_measured)?;
        let Some(previous) = self.previous_velocity else {
            self.reset(q, v)?;
            return Ok(&self.estimate[..n]);
        };
        let mut a = [0.0; MAX_JOINTS];
        for i in 0..n {
            a[i] = (v[i] - previous[i]) / self.dt;
        }
        let mut model_torque = [0.0; MAX_JOINTS];
        self.dynamics
            .inverse_dynamics(self.model, q, v, &a[..n], &mut model_torque[..n])?;
        for i in 0..n {
            self.estimate[i] = model_torque[i] - tau_measured[i];
        }
        let mut stored = [0.0; MAX_JOINTS];
        stored[..n].copy_from_slice(v);
        self.previous_velocity = Some(stored);
        Ok(&self.estimate[..n])
    }

    fn reset(&mut self, q: &[f64], v: &[f64]) -> Result<(), DynamicsError> {
        let n = self.model.n_joints();
        // Validates q and v as a full update would.
        let mut bias = [0.0; MAX_JOINTS];
        self.dynamics
            .coriolis_torques(self.model, q, v, &mut bias[..n])?;
        let mut stored = [0.0; MAX_JOINTS];
        stored[..n].copy_from_slice(v);
        self.previous_velocity = Some(stored);
        self.estimate = [0.0; MAX_JOINTS];
        Ok(())
    }
}
