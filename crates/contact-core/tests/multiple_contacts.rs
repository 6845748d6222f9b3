//! Algorithm 16 (§4.5.2): a contact held on link 7 (a payload, say), then a second one on link 5 or 6. The
//! single-contact estimate cannot explain the sum; with `multiple_contacts` the held contact is subtracted
//! and the second identified from the rest. Without noise both must be recovered exactly. With the contact
//! tracker (the default), the first is held once its track has settled, and the tracker follows the second.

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
    // Algorithm 16 as published: the previous call's contact is held (the tracker would wait for it to settle).
    let config = Config {
        multiple_contacts: true,
        tracking: false,
        ..contact_core::presets::iiwa::config()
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
    let mut estimator = Estimator::new(
        model,
        Config {
            tracking: false,
            ..contact_core::presets::iiwa::config()
        },
    )
    .unwrap();
    estimator.estimate(&q, &torques(&kin, &[&first])).unwrap();
    let e = estimator
        .estimate(&q, &torques(&kin, &[&first, &second]))
        .unwrap();
    assert!(e.held().is_none());
}

/// The arm still and the forces fixed, as a payload on link 7 and a hand on link 6 (on link 5 one sample
/// leaves a curve of points, which a still arm never narrows).
#[test]
fn the_tracker_holds_a_settled_contact_and_follows_the_second() {
    let model = common::iiwa_2k();
    let mut sim = Simulator::new(model, 18);
    let mut kin = Kinematics::new(model);
    let config = Config {
        multiple_contacts: true,
        ..contact_core::presets::iiwa::config()
    };
    let direction = ForceDirection::FrictionCone { mu: 0.3 };
    let (mut settled, mut held_right, mut second_right, mut first_again) = (0, 0, 0, 0);
    for _ in 0..16 {
        let q = sim.random_configuration(0.1);
        kin.update(model, &q);
        let first = sim.contact(&q, 7, 40.0, direction).unwrap();
        let second = sim.contact(&q, 6, 60.0, direction).unwrap();
        let alone = torques(&kin, &[&first]);
        let both = torques(&kin, &[&first, &second]);
        let mut estimator = Estimator::new(model, config.clone()).unwrap();
        for _ in 0..200 {
            estimator.estimate(&q, &alone).unwrap();
        }
        let tracked = |e: &contact_core::Estimate, c: &Contact| {
            e.tracked()
                .is_some_and(|h| h.link == c.link && (h.point - c.point).norm() < 1e-3)
        };
        if !tracked(estimator.last_estimate(), &first) {
            continue;
        }
        settled += 1;
        for _ in 0..200 {
            estimator.estimate(&q, &both).unwrap();
        }
        let e = estimator.last_estimate();
        let Some(held) = e.held() else {
            continue;
        };
        // Held as the settled track had it: its point and force, fixed meanwhile.
        if (held.point - first.point).norm() < 1e-3 && (held.force - first.force).norm() < 0.5 {
            held_right += 1;
        }
        second_right += usize::from(tracked(e, &second));
        // The second gone: the held contact answers alone at once, and once the second has stayed away
        // (`QUIET_CALLS`) the first is tracked again from where it was held.
        let e = estimator.estimate(&q, &alone).unwrap();
        let answered = e.held().is_none()
            && e.reported()
                .is_some_and(|r| r.link == first.link && (r.point - first.point).norm() < 1e-3);
        for _ in 0..60 {
            estimator.estimate(&q, &alone).unwrap();
        }
        let e = estimator.last_estimate();
        first_again += usize::from(answered && e.held().is_none() && tracked(e, &first));
    }
    println!(
        "16 pairs: the first settled in {settled}, held within 1 mm and 0.5 N in {held_right}, the second \
         tracked within 1 mm in {second_right}, the first alone again in {first_again}"
    );
    assert!(settled >= 12, "{settled}");
    assert!(held_right * 10 >= settled * 9, "{held_right} of {settled}");
    assert!(
        second_right * 10 >= settled * 8,
        "{second_right} of {settled}"
    );
    assert!(
        first_again * 10 >= settled * 9,
        "{first_again} of {settled}"
    );
}
