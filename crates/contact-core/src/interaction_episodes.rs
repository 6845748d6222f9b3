//! Simulated contact episodes labelled Soft or Hard, to train and to evaluate the Soft/Hard classifier
//! ([`crate::handling::nature`]) — simulated, not recorded: the closed-loop arm of
//! [`crate::arm_simulation`] with sensor noise, the momentum observer's τ̂_ext, the window the classifier
//! would see.
//!
//! Each episode (one seed): the arm follows a random [`SineTrajectory`] (amplitudes ≤ 0.4 rad,
//! 0.05–0.3 Hz) under joint impedance control; after 0.3–0.5 s a contact begins on one of the links,
//! soft (k log-uniform in 1–10 kN/m, human tissue) or hard (100–500 kN/m, the environment), and in either
//! case either pressing the arm (a hand or an object pushed against it, 10–120 N ramped over 0.05–0.3 s)
//! or standing in its way (a person or a wall the moving arm runs into, [`obstacle_in_path`]) — so that
//! neither the level nor the way the contact comes about tells the classes apart, only how the contact
//! and the compliant arm respond.

use rayon::prelude::*;

use crate::arm_simulation::{
    ArmSimulator, Impedance, MeasurementNoise, SineTrajectory, SpringContact, obstacle_in_path,
};
use crate::dynamics::DynamicsError;
use crate::handling::Nature;
use crate::handling::nature::{
    NatureError, NatureNetwork, NatureWorkspace, OnsetWindow, nature_of,
};
use crate::kinematics::Kinematics;
use crate::model::RobotModel;
use crate::observer::{ExternalTorqueSource, MomentumObserver, ObserverError};
use crate::sim::{ForceDirection, Simulator};

// In `handling` (no simulation needed), so that the log pipeline labels its truth without the `sim` feature.
pub use crate::handling::{HARD_STIFFNESS, nature_of_stiffness};

/// How the contact comes about.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Approach {
    /// The environment presses the arm (an imposed indentation).
    Pressing,
    /// The moving arm runs into it (an obstacle in the path of a link point).
    Collision,
}

impl Approach {
    /// The approach's snake_case name (`"pressing"`), for output and logs.
    pub fn as_str(self) -> &'static str {
        match self {
            Approach::Pressing => "pressing",
            Approach::Collision => "collision",
        }
    }
}

/// Where the window's external torques come from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TorqueSensing {
    /// The momentum observer of gain K_O \[1/s\] on every joint, from the noisy q, q̇ and motor torques.
    Observer {
        /// K_O \[1/s\], the same on every joint.
        gain: f64,
    },
    /// Joint torque sensors: the true τ_ext with the sensor noise (as the iiwa reports it, Table 4.8).
    Sensors,
}

/// How episodes are simulated and observed.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeOptions {
    /// Samples per window.
    pub window: usize,
    /// Control and sample period \[s\].
    pub period: f64,
    /// Where the window's τ̂_ext come from.
    pub sensing: TorqueSensing,
    /// The links a contact may touch (1-based).
    pub links: Vec<usize>,
    /// Detection thresholds δ_τ,i (1.12) that start a window.
    pub thresholds: Vec<f64>,
    /// Noise on the measured q, q̇ and torques (one torque σ per joint).
    pub noise: MeasurementNoise,
    /// The arm's joint impedance controller gains (one per joint).
    pub impedance: Impedance,
}

impl EpisodeOptions {
    /// The iiwa at 1 kHz: its joint torque sensors with Table 4.8 noise, 4σ detection, links 2–7 (link 1
    /// turns about the vertical axis under the base's own cover).
    pub fn iiwa(window: usize) -> Self {
        let sigma = crate::IIWA_TORQUE_SIGMA;
        Self {
            window,
            period: 1e-3,
            sensing: TorqueSensing::Sensors,
            links: (2..=7).collect(),
            thresholds: sigma.iter().map(|s| 4.0 * s).collect(),
            noise: MeasurementNoise {
                position: 1e-6,
                velocity: 1e-3,
                torque: sigma.to_vec(),
            },
            impedance: Impedance::iiwa(),
        }
    }
}

/// One observed episode.
#[derive(Clone, Debug, PartialEq)]
pub struct LabeledWindow {
    /// The label, drawn first: the stiffness is then drawn in its class (Soft 1–10 kN/m, Hard 100–500 kN/m).
    pub nature: Nature,
    /// How the contact came about.
    pub approach: Approach,
    /// Link index k of the contact, 1..=n.
    pub link: usize,
    /// k \[N/m\].
    pub stiffness: f64,
    /// From the contact's start to the window's first sample \[s\].
    pub delay: f64,
    /// Largest true contact force over the window \[N\].
    pub peak_force: f64,
    /// τ̂_ext over the window, time-major (`torques[t·n + i]`).
    pub torques: Vec<f64>,
}

/// Why an episode gave no window.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum EpisodeError {
    /// The arm's dynamics failed (a singular mass matrix, a non-finite state).
    #[error(transparent)]
    Dynamics(#[from] DynamicsError),
    /// The momentum observer of [`TorqueSensing::Observer`] could not be set up.
    #[error(transparent)]
    Observer(#[from] ObserverError),
    /// The window, or the classifier given it, was refused.
    #[error(transparent)]
    Window(#[from] NatureError),
    /// The drawn link (given) has no surface mesh.
    #[error("link {0} has no surface to touch")]
    NoSurface(usize),
    /// [`EpisodeOptions::links`] is empty.
    #[error("the options name no links")]
    NoLinks,
    /// A link index (first) outside 1..=n (n second).
    #[error("link {0}: the links are 1 to {1}")]
    Link(usize, usize),
    /// [`EpisodeOptions::period`] \[s\] is not in (0, 0.1].
    #[error("period {0} s: must be finite, positive and at most 0.1 s")]
    Period(f64),
    /// The thresholds, the torque noise or the impedance gains do not have n entries (n given).
    #[error("the thresholds, torque noise and impedance gains need one entry per joint ({0})")]
    PerJoint(usize),
}

/// Time before the contact may start and the longest wait for its detection \[s\].
const EARLIEST_START: f64 = 0.3;
const LONGEST_WAIT: f64 = 1.0;
/// Integration substeps per control period (stiff contacts need them).
const SUBSTEPS: usize = 10;

/// Episode `seed`: its window, or `None` when the contact was never felt within a second.
pub fn simulate_episode(
    model: &RobotModel,
    options: &EpisodeOptions,
    seed: u64,
) -> Result<Option<LabeledWindow>, EpisodeError> {
    let n = model.n_joints();
    if options.links.is_empty() {
        return Err(EpisodeError::NoLinks);
    }
    if let Some(&k) = options.links.iter().find(|&&k| !(1..=n).contains(&k)) {
        return Err(EpisodeError::Link(k, n));
    }
    if !(options.period > 0.0 && options.period <= 0.1) {
        return Err(EpisodeError::Period(options.period));
    }
    let per_joint = [
        options.thresholds.len(),
        options.noise.torque.len(),
        options.impedance.stiffness.len(),
        options.impedance.damping.len(),
    ];
    if per_joint.iter().any(|&len| len != n) {
        return Err(EpisodeError::PerJoint(n));
    }
    let mut sim = Simulator::new(model, seed);
    let mut kin = Kinematics::new(model);
    let trajectory = SineTrajectory::random(&mut sim, 0.4, (0.05, 0.3));
    let link = options.links[(sim.uniform() * options.links.len() as f64) as usize];
    let nature = if sim.uniform() < 0.5 {
        Nature::Soft
    } else {
        Nature::Hard
    };
    let stiffness = match nature {
        Nature::Soft => 1e3 * 10f64.powf(sim.uniform()),
        Nature::Hard => HARD_STIFFNESS * 5f64.powf(sim.uniform()),
    };
    let approach = if sim.uniform() < 0.5 {
        Approach::Pressing
    } else {
        Approach::Collision
    };
    let start = EARLIEST_START + 0.2 * sim.uniform();
    let active = (start, start + 2.0 * LONGEST_WAIT);
    let (q, v) = trajectory.at(start);
    let contact = match approach {
        Approach::Pressing => {
            let touch = sim
                .contact(&q, link, 1.0, ForceDirection::FrictionCone { mu: 0.6 })
                .ok_or(EpisodeError::NoSurface(link))?;
            kin.update(model, &q);
            let direction = kin.link_pose(link).rotation.inverse() * touch.force;
            let peak = 10.0 + 110.0 * sim.uniform();
            let ramp = 0.05 + 0.25 * sim.uniform();
            SpringContact::pressing(
                link,
                touch.point_local,
                direction,
                stiffness,
                peak,
                active,
                ramp,
            )
        }
        Approach::Collision => {
            let (point, normal) = obstacle_in_path(&mut sim, &mut kin, model, link, &q, &v)
                .ok_or(EpisodeError::NoSurface(link))?;
            SpringContact::obstacle(link, point, normal, stiffness, active)
        }
    };
    let mut arm = ArmSimulator::new(
        model,
        options.impedance.clone(),
        &trajectory.center,
        options.period,
        SUBSTEPS,
    )
    .with_noise(options.noise.clone(), seed ^ 0x5eed);
    arm.add_contact(contact);
    let mut observer = match options.sensing {
        TorqueSensing::Observer { gain } => Some(MomentumObserver::new(
            model,
            &vec![gain; n],
            options.period,
        )?),
        TorqueSensing::Sensors => None,
    };
    let mut sensors = Simulator::new(model, seed ^ 0x7e57);
    let mut sensed = vec![0.0; n];
    let mut window = OnsetWindow::new(&options.thresholds, options.window)?;
    let mut first = None;
    let mut peak_force: f64 = 0.0;
    let steps = ((start + LONGEST_WAIT) / options.period).ceil() as usize;
    for step in 0..steps {
        let t = step as f64 * options.period;
        let (q, v) = trajectory.at(t);
        let sample = arm.step(&q, &v)?;
        let tau = match observer.as_mut() {
            Some(observer) => {
                observer.update(&sample.q_measured, &sample.v_measured, &sample.tau_measured)?
            }
            None => {
                sensed.copy_from_slice(&sample.tau_external);
                sensors.add_noise(&mut sensed, &options.noise.torque);
                &sensed
            }
        };
        if sample.time < start {
            continue;
        }
        let was_empty = window.samples().is_empty();
        let complete = window.push(tau);
        if was_empty && !window.samples().is_empty() {
            first = Some(sample.time);
            peak_force = 0.0;
        }
        if !window.samples().is_empty() {
            let force = sample
                .contacts
                .iter()
                .map(|(_, _, f)| f.norm())
                .sum::<f64>();
            peak_force = peak_force.max(force);
        }
        if complete {
            return Ok(Some(LabeledWindow {
                nature,
                approach,
                link,
                stiffness,
                delay: first.map_or(0.0, |t| t - start),
                peak_force,
                torques: window.samples().to_vec(),
            }));
        }
    }
    Ok(None)
}

/// Episodes `seeds` on all cores, in seed order.
pub fn simulate_episodes(
    model: &RobotModel,
    options: &EpisodeOptions,
    seeds: std::ops::Range<u64>,
) -> Vec<Result<Option<LabeledWindow>, EpisodeError>> {
    seeds
        .into_par_iter()
        .map(|seed| simulate_episode(model, options, seed))
        .collect()
}

/// The network's verdicts on simulated episodes against their labels.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SoftHardEvaluation {
    /// Per classified episode: its window's labels and the verdict.
    pub verdicts: Vec<Verdict>,
    /// Episodes whose contact was never felt.
    pub undetected: usize,
}

/// The classifier's verdict on one episode's window, with the episode's labels.
#[derive(Clone, Debug, PartialEq)]
pub struct Verdict {
    /// The episode's label.
    pub truth: Nature,
    /// The class of `probability_hard` ([`nature_of`]).
    pub predicted: Nature,
    /// The network's P(Hard | window).
    pub probability_hard: f64,
    /// How the episode's contact came about.
    pub approach: Approach,
    /// Link index k of the contact, 1..=n.
    pub link: usize,
    /// Time the network took on this window \[s\].
    pub inference: f64,
}

impl SoftHardEvaluation {
    /// Counts `[truth][predicted]` (0 soft, 1 hard) of the verdicts that `keep` accepts.
    pub fn confusion(&self, keep: impl Fn(&Verdict) -> bool) -> [[usize; 2]; 2] {
        let index = |n: Nature| (n == Nature::Hard) as usize;
        let mut counts = [[0; 2]; 2];
        for v in self.verdicts.iter().filter(|v| keep(v)) {
            counts[index(v.truth)][index(v.predicted)] += 1;
        }
        counts
    }
}

/// Fraction of a confusion matrix on its diagonal (NaN when empty).
pub fn accuracy(confusion: &[[usize; 2]; 2]) -> f64 {
    let total: usize = confusion.iter().flatten().sum();
    (confusion[0][0] + confusion[1][1]) as f64 / total as f64
}

/// Runs `network` on the windows of episodes `seeds` (simulated on all cores).
pub fn evaluate_soft_hard(
    model: &RobotModel,
    network: &NatureNetwork,
    options: &EpisodeOptions,
    seeds: std::ops::Range<u64>,
) -> Result<SoftHardEvaluation, EpisodeError> {
    let mut evaluation = SoftHardEvaluation::default();
    let mut workspace = NatureWorkspace::default();
    for episode in simulate_episodes(model, options, seeds) {
        let Some(window) = episode? else {
            evaluation.undetected += 1;
            continue;
        };
        let clock = std::time::Instant::now();
        let p = network.probability_hard(&window.torques, &mut workspace)?;
        let inference = clock.elapsed().as_secs_f64();
        evaluation.verdicts.push(Verdict {
            truth: window.nature,
            predicted: nature_of(p),
            probability_hard: p,
            approach: window.approach,
            link: window.link,
            inference,
        });
    }
    Ok(evaluation)
}
