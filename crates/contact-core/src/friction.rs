//! Friction-cone constraint F ∈ F_μ (1.17) in the form (4.13): |n × F| ≤ μ (n · F) for the inward normal n.

use nalgebra::Vector3;

/// Whether `force` lies in the Coulomb cone of half-angle atan μ around the inward unit normal.
pub fn in_friction_cone(inward_normal: &Vector3<f64>, force: &Vector3<f64>, mu: f64) -> bool {
    let along = inward_normal.dot(force);
    along > 0.0 && inward_normal.cross(force).norm() <= mu * along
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
}
