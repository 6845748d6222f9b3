//! Rigid-body inertia of a moving body: mass m, centre of mass c and rotational inertia I_c about c, all in
//! the body frame — the URDF `<inertial>` of every link rigidly attached to the body, combined.

use nalgebra::{Isometry3, Matrix3, Vector3};

/// Mass \[kg\], centre of mass \[m\] and rotational inertia about the centre of mass \[kg·m²\] in one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertia {
    /// m \[kg\].
    pub mass: f64,
    /// Centre of mass c in the frame \[m\].
    pub com: Vector3<f64>,
    /// I_c, about c with the frame's axes \[kg·m²\].
    pub rotational: Matrix3<f64>,
}

/// Why a set of inertial parameters is not physical.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum InertiaError {
    /// The mass \[kg\] is negative or not finite.
    #[error("mass {0} is not a finite non-negative number")]
    Mass(f64),
    /// An entry of c or I_c is NaN or infinite.
    #[error("a centre-of-mass or inertia entry is not finite")]
    NotFinite,
    /// I_c is not symmetric, or its principal moments \[kg·m²\] (given) are not all ≥ 0 with each at most
    /// the sum of the other two.
    #[error(
        "rotational inertia is not symmetric positive semi-definite with the triangle inequality (principal moments {0:?})"
    )]
    NotPhysical([f64; 3]),
}

impl Inertia {
    /// No body: zero mass and inertia, c at the origin; the neutral element of [`combined`](Self::combined).
    pub const ZERO: Inertia = Inertia {
        mass: 0.0,
        com: Vector3::new(0.0, 0.0, 0.0),
        rotational: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// From the six URDF entries (ixx, ixy, ixz, iyy, iyz, izz) about c, axes those of `frame` (the
    /// `<inertial><origin>` pose in the body frame, whose origin is c).
    pub fn from_urdf(mass: f64, frame: &Isometry3<f64>, entries: [f64; 6]) -> Self {
        let [ixx, ixy, ixz, iyy, iyz, izz] = entries;
        let local = Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz);
        let r = frame.rotation.to_rotation_matrix();
        Self {
            mass,
            com: frame.translation.vector,
            rotational: r * local * r.transpose(),
        }
    }

    /// The same body seen from a frame in which this inertia's frame has pose `pose`.
    pub fn transformed(&self, pose: &Isometry3<f64>) -> Self {
        let r = pose.rotation.to_rotation_matrix();
        Self {
            mass: self.mass,
            com: pose * nalgebra::Point3::from(self.com) - nalgebra::Point3::origin(),
            rotational: r * self.rotational * r.transpose(),
        }
    }

    /// Two bodies rigidly joined, both expressed in the same frame (parallel-axis theorem).
    pub fn combined(&self, other: &Inertia) -> Self {
        let mass = self.mass + other.mass;
        if mass <= 0.0 {
            return Inertia::ZERO;
        }
        let com = (self.com * self.mass + other.com * other.mass) / mass;
        let shifted = |i: &Inertia| {
            let d = i.com - com;
            i.rotational + i.mass * (Matrix3::identity() * d.norm_squared() - d * d.transpose())
        };
        Self {
            mass,
            com,
            rotational: shifted(self) + shifted(other),
        }
    }

    /// Checks that the parameters describe a physical body: m ≥ 0, finite entries, I_c symmetric with
    /// principal moments ≥ 0 that satisfy the triangle inequality (a tolerance of 1e-9 of the largest).
    pub fn validate(&self) -> Result<(), InertiaError> {
        if !(self.mass.is_finite() && self.mass >= 0.0) {
            return Err(InertiaError::Mass(self.mass));
        }
        if !(self.com.iter().chain(self.rotational.iter())).all(|x| x.is_finite()) {
            return Err(InertiaError::NotFinite);
        }
        let asymmetry = (self.rotational - self.rotational.transpose()).amax();
        let mut moments = self.rotational.symmetric_eigenvalues();
        moments
            .as_mut_slice()
            .sort_by(|a: &f64, b: &f64| a.total_cmp(b));
        let m = [moments[0], moments[1], moments[2]];
        let tolerance = 1e-9 * m[2].abs().max(f64::MIN_POSITIVE);
        if asymmetry > tolerance || m[0] < -tolerance || m[0] + m[1] < m[2] - tolerance {
            return Err(InertiaError::NotPhysical(m));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    /// A solid box a × b × c of mass m about its centre.
    fn cuboid(m: f64, a: f64, b: f64, c: f64) -> Matrix3<f64> {
        Matrix3::from_diagonal(&Vector3::new(b * b + c * c, a * a + c * c, a * a + b * b))
            * (m / 12.0)
    }

    #[test]
    fn two_halves_of_a_box_make_the_box() {
        // A 2 × 1 × 1 box of 4 kg split along x into two 1 × 1 × 1 cubes of 2 kg, one of them given in a
        // frame rotated by 90° about z (a cube's inertia does not change, its centre does).
        let left = Inertia {
            mass: 2.0,
            com: Vector3::new(-0.5, 0.0, 0.0),
            rotational: cuboid(2.0, 1.0, 1.0, 1.0),
        };
        let turn = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2),
        );
        let right_in_turned = Inertia {
            mass: 2.0,
            com: Vector3::new(0.0, -0.5, 0.0),
            rotational: cuboid(2.0, 1.0, 1.0, 1.0),
        };
        let right = right_in_turned.transformed(&turn);
        assert!((right.com - Vector3::new(0.5, 0.0, 0.0)).norm() < 1e-15);
        let whole = left.combined(&right);
        assert_eq!(whole.mass, 4.0);
        assert!(whole.com.norm() < 1e-15);
        assert!((whole.rotational - cuboid(4.0, 2.0, 1.0, 1.0)).amax() < 1e-14);
        whole.validate().unwrap();
        // The URDF entries of a rod along x given in a frame turned 90° about z: the rod lies along y.
        let rod = Inertia::from_urdf(1.0, &turn, [0.0, 0.0, 0.0, 1.0, 0.0, 1.0]);
        assert!(
            (rod.rotational - Matrix3::from_diagonal(&Vector3::new(1.0, 0.0, 1.0))).amax() < 1e-15
        );
    }

    #[test]
    fn unphysical_parameters_are_refused() {
        let good = Inertia {
            mass: 1.0,
            com: Vector3::zeros(),
            rotational: Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 1.5)),
        };
        good.validate().unwrap();
        let with = |f: fn(&mut Inertia)| {
            let mut i = good;
            f(&mut i);
            i.validate()
        };
        assert!(matches!(
            with(|i| i.mass = -1.0),
            Err(InertiaError::Mass(_))
        ));
        assert!(matches!(
            with(|i| i.com.x = f64::NAN),
            Err(InertiaError::NotFinite)
        ));
        // 1 + 1 < 3: no body has these principal moments.
        assert!(matches!(
            with(|i| i.rotational[(2, 2)] = 3.0),
            Err(InertiaError::NotPhysical(_))
        ));
        assert!(matches!(
            with(|i| i.rotational[(0, 1)] = 0.5),
            Err(InertiaError::NotPhysical(_))
        ));
        assert_eq!(Inertia::ZERO.validate(), Ok(()));
    }
}
