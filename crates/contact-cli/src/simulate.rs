//! `contactid simulate`: a log as a torque-sensing arm would record it — joint states and external joint
//! torques (the sensors' noise, `--torque-sigma`: Table 4.8 for the iiwa) at a fixed rate while the arm
//! moves, with contact episodes and their truth.
//!
//! The arm follows q(t) = q₀ + a ⊙ sin(2π f t + φ) (amplitudes ≤ 0.25 rad, 0.05–0.2 Hz, inside the joint
//! limits), or holds q₀ (`still`). A contact's magnitude ramps up and down over 0.1 s; τ_ext = Σ J_k(q, p)ᵀ F
//! over the active contacts (1.11). It is one of three kinds: a *grasp* holds a point fixed on its link and
//! a force fixed in the link frame; a *push* holds its point and pushes along a direction fixed in the world
//! from its onset, turned onto the friction cone's boundary (μ = 0.6) where the link turns it out (the hand
//! slides its push rather than pull); a *slide* moves its point across the link surface at 1–3 cm/s along a
//! direction fixed on the surface, its force fixed in the link frame and kept in the cone of the surface it
//! passes. Scenarios: `random` — episodes of 0.5–3 s on links 3–7 of 20–120 N, 1–3 s apart, each of the
//! three kinds with equal chance; `push`, `grasp`, `slide` — the same episodes all of one kind; `track` — one
//! grasp on link 6 for the whole log; `singular-crossing` — one contact on link 5 while q4 swings from 0.4 rad through the
//! singular q4 = 0 to −0.4 rad and back (one period over the log) and the other joints stay put (§4.4: the
//! case history must carry through); `multi` — the episodes of `random`, each joined a third of the way in
//! by a second contact on another link that lasts to its end (§4.5.2: contacts appear one after another).
//!
//! With `dynamics` the arm runs in closed loop instead ([`ArmSimulator`]): a joint impedance controller tracks
//! the trajectory, the episodes are spring–damper contacts (soft or hard) and the rigid-body dynamics move
//! the arm; `/joint_states` then carries what the robot measures — noisy positions, velocities and the motor
//! torque in `effort` — for the momentum observer.
//!
//! Channels: `/joint_states` and `/external_torque` as `sensor_msgs/msg/JointState` in CDR (positions and
//! velocities; τ_ext with the sensors' noise in `effort`), `/contact/truth` as JSON (time, active, contacts:
//! link, point, force) with a JSON schema. The file is written next to its destination and renamed when
//! complete ([`McapOutput`]).

use std::collections::BTreeMap;
use std::path::Path;

use contact_core::arm_simulation::{
    ArmSimulator, Impedance, MeasurementNoise, SineTrajectory, SpringContact, obstacle_in_path,
};
use contact_core::friction::turn_into_friction_cone;
use contact_core::interaction_episodes::HARD_STIFFNESS;
use contact_core::sim::{ForceDirection, Simulator};
use contact_core::{Kinematics, RobotModel};
use indicatif::ProgressBar;
use nalgebra::{Point3, Vector3};

use contact_logs::mcap_output::McapOutput;
use contact_logs::ros_messages::{self, Header, JointState, Time};

use crate::error::Error;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Scenario {
    Random,
    Push,
    Grasp,
    Slide,
    Track,
    SingularCrossing,
    Multi,
}

pub struct Options {
    /// `--torque-sigma` as given (see [`torque_sigma`](contact_logs::robot_files::torque_sigma)).
    pub torque_sigma: Vec<f64>,
    pub scenario: Scenario,
    pub duration: f64,
    pub rate: f64,
    pub seed: u64,
    /// Links the `random` and `multi` episodes touch.
    pub links: Vec<usize>,
    /// The arm in closed loop (impedance control, spring–damper contacts, [`ArmSimulator`]) logging raw
    /// joint measurements, instead of the kinematic trajectory with external torques.
    pub dynamics: bool,
    /// Under `dynamics`, hard contacts are obstacles the arm runs into rather than imposed indentations.
    pub obstacles: bool,
    /// The arm holds its pose q₀.
    pub still: bool,
    /// Friction coefficient μ of the cone the simulated forces stay in.
    pub friction: f64,
    /// Replace a partial file left by a killed run (the output itself is checked before the run).
    pub force: bool,
}

/// The JSON schema of `/contact/truth` messages.
const TRUTH_SCHEMA: &str = r#"{"type":"object","title":"contactid.Truth","properties":{"time":{"type":"number","description":"s"},"active":{"type":"boolean"},"contacts":{"type":"array","items":{"type":"object","properties":{"link":{"type":"integer","description":"1-based link index k"},"point":{"type":"array","items":{"type":"number"},"description":"base frame, m"},"force":{"type":"array","items":{"type":"number"},"description":"base frame, N"},"stiffness":{"type":"number","description":"N/m, closed-loop logs only"}},"required":["link","point","force"]}}},"required":["time","active","contacts"]}"#;

/// How an episode's point and force move (kinematic logs; under `--dynamics` a contact is a spring pushing
/// along a direction fixed in the world).
#[derive(Clone, Debug, PartialEq)]
enum Kind {
    /// Point and force fixed in the link frame.
    Grasp,
    /// Point fixed on the link, force direction fixed in the world (set at the onset).
    Push { direction: Vector3<f64> },
    /// The point's path on the link surface, a sample every [`SLIDE_STEP`] seconds from the onset (link
    /// frame, with the face under it); the force fixed in the link frame.
    Slide { path: Vec<(usize, Point3<f64>)> },
}

/// One contact episode on link k, active over [start, end) seconds: its point, force direction (link frame,
/// at the onset) and kind; as a spring–damper contact of `stiffness` \[N/m\] under `--dynamics`.
struct Episode {
    link: usize,
    face: usize,
    kind: Kind,
    point_local: Point3<f64>,
    direction_local: Vector3<f64>,
    peak: f64,
    start: f64,
    end: f64,
    stiffness: f64,
    /// Under `--dynamics --obstacles`, a hard contact is an obstacle in the path of the link point.
    obstacle: bool,
    /// Friction coefficient of the cone the force stays in.
    friction: f64,
}

impl Episode {
    fn spring(&self) -> SpringContact {
        let active = (self.start, self.end);
        if self.obstacle {
            let (link, point, normal) = (self.link, self.point_local, self.direction_local);
            SpringContact::obstacle(link, point, normal, self.stiffness, active)
        } else {
            let (point, direction) = (self.point_local, self.direction_local);
            SpringContact::pressing(
                self.link,
                point,
                direction,
                self.stiffness,
                self.peak,
                active,
                RAMP,
            )
        }
    }

    /// The force magnitude at t: 0 outside the episode, ramped over `RAMP` seconds at both ends.
    fn magnitude(&self, t: f64) -> f64 {
        if t < self.start || t >= self.end {
            return 0.0;
        }
        let edge = ((t - self.start).min(self.end - t) / RAMP).min(1.0);
        self.peak * (0.5 - 0.5 * (std::f64::consts::PI * edge).cos())
    }

    /// The true contact at t: point and force in the world, at the configuration `kin` holds.
    fn contact_at(&self, model: &RobotModel, kin: &Kinematics, t: f64) -> TrueContact {
        let pose = kin.link_pose(self.link);
        let (face, point) = match &self.kind {
            Kind::Slide { path } if !path.is_empty() => {
                // Linear between the path's points: a chord of at most 0.3 mm, inside the mesh by microns.
                let x = ((t - self.start) / SLIDE_STEP).max(0.0);
                let i = (x.floor() as usize).min(path.len() - 1);
                let (face, a) = path[i];
                let b = path.get(i + 1).map_or(a, |p| p.1);
                (face, a + (b - a) * (x - i as f64).min(1.0))
            }
            _ => (self.face, self.point_local),
        };
        let normal = model
            .surface(self.link)
            .map_or(Vector3::z(), |s| s.normal(face));
        let direction = match &self.kind {
            Kind::Push { direction } => *direction,
            Kind::Grasp | Kind::Slide { .. } => pose.rotation * self.direction_local,
        };
        let inward = -(pose.rotation * normal);
        let force = turn_into_friction_cone(&inward, &direction, self.friction) * self.magnitude(t);
        (self.link, pose * point, force)
    }
}

/// Rise and fall time of a contact \[s\].
const RAMP: f64 = 0.1;
/// Friction coefficient of the cone the simulated forces stay in, unless `--friction` says otherwise.
pub const FRICTION: f64 = 0.6;
/// Time between the points of a slide's path \[s\] (the point moves at most 0.3 mm between them).
const SLIDE_STEP: f64 = 0.01;

/// Sensor noise of the closed-loop arm: encoder positions, velocities, and Table 4.8 on the torques.
const POSITION_NOISE: f64 = 1e-6;
const VELOCITY_NOISE: f64 = 1e-3;

/// Integration substeps per control period of the closed-loop arm (stiff contacts need them).
const SUBSTEPS: usize = 10;

/// Progress is reported in steps of this many samples.
const PROGRESS_STEP: usize = 1000;

/// Writes the simulated log to `out`; returns the number of samples.
pub fn run(
    model: &RobotModel,
    options: &Options,
    out: &Path,
    progress: &ProgressBar,
) -> Result<usize, Error> {
    if !(options.duration > 0.0 && options.rate > 0.0 && (options.duration * options.rate) < 1e9) {
        return Err(Error::SampleCount {
            duration: options.duration,
            rate: options.rate,
        });
    }
    let sigma = contact_logs::robot_files::torque_sigma(model, &options.torque_sigma)?;
    if options.dynamics && model.n_joints() != Impedance::iiwa().stiffness.len() {
        return Err(Error::DynamicsNeedsIiwa {
            joints: model.n_joints(),
        });
    }
    let n = model.n_joints();
    if options.links.is_empty() || options.links.iter().any(|&k| !(1..=n).contains(&k)) {
        return Err(Error::Links { joints: n });
    }
    if !(options.friction.is_finite() && options.friction >= 0.0) {
        return Err(Error::Friction(options.friction));
    }
    if options.scenario == Scenario::Multi && options.links.len() < 2 {
        return Err(Error::MultiNeedsLinks);
    }
    let mut sim = Simulator::new(model, options.seed);
    let mut kin = Kinematics::new(model);
    let trajectory = trajectory(model, options, &mut sim);
    let q0 = &trajectory.center;
    let mut episodes = episodes(model, options, &mut sim, &mut kin, q0);
    set_kinds(
        model,
        options,
        &mut sim,
        &mut kin,
        &trajectory,
        &mut episodes,
    );
    let desired = |t: f64| trajectory.at(t);
    if options.dynamics && options.obstacles {
        for episode in episodes
            .iter_mut()
            .filter(|e| e.stiffness >= HARD_STIFFNESS)
        {
            let (q, v) = desired(episode.start);
            if let Some((point, normal)) =
                obstacle_in_path(&mut sim, &mut kin, model, episode.link, &q, &v)
            {
                episode.point_local = point;
                episode.direction_local = normal;
                episode.obstacle = true;
            }
        }
    }
    let names: Vec<String> = model.joints().iter().map(|j| j.name.clone()).collect();
    let samples = (options.duration * options.rate).round() as usize;
    progress.inc_length(samples as u64);

    let mut log = McapOutput::create(out, options.force, false)?;
    let state_schema = log.schema(
        ros_messages::JOINT_STATE,
        "ros2msg",
        ros_messages::JOINT_STATE_TEXT.as_bytes(),
    )?;
    let truth_schema = log.schema("contactid.Truth", "jsonschema", TRUTH_SCHEMA.as_bytes())?;
    let none = BTreeMap::new();
    let states = log.channel(state_schema, "/joint_states", "cdr", &none)?;
    let torques = log.channel(state_schema, "/external_torque", "cdr", &none)?;
    let truth = log.channel(truth_schema, "/contact/truth", "json", &none)?;
    let mut arm = options.dynamics.then(|| {
        let sensors = MeasurementNoise {
            position: POSITION_NOISE,
            velocity: VELOCITY_NOISE,
            torque: sigma.clone(),
        };
        let period = 1.0 / options.rate;
        let mut arm = ArmSimulator::new(model, Impedance::iiwa(), q0, period, SUBSTEPS)
            .with_noise(sensors, options.seed ^ 0x5eed);
        for episode in &episodes {
            arm.add_contact(episode.spring());
        }
        arm
    });

    let (mut tau, mut one) = (vec![0.0; n], vec![0.0; n]);
    for i in 0..samples {
        let t = i as f64 / options.rate;
        let (q, v) = desired(t);
        let header = |t: f64| Header {
            stamp: Time::from_nanos((t * 1e9).round() as u64),
            frame_id: String::new(),
        };
        // (time of the sample, joint state, external torques, true contacts)
        let (time, joint_states, external, contacts) = match arm.as_mut() {
            None => {
                kin.update(model, &q);
                let contacts: Vec<TrueContact> = episodes
                    .iter()
                    .filter(|e| e.magnitude(t) > 0.0)
                    .map(|e| e.contact_at(model, &kin, t))
                    .collect();
                tau.iter_mut().for_each(|x| *x = 0.0);
                for (k, point, force) in &contacts {
                    kin.joint_torques(*k, point, force, &mut one);
                    tau.iter_mut().zip(&one).for_each(|(t, o)| *t += o);
                }
                sim.add_noise(&mut tau, &sigma);
                let joint_states = JointState {
                    header: header(t),
                    name: names.clone(),
                    position: q,
                    velocity: v,
                    effort: Vec::new(),
                };
                let external = JointState {
                    header: header(t),
                    name: names.clone(),
                    position: Vec::new(),
                    velocity: Vec::new(),
                    effort: tau.clone(),
                };
                (t, joint_states, external, contacts)
            }
            Some(arm) => {
                // The state at the end of the control period that starts at t.
                let sample = arm.step(&q, &v).map_err(Error::ArmSimulation)?;
                let joint_states = JointState {
                    header: header(sample.time),
                    name: names.clone(),
                    position: sample.q_measured,
                    velocity: sample.v_measured,
                    effort: sample.tau_measured,
                };
                // What a torque-sensing arm would report besides: the true τ_ext with the sensors' noise.
                let mut tau_ext = sample.tau_external;
                sim.add_noise(&mut tau_ext, &sigma);
                let external = JointState {
                    header: header(sample.time),
                    name: names.clone(),
                    position: Vec::new(),
                    velocity: Vec::new(),
                    effort: tau_ext,
                };
                (sample.time, joint_states, external, sample.contacts)
            }
        };
        // Under --dynamics each contact is the episode of its link active now.
        let stiffness: Vec<Option<f64>> = contacts
            .iter()
            .map(|(k, ..)| {
                let active = |e: &&Episode| e.link == *k && e.start <= time && time < e.end;
                options
                    .dynamics
                    .then(|| episodes.iter().find(active).map(|e| e.stiffness))
                    .flatten()
            })
            .collect();
        let nanos = (time * 1e9).round() as u64;
        for (channel, data) in [
            (states, ros_messages::encode_cdr(&joint_states)),
            (torques, ros_messages::encode_cdr(&external)),
            (truth, truth_json(time, &contacts, &stiffness).into_bytes()),
        ] {
            log.write(channel, i as u32, nanos, &data)?;
        }
        if (i + 1) % PROGRESS_STEP == 0 || i + 1 == samples {
            progress.inc(((i % PROGRESS_STEP) + 1) as u64);
        }
    }
    log.finish()?;
    Ok(samples)
}

/// The arm's trajectory: its swing inside the limits, or for `singular-crossing` q4 alone.
fn trajectory(model: &RobotModel, options: &Options, sim: &mut Simulator<'_>) -> SineTrajectory {
    if options.scenario != Scenario::SingularCrossing {
        let mut swing = SineTrajectory::random(sim, 0.25, (0.05, 0.2));
        if options.still {
            swing.amplitude.fill(0.0);
        }
        return swing;
    }
    let mut center = sim.random_configuration(0.3);
    let n = model.n_joints();
    center[3] = 0.0;
    let mut amplitude = vec![0.0; n];
    amplitude[3] = 0.4;
    let mut frequency = vec![0.0; n];
    frequency[3] = 1.0 / options.duration;
    // Starting at q4 = 0.4 rad: the contact is identified before the first crossing.
    let mut phase = vec![0.0; n];
    phase[3] = std::f64::consts::FRAC_PI_2;
    SineTrajectory {
        center,
        amplitude,
        frequency,
        phase,
    }
}

/// The contact episodes of the scenario, each on a surface point drawn at the pose q₀.
fn episodes(
    model: &RobotModel,
    options: &Options,
    sim: &mut Simulator<'_>,
    kin: &mut Kinematics,
    q0: &[f64],
) -> Vec<Episode> {
    kin.update(model, q0);
    let draw = |sim: &mut Simulator<'_>, link: usize, peak: f64, start: f64, end: f64| {
        let mu = options.friction;
        let contact = sim.contact(q0, link, 1.0, ForceDirection::FrictionCone { mu })?;
        let pose = kin.link_pose(link);
        // Soft (human-like, 1–10 kN/m) and hard (100–300 kN/m) contacts alike; drawn only for the
        // closed-loop arm, so that kinematic logs stay what they were for a seed.
        let stiffness = if !options.dynamics {
            0.0
        } else if sim.uniform() < 0.5 {
            1e3 + 9e3 * sim.uniform()
        } else {
            HARD_STIFFNESS + 2e5 * sim.uniform()
        };
        Some(Episode {
            link,
            face: contact.face,
            kind: Kind::Grasp,
            point_local: contact.point_local,
            direction_local: pose.rotation.inverse() * contact.force,
            peak,
            start,
            end,
            stiffness,
            obstacle: false,
            friction: options.friction,
        })
    };
    match options.scenario {
        Scenario::Track => draw(sim, 6, 60.0, 0.0, f64::INFINITY).into_iter().collect(),
        Scenario::SingularCrossing => draw(sim, 5, 60.0, 0.0, f64::INFINITY).into_iter().collect(),
        Scenario::Random | Scenario::Push | Scenario::Grasp | Scenario::Slide | Scenario::Multi => {
            let mut out = Vec::new();
            let mut t = 0.5 + sim.uniform();
            let links = &options.links;
            let pick = |sim: &mut Simulator<'_>, count: usize| {
                (sim.uniform() * count as f64) as usize % count
            };
            while t < options.duration {
                let length = 0.5 + 2.5 * sim.uniform();
                let first = pick(sim, links.len());
                let peak = 20.0 + 100.0 * sim.uniform();
                out.extend(draw(sim, links[first], peak, t, t + length));
                if options.scenario == Scenario::Multi {
                    // Any other link of the list.
                    let second = links[(first + 1 + pick(sim, links.len() - 1)) % links.len()];
                    let peak = 20.0 + 100.0 * sim.uniform();
                    out.extend(draw(sim, second, peak, t + length / 3.0, t + length));
                }
                t += length + 1.0 + 2.0 * sim.uniform();
            }
            out
        }
    }
}

/// The episodes' kinds: for `random` one of grasp, push and slide with equal chance each (drawn only for the
/// kinematic log, so that closed-loop logs stay what they were for a seed), for `push`, `grasp` and `slide`
/// that one; a push's world direction and a slide's path are set at the episode's onset on `trajectory`.
fn set_kinds(
    model: &RobotModel,
    options: &Options,
    sim: &mut Simulator<'_>,
    kin: &mut Kinematics,
    trajectory: &SineTrajectory,
    episodes: &mut [Episode],
) {
    if options.dynamics {
        return;
    }
    for episode in episodes.iter_mut() {
        let kind = match options.scenario {
            Scenario::Random => [Scenario::Push, Scenario::Grasp, Scenario::Slide]
                [(sim.uniform() * 3.0) as usize % 3],
            Scenario::Push | Scenario::Slide => options.scenario,
            _ => continue,
        };
        let (q, _) = trajectory.at(episode.start.max(0.0));
        kin.update(model, &q);
        let rotation = kin.link_pose(episode.link).rotation;
        episode.kind = match kind {
            Scenario::Push => Kind::Push {
                direction: rotation * episode.direction_local,
            },
            Scenario::Slide => {
                let speed = 0.01 + 0.02 * sim.uniform();
                let heading = sim.uniform() * std::f64::consts::TAU;
                Kind::Slide {
                    path: slide_path(model, episode, speed, heading),
                }
            }
            _ => Kind::Grasp,
        };
    }
}

/// A slide's path from the episode's point: steps of `speed` · [`SLIDE_STEP`] along a heading that starts at
/// the angle `heading` in the start face's plane and follows the surface (projected onto each face it
/// crosses), each step put back on the surface.
fn slide_path(
    model: &RobotModel,
    episode: &Episode,
    speed: f64,
    heading: f64,
) -> Vec<(usize, Point3<f64>)> {
    let Some(surface) = model.surface(episode.link) else {
        return Vec::new();
    };
    let steps = ((episode.end - episode.start) / SLIDE_STEP).ceil().min(1e6) as usize + 1;
    let (mut face, mut point) = (episode.face, episode.point_local);
    let normal = surface.normal(face);
    let across = normal
        .cross(&Vector3::x())
        .try_normalize(1e-6)
        .unwrap_or_else(|| normal.cross(&Vector3::y()).normalize());
    let mut direction = across * heading.cos() + normal.cross(&across) * heading.sin();
    let mut path = Vec::with_capacity(steps);
    for _ in 0..steps {
        path.push((face, point));
        let normal = surface.normal(face);
        direction = (direction - normal * normal.dot(&direction))
            .try_normalize(1e-9)
            .unwrap_or(direction);
        (face, point) = surface.walk_to_nearest(face, &(point + direction * speed * SLIDE_STEP));
    }
    path
}

/// A contact active at one sample: link, point and force in the base frame.
type TrueContact = (usize, Point3<f64>, Vector3<f64>);

/// The `/contact/truth` record at t, with each contact's stiffness where the arm ran in closed loop (the
/// label a Soft/Hard classifier learns from).
fn truth_json(t: f64, contacts: &[TrueContact], stiffness: &[Option<f64>]) -> String {
    let listed: Vec<String> = contacts
        .iter()
        .zip(stiffness.iter().chain(std::iter::repeat(&None)))
        .map(|((k, p, f), stiffness)| {
            let stiffness = stiffness.map_or(String::new(), |s| format!(r#","stiffness":{s}"#));
            format!(
                r#"{{"link":{k},"point":[{},{},{}],"force":[{},{},{}]{stiffness}}}"#,
                p.x, p.y, p.z, f.x, f.y, f.z
            )
        })
        .collect();
    format!(
        r#"{{"time":{t},"active":{},"contacts":[{}]}}"#,
        !contacts.is_empty(),
        listed.join(",")
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use contact_core::IIWA_TORQUE_SIGMA;
    use contact_logs::mcap_file::summarize;
    use contact_logs::test_support::{iiwa_2k, messages, scratch};

    #[test]
    fn the_singular_crossing_swings_q4_through_zero_and_back() {
        let model = iiwa_2k();
        let dir = scratch("crossing");
        let out = dir.join("crossing.mcap");
        let options = Options {
            torque_sigma: Vec::new(),
            scenario: Scenario::SingularCrossing,
            duration: 4.0,
            rate: 100.0,
            seed: 2,
            links: vec![3, 4, 5, 6, 7],
            dynamics: false,
            obstacles: false,
            still: false,
            friction: FRICTION,
            force: false,
        };
        run(&model, &options, &out, &ProgressBar::hidden()).unwrap();
        let all = messages(&std::fs::read(&out).unwrap());
        let q: Vec<Vec<f64>> = all["/joint_states"]
            .iter()
            .map(|m| ros_messages::decode("cdr", m).unwrap().position)
            .collect();
        let crossings = q
            .windows(2)
            .filter(|w| w[0][3].signum() != w[1][3].signum())
            .count();
        assert_eq!(crossings, 2);
        assert!((q[0][3] - 0.4).abs() < 1e-12);
        for j in [0, 1, 2, 4, 5, 6] {
            assert!(
                q.iter().all(|row| row[j] == q[0][j]),
                "joint {} moves",
                j + 1
            );
        }
        // In contact on link 5 throughout, once the force has ramped up from zero at t = 0.
        let links: Vec<Option<u64>> = all["/contact/truth"]
            .iter()
            .map(|m| {
                serde_json::from_slice::<serde_json::Value>(m).unwrap()["contacts"][0]["link"]
                    .as_u64()
            })
            .collect();
        assert_eq!(links[0], None);
        assert!(links[1..].iter().all(|&k| k == Some(5)));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// `--friction` bounds the angle of every simulated force to the surface's inward normal by atan μ, and
    /// a wider cone lets the forces lean further.
    #[test]
    fn the_simulated_forces_stay_in_the_friction_cone_given() {
        let model = iiwa_2k();
        let dir = scratch("friction");
        let out = dir.join("sim.mcap");
        let mut kin = Kinematics::new(&model);
        let mut widest = Vec::new();
        // Pushes and grasps hold their face, whose normal the closest point gives back (a slide's point
        // moves across faces between the points of its path).
        for (friction, scenario) in [
            (0.1, Scenario::Push),
            (0.1, Scenario::Grasp),
            (1.0, Scenario::Push),
        ] {
            let options = Options {
                torque_sigma: Vec::new(),
                scenario,
                duration: 20.0,
                rate: 50.0,
                seed: 3,
                links: vec![3, 4, 5, 6, 7],
                dynamics: false,
                obstacles: false,
                still: false,
                friction,
                force: true,
            };
            run(&model, &options, &out, &ProgressBar::hidden()).unwrap();
            let all = messages(&std::fs::read(&out).unwrap());
            let mut largest: f64 = 0.0;
            for (state, truth) in all["/joint_states"].iter().zip(&all["/contact/truth"]) {
                kin.update(
                    &model,
                    &ros_messages::decode("cdr", state).unwrap().position,
                );
                let truth: serde_json::Value = serde_json::from_slice(truth).unwrap();
                for contact in truth["contacts"].as_array().unwrap() {
                    let link = contact["link"].as_u64().unwrap() as usize;
                    let xyz = |key: &str| {
                        let v: Vec<f64> = serde_json::from_value(contact[key].clone()).unwrap();
                        Vector3::new(v[0], v[1], v[2])
                    };
                    let (point, force) = (xyz("point"), xyz("force"));
                    let pose = kin.link_pose(link);
                    let surface = model.surface(link).unwrap();
                    let (face, _, _) =
                        surface.closest_point(&(pose.inverse() * Point3::from(point)));
                    let inward = -(pose.rotation * surface.normal(face));
                    let angle = force.angle(&inward);
                    assert!(angle <= friction.atan() + 1e-6, "μ {friction}: {angle} rad");
                    largest = largest.max(angle);
                }
            }
            widest.push(largest);
        }
        assert!(widest[2] > 0.1_f64.atan() + 0.05, "{widest:?}");
        let refused = Options {
            torque_sigma: Vec::new(),
            scenario: Scenario::Random,
            duration: 1.0,
            rate: 50.0,
            seed: 3,
            links: vec![5],
            dynamics: false,
            obstacles: false,
            still: false,
            friction: -0.5,
            force: true,
        };
        let error = run(&model, &refused, &out, &ProgressBar::hidden()).unwrap_err();
        assert!(matches!(error, Error::Friction(-0.5)), "{error}");
        assert!(error.to_string().contains("--friction is -0.5"), "{error}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_log_holds_the_torques_of_its_truth() {
        let model = iiwa_2k();
        let dir = scratch("sim");
        // The closed-loop arm too: its /external_torque is the true τ_ext of the contacts that push on it.
        for (scenario, most, dynamics, obstacles) in [
            (Scenario::Grasp, 1, false, false),
            (Scenario::Push, 1, false, false),
            (Scenario::Slide, 1, false, false),
            (Scenario::Random, 1, false, false),
            (Scenario::Multi, 2, false, false),
            (Scenario::Random, 1, true, false),
            (Scenario::Random, 1, true, true),
        ] {
            let out = dir.join("sim.mcap");
            let options = Options {
                torque_sigma: Vec::new(),
                scenario,
                duration: 6.0,
                rate: 200.0,
                seed: 5,
                links: vec![3, 4, 5, 6, 7],
                dynamics,
                obstacles,
                still: false,
                friction: FRICTION,
                force: false,
            };
            let progress = ProgressBar::hidden();
            assert_eq!(run(&model, &options, &out, &progress).unwrap(), 1200);
            assert_eq!(progress.position(), 1200);
            assert!(!out.with_extension("mcap.partial").exists());
            let bytes = std::fs::read(&out).unwrap();
            let (summary, error) = summarize(&bytes);
            assert!(error.is_none());
            assert_eq!(summary.messages, 3 * 1200);
            let all = messages(&bytes);
            let mut kin = Kinematics::new(&model);
            let (mut active, mut simultaneous) = (0, 0);
            // The last contact point seen on each link, in the link frame (seen through the encoder
            // noise of the closed-loop arm's positions, 1e-6 rad, it wanders by micrometres).
            let still = if dynamics { 1e-4 } else { 1e-9 };
            let mut local_points: BTreeMap<usize, Point3<f64>> = BTreeMap::new();
            let mut slide_speeds = Vec::new();
            let samples = all["/joint_states"]
                .iter()
                .zip(&all["/external_torque"])
                .zip(&all["/contact/truth"]);
            for (i, ((state, torque), truth)) in samples.enumerate() {
                let state = ros_messages::decode("cdr", state).unwrap();
                let torque = ros_messages::decode("cdr", torque).unwrap();
                let truth: serde_json::Value = serde_json::from_slice(truth).unwrap();
                assert_eq!(state.header, torque.header);
                assert_eq!(state.name.len(), 7);
                // Raw measurements under --dynamics: velocities and the motor torques (gravity at least).
                assert_eq!(state.effort.len(), if dynamics { 7 } else { 0 });
                assert!(!dynamics || state.effort.iter().any(|t| t.abs() > 1.0));
                kin.update(&model, &state.position);
                let contacts = truth["contacts"].as_array().unwrap();
                assert_eq!(truth["active"].as_bool().unwrap(), !contacts.is_empty());
                assert!(
                    contacts.len() <= most,
                    "{scenario:?}: {} contacts",
                    contacts.len()
                );
                active += usize::from(!contacts.is_empty());
                simultaneous = simultaneous.max(contacts.len());
                let (mut expected, mut one) = ([0.0; 7], [0.0; 7]);
                for contact in contacts {
                    let v = |key: &str| {
                        let a = contact[key].as_array().unwrap();
                        Vector3::new(
                            a[0].as_f64().unwrap(),
                            a[1].as_f64().unwrap(),
                            a[2].as_f64().unwrap(),
                        )
                    };
                    let k = contact["link"].as_u64().unwrap() as usize;
                    // The closed-loop log labels each contact soft (1–10 kN/m) or hard (100–300 kN/m).
                    match (dynamics, contact["stiffness"].as_f64()) {
                        (true, Some(s)) => {
                            assert!((1e3..=1e4).contains(&s) || (1e5..=3e5).contains(&s), "{s}")
                        }
                        (false, None) => {}
                        other => panic!("stiffness {other:?}"),
                    }
                    let point = Point3::from(v("point"));
                    kin.joint_torques(k, &point, &v("force"), &mut one);
                    expected.iter_mut().zip(&one).for_each(|(e, o)| *e += o);
                    // Within an episode the contact point stays where it is on its link — a slide's
                    // moves at up to 3 cm/s (5 ms between samples here), slower only where it meets the
                    // edge of the touchable surface — and a new episode on the link starts elsewhere.
                    let local = kin.link_pose(k).inverse_transform_point(&point);
                    if let Some(last) = local_points.insert(k, local) {
                        let moved = (last - local).norm();
                        let speed = moved * 200.0;
                        match scenario {
                            Scenario::Slide if moved <= 1e-3 => {
                                assert!(speed <= 0.0305, "a slide at {speed} m/s on link {k}");
                                slide_speeds.push(speed);
                            }
                            Scenario::Slide => {}
                            Scenario::Random => {}
                            _ => assert!(
                                !(still..=1e-3).contains(&moved),
                                "a point that drifts on link {k}"
                            ),
                        }
                    }
                }
                for j in 0..7 {
                    let off = (torque.effort[j] - expected[j]).abs();
                    assert!(
                        off < 6.0 * IIWA_TORQUE_SIGMA[j],
                        "{scenario:?} sample {i} joint {j}: {off}"
                    );
                }
            }
            assert!(active > 100 && active < 1100, "{active} samples in contact");
            if scenario == Scenario::Slide {
                slide_speeds.sort_by(f64::total_cmp);
                let median = slide_speeds[slide_speeds.len() / 2];
                assert!(
                    (0.0095..=0.0305).contains(&median),
                    "slides at {median} m/s"
                );
            }
            assert_eq!(simultaneous, most, "{scenario:?}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
