//! Forward kinematics and Jacobians against independent computations: the joint origins listed in
//! assets/iiwa/SOURCE.md, and finite differences of the moving point.

mod common;

use contact_core::Kinematics;
use contact_core::sim::Simulator;
use nalgebra::{Point3, Vector3};

#[test]
fn iiwa_zero_configuration_matches_source_table() {
    let model = common::iiwa_2k();
    let mut kin = Kinematics::new(model);
    kin.update(model, &[0.0; 7]);
    let heights = [0.1575, 0.36, 0.5645, 0.78, 0.9645, 1.18, 1.261];
    let axes = [
        Vector3::z(),
        Vector3::y(),
        Vector3::z(),
        -Vector3::y(),
        Vector3::z(),
        Vector3::y(),
        Vector3::z(),
    ];
    for i in 1..=7 {
        assert!((kin.joint_origin(i) - Point3::new(0.0, 0.0, heights[i - 1])).norm() < 1e-12);
        assert!((kin.joint_axis(i) - axes[i - 1]).norm() < 1e-12, "axis {i}");
    }
}

#[test]
fn point_jacobian_equals_finite_differences_of_the_moving_point() {
    for model in [common::iiwa_2k()] {
        let mut sim = Simulator::new(model, 7);
        let mut kin = Kinematics::new(model);
        let mut shifted = Kinematics::new(model);
        let n = model.n_joints();
        for _ in 0..200 {
            let q = sim.random_configuration(0.01);
            kin.update(model, &q);
            let k = 1 + (sim.uniform() * n as f64) as usize;
            let local = Point3::new(
                sim.uniform() - 0.5,
                sim.uniform() - 0.5,
                sim.uniform() - 0.5,
            );
            let p = kin.link_pose(k) * local;
            for i in 1..=n {
                let h = 1e-6;
                let mut qp = q.clone();
                qp[i - 1] += h;
                shifted.update(model, &qp);
                let pp = shifted.link_pose(k) * local;
                qp[i - 1] -= 2.0 * h;
                shifted.update(model, &qp);
                let pm = shifted.link_pose(k) * local;
                let numeric = (pp - pm) / (2.0 * h);
                let analytic = if i <= k {
                    kin.point_jacobian_column(i, &p)
                } else {
                    Vector3::zeros()
                };
                assert!((numeric - analytic).norm() < 1e-8, "k {k} column {i}");
            }
        }
    }
}
