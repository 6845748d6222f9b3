//! The momentum observer (De Luca & Mattone): a step of external torque on a resting arm is followed with
//! the first-order lag 1/(1 + s/K_O) of each joint's gain, to its value, and within the noise floor the
//! filter predicts; on the arm in closed loop (impedance control, a spring–damper contact, moving) the
//! residual converges to the true Jᵀ F; friction is compensated when modelled.

mod common;

use contact_core::arm_simulation::{ArmSimulator, Impedance, MeasurementNoise, SpringContact};
use contact_core::sim::{ForceDirection, Simulator};
use contact_core::{
    DirectEstimate, Dynamics, ExternalTorqueSource, JointFriction, Kinematics, MomentumObserver,
};

const DT: f64 = 1e-3;
const GAINS: [f64; 7] = [20.0, 30.0, 40.0, 50.0, 60.0, 80.0, 100.0];

/// A resting arm held by its motors against gravity and external torques that appear at t = 0.1 s: the
/// motors give g(q) − τ_ext (static equilibrium), the observer must find τ_ext. The torques load every
/// joint (a contact on one link leaves the joints beyond it unloaded; the observer is linear in τ_ext).
fn step_response(noise_sigma: f64, seed: u64) -> (Vec<[f64; 7]>, [f64; 7]) {
    let model = common::iiwa_2k();
    let mut sim = Simulator::new(model, seed);
    let q = sim.random_configuration(0.3);
    let tau_ext = [6.0, -5.0, 4.0, -3.0, 2.0, -1.5, 1.0];
    let mut gravity = [0.0; 7];
    Dynamics::new(model)
        .gravity(model, &q, &mut gravity)
        .unwrap();
    let mut observer = MomentumObserver::new(model, &GAINS, DT).unwrap();
    let rest = [0.0; 7];
    let mut residuals = Vec::new();
    for k in 0..3000 {
        let t = k as f64 * DT;
        let mut measured = gravity;
        if t >= 0.1 {
            for i in 0..7 {
                measured[i] -= tau_ext[i];
            }
        }
        for m in measured.iter_mut() {
            *m += noise_sigma * sim.standard_normal();
        }
        let r = observer.update(&q, &rest, &measured).unwrap();
        residuals.push(r.try_into().unwrap());
    }
    (residuals, tau_ext)
}

#[test]
fn a_step_is_followed_with_the_time_constant_of_each_gain() {
    let (residuals, tau_ext) = step_response(0.0, 4);
    // The contact is in the measurement from sample 100 on: the observer integrates it over the interval
    // that ends there, so the step is at the start of that interval, sample 99.
    let (start, step) = (100, 99);
    for i in 0..7 {
        // First sample past 1 − e⁻¹ of the step: the time constant, to the sample.
        let crossing = (start..residuals.len())
            .find(|&k| residuals[k][i] / tau_ext[i] >= 1.0 - (-1.0f64).exp())
            .unwrap();
        let measured = (crossing - step) as f64 * DT;
        let expected = 1.0 / GAINS[i];
        println!(
            "joint {}: time constant {measured:.4} s, 1/K_O = {expected:.4} s",
            i + 1
        );
        assert!(
            (measured - expected).abs() <= 0.05 * expected,
            "joint {}: {measured} s against {expected} s",
            i + 1
        );
        // Converged: after 10 time constants (and more) r = τ_ext to rounding.
        let settled = residuals.last().unwrap()[i];
        assert!((settled - tau_ext[i]).abs() < 1e-9 * tau_ext[i].abs().max(1.0));
        assert_eq!(residuals[start - 1][i], 0.0, "nothing before the contact");
    }
}

#[test]
fn with_noisy_torques_the_residual_stays_within_the_filter_noise_floor() {
    let sigma = 0.5;
    let (residuals, tau_ext) = step_response(sigma, 9);
    // After convergence r − τ_ext is white noise through the first-order filter: its variance is
    // σ² K dt / (2 − K dt) (the stationary variance of r_k = (1 − K dt) r_{k−1} + K dt w_k).
    for i in 0..7 {
        let errors: Vec<f64> = residuals[1000..]
            .iter()
            .map(|r| r[i] - tau_ext[i])
            .collect();
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        let std =
            (errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / errors.len() as f64).sqrt();
        let kdt = GAINS[i] * DT;
        let predicted = sigma * (kdt / (2.0 - kdt)).sqrt();
        println!(
            "joint {}: std {std:.4} N·m, predicted {predicted:.4}, mean {mean:+.4}",
            i + 1
        );
        assert!((std / predicted - 1.0).abs() < 0.2, "joint {}", i + 1);
        // The mean of 2000 correlated samples: within 4 standard errors (about 2000·K dt/2 independent ones).
        let independent = errors.len() as f64 * kdt / 2.0;
        assert!(
            mean.abs() < 4.0 * std / independent.sqrt(),
            "joint {}: bias {mean}",
            i + 1
        );
    }
}

/// One sample of a run: the true τ_ext, the observer's residual and the direct estimate.
type Traces = ([f64; 7], [f64; 7], [f64; 7]);

/// A 4 s run of the closed-loop iiwa, moving along a slow sinusoid or holding its pose, a spring contact on
/// link `link` pushing from 1 s to 3 s; returns per sample (true τ_ext, observer r, direct estimate).
fn closed_loop(
    link: usize,
    stiffness: f64,
    moving: bool,
    friction: bool,
    noise: bool,
) -> Vec<Traces> {
    let model = common::iiwa_2k();
    let mut sim = Simulator::new(model, 21);
    let q0 = sim.random_configuration(0.4);
    let contact = sim.contact(&q0, link, 1.0, ForceDirection::Normal).unwrap();
    let mut kin = Kinematics::new(model);
    kin.update(model, &q0);
    let local = kin.link_pose(link).inverse_transform_point(&contact.point);
    let mut arm = ArmSimulator::new(model, Impedance::iiwa(), &q0, DT, 10);
    arm.add_contact(SpringContact {
        link,
        point_local: local,
        direction_local: kin.link_pose(link).rotation.inverse() * contact.force.normalize(),
        stiffness,
        damping: 0.02 * stiffness.sqrt() * 10.0,
        start: 1.0,
        end: 3.0,
        // 40 N were the arm rigid, plus the 1 cm the compliant arm gives way.
        depth: 40.0 / stiffness + 0.01,
        ramp: 0.2,
        obstacle: false,
    });
    let joint_friction = JointFriction {
        viscous: vec![2.0, 2.0, 1.5, 1.5, 0.8, 0.5, 0.3],
        coulomb: vec![1.0, 1.0, 0.8, 0.8, 0.4, 0.3, 0.2],
        smoothing: 0.01,
    };
    let mut observer = MomentumObserver::new(model, &[50.0; 7], DT).unwrap();
    if noise {
        let sensors = MeasurementNoise {
            position: 1e-5,
            velocity: 1e-3,
            torque: contact_core::IIWA_TORQUE_SIGMA.to_vec(),
        };
        arm = arm.with_noise(sensors, 5);
    }
    if friction {
        arm = arm.with_friction(joint_friction.clone());
        observer = observer.with_friction(joint_friction).unwrap();
    }
    let mut direct = DirectEstimate::new(model, DT).unwrap();
    let mut out = Vec::new();
    for k in 0..4000 {
        let t = (k + 1) as f64 * DT;
        let (q_d, v_d): (Vec<f64>, Vec<f64>) = (0..7)
            .map(|i| {
                let (w, amplitude) = (0.5 + 0.1 * i as f64, if moving { 0.1 } else { 0.0 });
                (
                    q0[i] + amplitude * (w * t).sin(),
                    amplitude * w * (w * t).cos(),
                )
            })
            .unzip();
        let sample = arm.step(&q_d, &v_d).unwrap();
        let r: [f64; 7] = observer
            .update(&sample.q_measured, &sample.v_measured, &sample.tau_measured)
            .unwrap()
            .try_into()
            .unwrap();
        let d: [f64; 7] = direct
            .update(&sample.q_measured, &sample.v_measured, &sample.tau_measured)
            .unwrap()
            .try_into()
            .unwrap();
        out.push((sample.tau_external.clone().try_into().unwrap(), r, d));
    }
    out
}

#[test]
fn on_the_moving_arm_the_residual_converges_to_the_contact_torques() {
    // A soft contact on the moving arm, a hard one on the arm holding its pose (a moving arm leaves a
    // 0.2 mm indentation at once), and friction the observer models.
    for (link, stiffness, moving, friction) in [
        (6, 5e3, true, false),
        (6, 2e5, false, false),
        (5, 5e3, true, true),
    ] {
        let run = closed_loop(link, stiffness, moving, friction, false);
        // Held part of the contact, 10 time constants after its ramp: 1.4 s … 2.8 s.
        let (mut worst, mut peak) = (0.0f64, 0.0f64);
        for (truth, r, _) in &run[1400..2800] {
            for i in 0..7 {
                worst = worst.max((r[i] - truth[i]).abs());
                peak = peak.max(truth[i].abs());
            }
        }
        println!(
            "link {link}, k = {stiffness} N/m, friction {friction}: worst |r − τ_ext| {worst:.4} N·m of peak {peak:.2}"
        );
        assert!(peak > 2.0, "the contact must load the joints");
        assert!(worst < 0.02 * peak, "link {link}: {worst} N·m");
        // Free motion before and after: the residual stays near zero.
        for (_, r, _) in run[100..900].iter().chain(&run[3500..]) {
            assert!(r.iter().all(|x| x.abs() < 0.02 * peak));
        }
    }
}

/// With sensor noise (Table 4.8 torques, 10⁻³ rad/s velocities) the direct estimate differentiates the
/// velocity noise; the observer filters it.
#[test]
fn with_sensor_noise_the_observer_beats_the_direct_estimate() {
    let run = closed_loop(6, 5e3, true, false, true);
    let rms = |pick: fn(&Traces) -> &[f64; 7]| {
        let squares: f64 = run[1400..2800]
            .iter()
            .map(|s| (0..7).map(|i| (pick(s)[i] - s.0[i]).powi(2)).sum::<f64>())
            .sum();
        (squares / (1400.0 * 7.0)).sqrt()
    };
    let (observer, direct) = (rms(|s| &s.1), rms(|s| &s.2));
    println!("rms |τ̂ − τ_ext| with noise: observer {observer:.3} N·m, direct {direct:.3} N·m");
    assert!(
        observer < direct / 3.0,
        "observer {observer}, direct {direct}"
    );
    assert!(observer < 0.3, "{observer} N·m");
}

#[test]
fn bad_observer_settings_are_refused() {
    let model = common::iiwa_2k();
    assert!(MomentumObserver::new(model, &[50.0; 6], DT).is_err());
    assert!(MomentumObserver::new(model, &[50.0; 7], 0.0).is_err());
    assert!(
        MomentumObserver::new(model, &[2000.0; 7], DT).is_err(),
        "K dt ≥ 1 is unstable"
    );
    assert!(MomentumObserver::new(model, &[-1.0; 7], DT).is_err());
    let bad_friction = JointFriction {
        viscous: vec![1.0; 7],
        coulomb: vec![f64::NAN; 7],
        smoothing: 0.01,
    };
    let observer = MomentumObserver::new(model, &[50.0; 7], DT).unwrap();
    assert!(observer.with_friction(bad_friction).is_err());
    let mut observer = MomentumObserver::new(model, &[50.0; 7], DT).unwrap();
    assert!(
        observer
            .update(&[0.0; 7], &[0.0; 7], &[f64::NAN; 7])
            .is_err()
    );
    assert!(observer.update(&[0.0; 7], &[0.0; 6], &[0.0; 7]).is_err());
}
