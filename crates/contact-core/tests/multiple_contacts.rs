//! Algorithm 16 (§4.5.2): a contact held on link 7 (a payload, say), then a second one on link 5 or 6. The
//! single-contact estimate cannot explain the sum; with `multiple_contacts` the held contact is subtracted
//! and the second identified from the rest. Without noise both must be recovered exactly.

mod common;

use contact_core::sim::{Contact, ForceDirection, Simulator};
use contact_core::{Config, Estimator, Kinematics};

fn torques(kin: &Kinematics, contacts: &[&Contact]) -> Vec<f64> {
    let mut total = vec![0.0; 7];
    let mut one = vec![0.0; 7];
    for c in contacts {
        kin.joint_torques(c.link, &c.point, &c.force, &mut one);
        for (t, o) in total.iter_mut().zip(&one) {
            *t += o;
        }
    }
    total
}

#[test]
fn a_second_contact_is_found_while_the_first_is_held() {
    let model = common::iiwa_2k();
    let mut sim = Simulator::new(model, 16);
    let mut kin = Kinematics::new(model);
    let config = Config {
        multiple_contacts: true,
        ..Config::default()
    };
    let (mut tried, mut found, mut one_fits) = (0, 0, 0);
    while tried < 60 {
        let q = sim.random_configuration(0.1);
        kin.update(model, &q);
        let first = sim
            .contact(&q, 7, 40.0, ForceDirection::Normal)
            .expect("link 7 surface");
        let alone = torques(&kin, &[&first]);
        let mut estimator = Estimator::new(model, config.clone()).unwrap();
        // The first contact alone, for a few calls: it must be identified exactly to be held.
        let held_right = (0..3).all(|_| {
            let e = estimator.estimate(&q, &alone).unwrap();
            e.held().is_none()
                && e.selected()
                    .is_some_and(|c| (c.point - first.point).norm() < 1e-6)
        });
        if !held_right {
            continue;
        }
        let second = sim
            .contact(&q, 5 + tried % 2, 60.0, ForceDirection::Normal)
            .expect("surface");
        tried += 1;
        let both = torques(&kin, &[&first, &second]);

        let e = estimator.estimate(&q, &both).unwrap();
        let Some(held) = e.held() else {
            // Only allowed when one contact explains the sum by itself (χ²(n − 5 = 2) at 99.9 %).
            assert!(
                e.selected().is_some_and(|c| c.residual <= 13.816),
                "neither one contact nor two: {e:?}"
            );
            one_fits += 1;
            continue;
        };
        assert!(
            (held.point - first.point).norm() < 1e-9 && (held.force - first.force).norm() < 1e-9
        );
        let nearest = e
            .nearest_to(&second.point)
            .expect("the second contact has candidates");
        if (nearest.point - second.point).norm() < 1e-6
            && (nearest.force - second.force).norm() < 1e-6
        {
            found += 1;
        }
        // The second contact gone: the first alone again, and no contact is held any more.
        let e = estimator.estimate(&q, &alone).unwrap();
        assert!(e.held().is_none());
        assert!(
            e.selected()
                .is_some_and(|c| (c.point - first.point).norm() < 1e-6)
        );
    }
    let split = tried - one_fits;
    println!(
        "{tried} pairs: {one_fits} explained by one contact within the noise, the second recovered in \
         {found} of the other {split}"
    );
    assert!(split >= 20 && found * 10 >= split * 8, "{found} of {split}");
}

#[test]
fn without_the_option_the_sum_is_one_unexplained_contact() {
    let model = common::iiwa_2k();
    let mut sim = Simulator::new(model, 17);
    let mut kin = Kinematics::new(model);
    let q = sim.random_configuration(0.1);
    kin.update(model, &q);
    let first = sim.contact(&q, 7, 40.0, ForceDirection::Normal).unwrap();
    let second = sim.contact(&q, 5, 60.0, ForceDirection::Normal).unwrap();
    let mut estimator = Estimator::new(model, Config::default()).unwrap();
    estimator.estimate(&q, &torques(&kin, &[&first])).unwrap();
    let e = estimator
        .estimate(&q, &torques(&kin, &[&first, &second]))
        .unwrap();
    assert!(e.held().is_none());
}
