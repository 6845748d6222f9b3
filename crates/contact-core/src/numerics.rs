//! Small solvers several stages share.

use nalgebra::{Matrix3, Vector3};

/// The Cholesky factor L (lower, row-major 0; 1 2; 3 4 5) of a symmetric positive definite 3×3 matrix,
/// written out: the evidence factors one per surface point, and nalgebra's generic factorisation costs more
/// than the rest of the point together.
pub(crate) struct Spd3([f64; 6]);

impl Spd3 {
    /// The factor, if every pivot is above `relative` times its diagonal entry (0: merely positive); `None`
    /// for a singular, indefinite or non-finite matrix. The ratio is the squared sine of the angle between
    /// a column and the span of the previous ones in the metric of the matrix, so the test is scale free.
    pub fn factor(m: &Matrix3<f64>, relative: f64) -> Option<Self> {
        let pivot = |s: f64, diagonal: f64| (s > relative * diagonal && s > 0.0).then(|| s.sqrt());
        let l00 = pivot(m[(0, 0)], m[(0, 0)])?;
        let l10 = m[(1, 0)] / l00;
        let l20 = m[(2, 0)] / l00;
        let l11 = pivot(m[(1, 1)] - l10 * l10, m[(1, 1)])?;
        let l21 = (m[(2, 1)] - l20 * l10) / l11;
        let l22 = pivot(m[(2, 2)] - l20 * l20 - l21 * l21, m[(2, 2)])?;
        let l = [l00, l10, l11, l20, l21, l22];
        l.iter().all(|v| v.is_finite()).then_some(Self(l))
    }

    /// x with M x = b.
    pub fn solve(&self, b: &Vector3<f64>) -> Vector3<f64> {
        let [l00, l10, l11, l20, l21, l22] = self.0;
        let y0 = b[0] / l00;
        let y1 = (b[1] - l10 * y0) / l11;
        let y2 = (b[2] - l20 * y0 - l21 * y1) / l22;
        let x2 = y2 / l22;
        let x1 = (y1 - l21 * x2) / l11;
        let x0 = (y0 - l10 * x1 - l20 * x2) / l00;
        Vector3::new(x0, x1, x2)
    }

    /// M⁻¹, a column per unit vector.
    pub fn inverse(&self) -> Matrix3<f64> {
        Matrix3::from_columns(&[
            self.solve(&Vector3::x()),
            self.solve(&Vector3::y()),
            self.solve(&Vector3::z()),
        ])
    }

    /// ln det M.
    pub fn log_det(&self) -> f64 {
        2.0 * (self.0[0] * self.0[2] * self.0[5]).ln()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_factor_solves_and_knows_its_determinant() {
        let m = Matrix3::new(4.0, 2.0, 0.6, 2.0, 5.0, 1.0, 0.6, 1.0, 3.0);
        let f = Spd3::factor(&m, 0.0).unwrap();
        let x = Vector3::new(1.0, -2.0, 0.5);
        assert!((f.solve(&(m * x)) - x).norm() < 1e-12);
        assert!((f.inverse() * m - Matrix3::identity()).norm() < 1e-12);
        assert!((f.log_det() - m.determinant().ln()).abs() < 1e-12);
        assert!(Spd3::factor(&-m, 0.0).is_none());
        assert!(Spd3::factor(&(m * f64::NAN), 0.0).is_none());
    }
}
