//! Small solvers several stages share.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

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

/// The Cholesky factor L (lower) of a symmetric positive definite N×N matrix of a small fixed size, read
/// from its lower triangle: the trackers' 5×5 filters and the surface fit's Gauss–Newton systems factor,
/// solve and invert one or more per hypothesis, face or step, and nalgebra's generic decomposition, and its
/// inverse by column solves of the full matrix, cost several times these loops, which the compiler unrolls
/// for a fixed N (the tracker's update: 261 k instructions per call, of which 12 % were nalgebra's).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Spd<const N: usize>(SMatrix<f64, N, N>);

impl<const N: usize> Spd<N> {
    /// The factor; `None` for a matrix with a pivot that is not positive (singular or indefinite) or a
    /// non-finite entry. Every entry below the diagonal enters the pivot of its row squared, so the pivots'
    /// test covers the whole factor.
    pub fn factor(m: &SMatrix<f64, N, N>) -> Option<Self> {
        let mut l = SMatrix::<f64, N, N>::zeros();
        for j in 0..N {
            let mut pivot = m[(j, j)];
            for k in 0..j {
                pivot -= l[(j, k)] * l[(j, k)];
            }
            // Also false for NaN.
            if !(pivot > 0.0 && pivot.is_finite()) {
                return None;
            }
            let diagonal = pivot.sqrt();
            l[(j, j)] = diagonal;
            for i in j + 1..N {
                let mut s = m[(i, j)];
                for k in 0..j {
                    s -= l[(i, k)] * l[(j, k)];
                }
                l[(i, j)] = s / diagonal;
            }
        }
        Some(Self(l))
    }

    /// x with M x = b.
    pub fn solve(&self, b: &SVector<f64, N>) -> SVector<f64, N> {
        let l = &self.0;
        let mut x = *b;
        for i in 0..N {
            for k in 0..i {
                x[i] -= l[(i, k)] * x[k];
            }
            x[i] /= l[(i, i)];
        }
        for i in (0..N).rev() {
            for k in i + 1..N {
                x[i] -= l[(k, i)] * x[k];
            }
            x[i] /= l[(i, i)];
        }
        x
    }

    /// M⁻¹ = L⁻ᵀL⁻¹, symmetric to the bit: L⁻¹ by forward substitution, then the lower triangle of the
    /// product, mirrored.
    pub fn inverse(&self) -> SMatrix<f64, N, N> {
        let l = &self.0;
        let mut inv_l = SMatrix::<f64, N, N>::zeros();
        for j in 0..N {
            inv_l[(j, j)] = 1.0 / l[(j, j)];
            for i in j + 1..N {
                let mut s = 0.0;
                for k in j..i {
                    s -= l[(i, k)] * inv_l[(k, j)];
                }
                inv_l[(i, j)] = s / l[(i, i)];
            }
        }
        let mut inverse = SMatrix::<f64, N, N>::zeros();
        for j in 0..N {
            for i in j..N {
                let mut s = 0.0;
                for k in i..N {
                    s += inv_l[(k, i)] * inv_l[(k, j)];
                }
                inverse[(i, j)] = s;
                inverse[(j, i)] = s;
            }
        }
        inverse
    }

    /// ln det M: one logarithm of the pivots' product where it is a normal number, else their sum of
    /// logarithms.
    pub fn log_det(&self) -> f64 {
        let product: f64 = (0..N).map(|i| self.0[(i, i)]).product();
        if product.is_normal() {
            2.0 * product.ln()
        } else {
            2.0 * (0..N).map(|i| self.0[(i, i)].ln()).sum::<f64>()
        }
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

    /// Against nalgebra's decomposition on random well- and ill-conditioned SPD matrices: the solve, the
    /// inverse and ln det agree to rounding; indefinite and non-finite matrices are refused.
    #[test]
    fn the_small_factor_agrees_with_nalgebra() {
        use nalgebra::{Matrix5, Vector5};
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut uniform = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for case in 0..200 {
            let a = Matrix5::from_fn(|_, _| uniform());
            // Scales from 1e-6 to 1e6 along the axes, as (F, u) mixes newtons and metres.
            let scale = Matrix5::from_diagonal(&Vector5::from_fn(|i, _| {
                10f64.powi((i as i32 * 3 - 6) * (case % 2))
            }));
            let m = scale * (a * a.transpose() + Matrix5::identity() * 1e-3) * scale;
            let ours = Spd::factor(&m).expect("positive definite");
            let theirs = m.cholesky().expect("positive definite");
            let b = Vector5::from_fn(|_, _| uniform());
            let x = theirs.solve(&b);
            assert!(
                (ours.solve(&b) - x).norm() <= 1e-9 * x.norm(),
                "case {case}"
            );
            let inverse = theirs.inverse();
            assert!(
                (ours.inverse() - inverse).norm() <= 1e-9 * inverse.norm(),
                "case {case}"
            );
            assert_eq!(ours.inverse(), ours.inverse().transpose());
            let log_det = 2.0 * theirs.l().diagonal().iter().map(|d| d.ln()).sum::<f64>();
            assert!(
                (ours.log_det() - log_det).abs() <= 1e-9 * log_det.abs().max(1.0),
                "case {case}"
            );
        }
        let m = Matrix5::identity();
        assert!(Spd::factor(&-m).is_none());
        assert!(Spd::factor(&(m * f64::NAN)).is_none());
        assert!(Spd::factor(&(m * f64::INFINITY)).is_none());
    }
}
