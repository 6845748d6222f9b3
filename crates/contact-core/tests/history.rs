//! Hypothesis 8 (§4.5.1, Fig. 4.13): a hand holds link 5 while the elbow straightens through q4 = 0, where
//! axes 3 and 5 line up and the torques of a link-5 contact stop determining it (d = 2). With history the
//! selected point stays on the truth all the way; without, it does not. With Table 4.8 noise the history
//! prior (the previous estimate's covariance plus process noise) keeps the median error well below that of
//! independent estimates.

mod common;

use contact_core::sim::{Contact, ForceDirection, Simulator};
use contact_core::{Config, Estimator, Kinematics};
use nalgebra::{Point3, Vector3};

/// q4 from −0.4 rad through 0 to +0.4 rad and back, in 0.004 rad steps (1 kHz at 4 rad/s).
fn sweep(q0: &[f64]) -> Vec<Vec<f64>> {
    let forth = (0..=200).map(|i| -0.4 + 0.004 * i as f64);
    let back = (0..200).rev().map(|i| -0.4 + 0.004 * i as f64);
    forth
        .chain(back)
        .map(|q4| {
            let mut q = q0.to_vec();
            q[3] = q4;
            q
        })
        .collect()
}

/// Largest and median distance between the selected point and the held contact along the sweep (∞ if a
/// step selects nothing), for a contact fixed in the link-5 frame.
fn errors(
    config: Config,
    path: &[Vec<f64>],
    local: &Point3<f64>,
    local_force: &Vector3<f64>,
    noise: Option<&mut Simulator>,
) -> (f64, f64) {
    let mut noise = noise;
    let model = common::iiwa_2k();
    let mut estimator = Estimator::new(model, config).unwrap();
    let mut kin = Kinematics::new(model);
    let mut tau = vec![0.0; 7];
    let mut all = Vec::with_capacity(path.len());
    for q in path {
        kin.update(model, q);
        let pose = kin.link_pose(5);
        let (point, force) = (pose * local, pose.rotation * local_force);
        kin.joint_torques(5, &point, &force, &mut tau);
        if let Some(sim) = noise.as_deref_mut() {
            sim.add_noise(&mut tau, &contact_core::IIWA_TORQUE_SIGMA);
        }
        let error = estimator
            .estimate(q, &tau)
            .unwrap()
            .selected()
            .map_or(f64::INFINITY, |c| (c.point - point).norm());
        all.push(error);
    }
    all.sort_by(f64::total_cmp);
    (all[all.len() - 1], all[all.len() / 2])
}

#[test]
fn history_carries_a_held_contact_through_the_elbow_singularity() {
    let model = common::iiwa_2k();
    let mut sim = Simulator::new(model, 5);
    let mut kin = Kinematics::new(model);
    let mut held: Option<(Vec<f64>, Contact)> = None;
    for _ in 0..200 {
        let mut q0 = sim.random_configuration(0.3);
        q0[3] = -0.4;
        let contact = sim.contact(&q0, 5, 100.0, ForceDirection::Normal).unwrap();
        let tau = sim.torques(&q0, &contact);
        // History has to start from a right answer: a pose where link 5 clearly feels the hand and the
        // estimate without history selects it.
        let mut fresh = Estimator::new(model, common::independent()).unwrap();
        let right = fresh
            .estimate(&q0, &tau)
            .unwrap()
            .selected()
            .is_some_and(|c| (c.point - contact.point).norm() < 1e-6);
        if tau[4].abs() > 2.0 && right {
            held = Some((q0, contact));
            break;
        }
    }
    let (q0, contact) = held.expect("a pose to start from");
    kin.update(model, &q0);
    let pose = kin.link_pose(5);
    let local_force = pose.rotation.inverse() * contact.force;
    let path = sweep(&q0);

    let local = contact.point_local;
    // Hypothesis 8 as the thesis has it: the tracker (which replaces its prior) off. Both with the thesis's
    // isotropic force prior: the normal-push prior alone brings the independent estimates of this normal
    // push within 11 mm (median under noise, from 36 mm), and what is measured here is what history adds.
    let isotropic = |config: Config| Config {
        normal_push_probability: 0.0,
        ..config
    };
    let thesis = isotropic(Config {
        tracking: false,
        ..contact_core::presets::iiwa::config()
    });
    let independent = isotropic(common::independent());
    let (with_history, _) = errors(thesis.clone(), &path, &local, &local_force, None);
    let (without, _) = errors(independent.clone(), &path, &local, &local_force, None);
    let mut noise = Simulator::new(model, 11);
    let (_, noisy_with) = errors(thesis, &path, &local, &local_force, Some(&mut noise));
    let mut noise = Simulator::new(model, 11);
    let (_, noisy_without) = errors(independent, &path, &local, &local_force, Some(&mut noise));
    println!(
        "with Table 4.8 noise, median |Δp|: {noisy_with:.2e} m with history, {noisy_without:.2e} m without"
    );
    println!(
        "worst |Δp| along the sweep: {with_history:.2e} m with history, {without:.2e} m without"
    );
    assert!(with_history < 0.010, "with history: {with_history} m");
    assert!(
        without > 0.010,
        "the sweep must be hard without history ({without} m)"
    );
    // With noise the prior carries the information of the earlier calls (a Kalman update): not within
    // 10 mm at every step, but far closer than the independent estimates over the sweep (its median: one
    // step that noise sends to another link would decide a worst case).
    assert!(
        noisy_with < 0.5 * noisy_without,
        "history must help under noise: {noisy_with} m with, {noisy_without} m without"
    );
}

/// A series cut where [`Estimator::ends_contact`] holds gives, piece by piece from fresh estimators, the same
/// estimates bit for bit as one pass: the parallel log estimation of `contactid estimate` rests on it.
#[test]
fn a_series_cut_where_no_contact_is_felt_estimates_the_same_in_pieces() {
    let model = common::iiwa_2k();
    let mut sim = Simulator::new(model, 23);
    // Held contacts of 1–40 samples on links 3–7 with pure-noise gaps of 0–3 samples between them, and
    // now and then a sample the estimator rejects (which must not count as a cut).
    let mut series = Vec::new();
    while series.len() < 600 {
        let q = sim.random_configuration(0.3);
        let link = 3 + (sim.uniform() * 5.0) as usize % 5;
        let contact = sim.contact(&q, link, 40.0, ForceDirection::FrictionCone { mu: 0.5 });
        for _ in 0..1 + (sim.uniform() * 40.0) as usize {
            let mut tau = match &contact {
                Some(c) => sim.torques(&q, c),
                None => vec![0.0; 7],
            };
            sim.add_noise(&mut tau, &contact_core::IIWA_TORQUE_SIGMA);
            if sim.uniform() < 0.02 {
                tau[2] = f64::NAN;
            }
            series.push((q.clone(), tau));
        }
        for _ in 0..(sim.uniform() * 4.0) as usize {
            let mut tau = vec![0.0; 7];
            sim.add_noise(&mut tau, &contact_core::IIWA_TORQUE_SIGMA);
            series.push((q.clone(), tau));
        }
    }
    let summary = |e: Result<&contact_core::Estimate, _>| {
        e.ok().map(|e| {
            let s = e.selected().map(|c| (c.link, c.point, c.force));
            let tracked = e.tracked().map(|h| (h.link, h.point, h.force, h.age));
            (
                e.kind(),
                s,
                tracked,
                e.candidates().len(),
                e.segments().len(),
            )
        })
    };
    let mut one_pass = Estimator::new(model, contact_core::presets::iiwa::config()).unwrap();
    let expected: Vec<_> = series
        .iter()
        .map(|(q, tau)| summary(one_pass.estimate(q, tau)))
        .collect();
    let mut cuts = 0;
    let probe = Estimator::new(model, contact_core::presets::iiwa::config()).unwrap();
    for (i, (q, tau)) in series.iter().enumerate() {
        let ends = probe.ends_contact(q, tau);
        let undetected = expected[i]
            .as_ref()
            .is_some_and(|(kind, ..)| *kind == contact_core::Kind::NoContact);
        assert_eq!(ends, undetected, "sample {i}");
        if !ends {
            continue;
        }
        cuts += 1;
        let mut piece = Estimator::new(model, contact_core::presets::iiwa::config()).unwrap();
        for (j, (q, tau)) in series.iter().enumerate().skip(i).take(60) {
            assert_eq!(
                summary(piece.estimate(q, tau)),
                expected[j],
                "cut {i}, sample {j}"
            );
        }
    }
    assert!(cuts > 20 && cuts < 300, "{cuts} cuts");
    // Without the cut rule the pieces differ: the tracker does carry information across samples.
    let differs = (1..series.len()).any(|i| {
        let mut piece = Estimator::new(model, contact_core::presets::iiwa::config()).unwrap();
        summary(piece.estimate(&series[i].0, &series[i].1)) != expected[i]
    });
    assert!(
        differs,
        "the calls before never mattered: the test cannot fail"
    );
}
