//! Friction-cone constraint F ∈ F_μ (1.17) in the form (4.13): |n × F| ≤ μ (n · F) for the inward normal n.

use nalgebra::Vector3;

/// Whether `force` lies in the Coulomb cone of half-angle atan μ around the inward unit normal.
pub fn in_friction_cone(inward_normal: &Vector3<f64>, force: &Vector3<f64>, mu: f64) -> bool {
    let along = inward_normal.dot(force);
    along > 0.0 && inward_normal.cross(force).norm() <= mu * along
}

/// `force` turned, at constant magnitude, onto the cone boundary (just inside it, so that the result passes
/// [`in_friction_cone`] despite rounding) in the plane of the normal and the force when it lies outside the
/// cone; unchanged when inside. Along the outward normal (no plane defined) the
/// result points along the inward normal.
pub fn turn_into_friction_cone(
    inward_normal: &Vector3<f64>,
    force: &Vector3<f64>,
    mu: f64,
) -> Vector3<f64> {
    if in_friction_cone(inward_normal, force, mu) {
        return *force;
    }
    let magnitude = force.norm();
    let tangential = force - inward_normal * inward_normal.dot(force);
    let t = tangential.norm();
    if t.is_nan() || t <= 1e-12 * magnitude {
        return inward_normal * magnitude;
    }
    let alpha = mu.atan() * (1.0 - 1e-9);
    (inward_normal * alpha.cos() + tangential / t * alpha.sin()) * magnitude
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cone_boundary_is_atan_mu() {
        let n = Vector3::z();
        let mu = 0.6f64;
        let inside = mu.atan() - 1e-6;
        let outside = mu.atan() + 1e-6;
        assert!(in_friction_cone(
            &n,
            &Vector3::new(inside.sin(), 0.0, inside.cos()),
            mu
        ));
        assert!(!in_friction_cone(
            &n,
            &Vector3::new(outside.sin(), 0.0, outside.cos()),
            mu
        ));
        assert!(!in_friction_cone(&n, &-Vector3::z(), mu));
        assert!(!in_friction_cone(&n, &Vector3::zeros(), mu));
    }

    #[test]
    fn turning_into_the_cone_keeps_magnitude_and_plane() {
        let n = Vector3::z();
        let mu = 0.6f64;
        let inside = Vector3::new(0.1, 0.0, 1.0);
        assert_eq!(turn_into_friction_cone(&n, &inside, mu), inside);
        for f in [
            Vector3::new(3.0, 4.0, 1.0),
            Vector3::new(1.0, -2.0, -5.0),
            Vector3::new(0.0, 2.0, 0.0),
        ] {
            let g = turn_into_friction_cone(&n, &f, mu);
            assert!((g.norm() - f.norm()).abs() < 1e-12);
            assert!((g.angle(&n) - mu.atan()).abs() < 1e-8);
            assert!(in_friction_cone(&n, &g, mu));
            assert!(
                g.cross(&n).cross(&f.cross(&n)).norm() < 1e-9,
                "left the (n, F) plane"
            );
        }
        assert!((turn_into_friction_cone(&n, &-Vector3::z(), mu) - Vector3::z()).norm() < 1e-12);
    }
}
