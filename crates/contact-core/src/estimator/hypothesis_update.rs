//! One hypothesis of the contact tracker through one call: the random walk of its force and point
//! ([`FORCE_DRIFT`], [`POINT_DRIFT`]), the extended Kalman step on the call's torques and the predictive
//! density that weighs it — the **Model** and **Weights** of `contact_tracking`, where the equations are.

use nalgebra::{Matrix2, Point3, SMatrix, SVector, Vector3};

use super::contact_tracking::Track;
use super::evidence::LinkEvidence;
use super::surface_fit::face_tangents;
use crate::model::LinkSurface;
use crate::numerics::Spd;

/// Standard deviation of the point's random walk per call \[m\]: 0.03 mm at 1 kHz follows a contact sliding
/// at a few cm/s (the track lags it by a millimetre or two) and costs a still one little of its averaging.
const POINT_DRIFT: f64 = 3e-5;
/// Standard deviation of the force's random walk per call \[N\]: 200 N/s at 1 kHz, a hand's push changing
/// as fast as people push, and no looser. Where a sample leaves the point free along a curve
/// (`face_filter`), the point and the force's magnitude trade along it (a longer lever, a smaller force),
/// and only the force's steadiness and its turning in the link frame tell them apart. One value for every
/// link: hypotheses on different links are compared by their predictive densities, which a looser walk on
/// one of them would widen.
pub(super) const FORCE_DRIFT: f64 = 0.2;
/// Gauss–Newton steps of one update: a track moves little between calls, and the next call goes on from
/// where this one's step landed.
const ITERATIONS: usize = 1;

/// One call's prediction and iterated update of `track`; returns ln p(τ | track) (`contact_tracking`'s **Weights**), `None`
/// where the update is undefined (non-finite or singular).
pub(super) fn advance(
    track: &mut Track,
    evidence: &LinkEvidence,
    surface: &LinkSurface,
) -> Option<f64> {
    let tangents = face_tangents(surface, track.face);
    let mut predicted = track.covariance;
    for i in 3..5 {
        predicted[(i, i)] += POINT_DRIFT * POINT_DRIFT;
    }
    for i in 0..3 {
        predicted[(i, i)] += FORCE_DRIFT * FORCE_DRIFT;
    }
    let prior = Spd::factor(&predicted)?;
    let ln_det_prior = prior.log_det();
    let prior_information = prior.inverse();
    let (start_point, start_force) = (track.point, track.force);
    let deviation = |p: &Point3<f64>, f: &Vector3<f64>| {
        let d = f - start_force;
        let along = p - start_point;
        SVector::<f64, 5>::new(
            d.x,
            d.y,
            d.z,
            tangents[0].dot(&along),
            tangents[1].dot(&along),
        )
    };
    let (mut face, mut point, mut force) = (track.face, track.point, track.force);
    for _ in 0..ITERATIONS {
        let (h, g) = evidence.linearised(&point, &force, &tangents);
        let step = Spd::factor(&(h + prior_information))?
            .solve(&(g - prior_information * deviation(&point, &force)));
        force += step.fixed_rows::<3>(0);
        let moved = point + tangents[0] * step[3] + tangents[1] * step[4];
        (face, point) = surface.walk_to_nearest(face, &moved);
    }
    let (h, _) = evidence.linearised(&point, &force, &tangents);
    let posterior = Spd::factor(&(h + prior_information))?;
    let ln_det_posterior = posterior.log_det();
    force = evidence.nearest_in_cone(&-surface.normal(face), &force);
    let d = deviation(&point, &force);
    let log_predictive = -0.5
        * (evidence.residual(&point, &force)
            + d.dot(&(prior_information * d))
            + ln_det_posterior
            + ln_det_prior);
    let covariance = retangent(
        &posterior.inverse(),
        &tangents,
        &face_tangents(surface, face),
    );
    // Rounding leaves R Σ_uu Rᵀ off symmetry; the next call's factorisation reads one triangle only.
    let covariance = (covariance + covariance.transpose()) * 0.5;
    let finite = log_predictive.is_finite() && covariance.iter().all(|c| c.is_finite());
    finite.then(|| {
        (track.face, track.point, track.force, track.covariance) = (face, point, force, covariance);
        log_predictive
    })
}

/// A covariance of (F, u) in the tangent basis `from`, expressed in the basis `to` of another face.
fn retangent(
    covariance: &SMatrix<f64, 5, 5>,
    from: &[Vector3<f64>; 2],
    to: &[Vector3<f64>; 2],
) -> SMatrix<f64, 5, 5> {
    // The change of basis is the identity on F and the 2×2 R = [tᵢ·fⱼ] on u: C Σ Cᵀ keeps Σ_FF, turns
    // Σ_Fu into Σ_Fu Rᵀ and Σ_uu into R Σ_uu Rᵀ.
    let r = Matrix2::from_fn(|i, j| to[i].dot(&from[j]));
    let mut turned = *covariance;
    let force_point = covariance.fixed_view::<3, 2>(0, 3) * r.transpose();
    let point_force = r * covariance.fixed_view::<2, 3>(3, 0);
    turned.fixed_view_mut::<3, 2>(0, 3).copy_from(&force_point);
    turned.fixed_view_mut::<2, 3>(3, 0).copy_from(&point_force);
    turned
        .fixed_view_mut::<2, 2>(3, 3)
        .copy_from(&(r * covariance.fixed_view::<2, 2>(3, 3) * r.transpose()));
    turned
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The change of tangent basis by blocks equals the dense C Σ Cᵀ, C = diag(I₃, [tᵢ·fⱼ]).
    #[test]
    fn a_covariance_changes_tangent_basis_as_the_dense_product() {
        let root = SMatrix::<f64, 5, 5>::from_fn(|i, j| ((i * 7 + j * 3) % 11) as f64 - 5.0);
        let covariance = root * root.transpose();
        let from = [Vector3::new(1.0, 0.0, 0.0), Vector3::new(0.0, 1.0, 0.0)];
        let (c, s) = (0.3f64.cos(), 0.3f64.sin());
        let to = [Vector3::new(c, s, 0.1), Vector3::new(-s, c, 0.2)];
        let mut change = SMatrix::<f64, 5, 5>::identity();
        for (i, t) in to.iter().enumerate() {
            for (j, f) in from.iter().enumerate() {
                change[(3 + i, 3 + j)] = t.dot(f);
            }
        }
        let dense = change * covariance * change.transpose();
        let turned = retangent(&covariance, &from, &to);
        assert!((turned - dense).norm() <= 1e-12 * dense.norm());
    }
}
