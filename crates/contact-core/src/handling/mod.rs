//! Interaction handling (thesis chapter 5): each control step, the contact estimate and what the program
//! knows are turned into the interaction's classes (Fig. 5.2), the behaviour state machine (Fig. 5.1,
//! [`StateMachine`]) takes at most one transition, and the state's [`Reaction`] tells the controller what to
//! do. Deterministic and allocation-free per step.
//!
//! A contact begins after [`HandlerConfig::min_contact`] of detection and ends after
//! [`HandlerConfig::release_after`] without. Classes: Short/Long by the contact's duration against
//! [`HandlerConfig::long_after`]; Tool/Link by the selected contact's link ([`HandlerConfig::tool_link`]
//! and beyond are the tool); Intentional/Accidental from the program segment ([`Context::intent`]);
//! Soft/Hard from [`Context::nature`] — the verdict of [`NatureClassifier`] (the network of
//! [`nature`] on the first W samples of the contact's joint torques) or of whatever else the caller trusts.
//!
//! [`HandlerSession`] ([`session`]) runs the handler over a stream of samples as a controller or a log
//! replay does: the nature from the classifier or as given, and an operator who clears emergency stops.

pub mod classes;
pub mod machine;
pub mod nature;
pub mod session;

use nalgebra::Point3;

pub use classes::{
    Duration, HARD_STIFFNESS, Intent, Location, Nature, UnknownClass, nature_of_stiffness,
};
pub use machine::{Classes, MachineError, Mode, StateMachine, Transition, Trigger};
pub use nature::{NatureClassifier, NatureError, NatureNetwork, NetworkFileError, OnsetWindow};
pub use session::{HandlerSession, NatureSource, OPERATOR_WAITS};

use crate::estimate::{Estimate, Kind};

/// Thresholds of the handler.
#[derive(Clone, Debug, PartialEq)]
pub struct HandlerConfig {
    /// A contact lasting this long is Long \[s\]; one that ends sooner is Short.
    pub long_after: f64,
    /// A soft contact pushing or pulling harder than this is guiding the robot \[N\] (§5.4.2: the robot
    /// turned compliant "when the force exceeded some predefined threshold").
    pub guiding_force: f64,
    /// Above this contact force the robot stops for an operator \[N\].
    pub force_limit: f64,
    /// The first link that counts as the tool (1-based); the links before it are intermediate links.
    pub tool_link: usize,
    /// A contact begins once felt this long without a break \[s\]: shorter detections are noise (at 4σ
    /// per joint the noise alone is felt about once per 2000 samples) and must not count as touches.
    pub min_contact: f64,
    /// A contact ends once not felt for this long \[s\]: a force dipping under the detection threshold
    /// for a moment does not end it.
    pub release_after: f64,
}

impl HandlerConfig {
    /// Thresholds for a 7-joint arm whose link 7 carries the tool: 0.5 s, 30 N, 150 N (below the ISO/TS
    /// 15066 transient limits for the hands and arms).
    pub fn iiwa() -> Self {
        Self {
            long_after: 0.5,
            guiding_force: 30.0,
            force_limit: 150.0,
            tool_link: 7,
            min_contact: 0.01,
            release_after: 0.05,
        }
    }
}

/// What the program and the sensors other than the estimate say at this step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Context {
    /// Time of the step \[s\].
    pub time: f64,
    /// The intent the running program segment declares for contacts.
    pub intent: Intent,
    /// Soft/Hard, once a classifier has decided for the current contact ([`NatureClassifier::update`]).
    pub nature: Option<Nature>,
    /// The operator's acknowledgement (clears an emergency stop).
    pub operator_clear: bool,
    /// The program runs a contact operation (its tool works on a workpiece).
    pub contact_operation: bool,
}

/// What the controller should do in the current state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reaction {
    /// Index of the machine state ([`StateMachine::name`]).
    pub state: usize,
    /// The state's behaviour mode.
    pub mode: Mode,
    /// Hold position: no trajectory progress.
    pub stop: bool,
    /// Keep following the desired trajectory (possibly through the redundancy or a new path).
    pub follow_trajectory: bool,
    /// Factor on the joint stiffness: 1 nominal, small for high compliance.
    pub stiffness_scale: f64,
    /// Use the kinematic redundancy to keep the end-effector path while yielding at the contact.
    pub use_redundancy: bool,
    /// Where the obstacle is, from the contact point (obstacle avoidance).
    pub obstacle: Option<Point3<f64>>,
    /// Only an operator can leave this state.
    pub requires_operator: bool,
}

impl Reaction {
    fn of(state: usize, mode: Mode, obstacle: Option<Point3<f64>>) -> Self {
        let (stop, follow, stiffness, redundancy) = match mode {
            Mode::NonContact | Mode::Contact => (false, true, 1.0, false),
            Mode::Pause | Mode::EmergencyStop => (true, false, 1.0, false),
            Mode::Compliant => (false, false, 0.05, false),
            Mode::Redundant => (false, true, 0.3, true),
            Mode::ObstacleAvoidance => (false, true, 1.0, false),
        };
        Self {
            state,
            mode,
            stop,
            follow_trajectory: follow,
            stiffness_scale: stiffness,
            use_redundancy: redundancy,
            obstacle: obstacle.filter(|_| mode == Mode::ObstacleAvoidance),
            requires_operator: mode == Mode::EmergencyStop,
        }
    }
}

/// The contact being handled.
#[derive(Clone, Copy, Debug)]
struct Episode {
    start: f64,
    long: bool,
    nature: Option<Nature>,
    location: Option<Location>,
    guiding: bool,
    point: Option<Point3<f64>>,
}

/// What the handler reads of an estimate: whether a contact is felt, the reported contact's link and point
/// (the tracked one while the tracker runs, [`Estimate::reported`]), and the force level
/// ([`Estimate::least_force`]: the tracker's fused forces, or where it does not run the least among the
/// plausible candidates — a solution set's far members, with their large forces, must not trip the force
/// limit).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sensed {
    /// A contact is felt: the estimate is not [`Kind::NoContact`].
    pub detected: bool,
    /// The reported contact's link (1-based; `None` when nothing is reported).
    pub link: Option<usize>,
    /// The reported contact's point, in the base frame \[m\] (`None` when nothing is reported).
    pub point: Option<Point3<f64>>,
    /// |F| \[N\]: the least force among the hypotheses (0 without any).
    pub force: f64,
}

impl From<&Estimate> for Sensed {
    fn from(estimate: &Estimate) -> Self {
        let reported = estimate.reported();
        Self {
            detected: estimate.kind() != Kind::NoContact,
            link: reported.map(|c| c.link),
            point: reported.map(|c| c.point),
            force: estimate.least_force().unwrap_or(0.0),
        }
    }
}

/// What the last step did: the triggers that fired, the classes it saw and the transition it took.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    /// The state the step started in.
    pub from: usize,
    /// The triggers that fired, indexed by `Trigger as usize` ([`Trigger::ALL`]).
    pub fired: [bool; 9],
    /// The classes of the contact being handled (or of the one that just ended) at the step.
    pub classes: Classes,
    /// Index into [`StateMachine::transitions`].
    pub transition: Option<usize>,
}

/// The interaction handler: a state machine and the contact it follows.
#[derive(Clone, Debug)]
pub struct Handler {
    machine: StateMachine,
    config: HandlerConfig,
    state: usize,
    episode: Option<Episode>,
    /// Since when a contact is felt that has not begun yet, and since when the current one is not felt.
    felt_since: Option<f64>,
    missed_since: Option<f64>,
    contact_operation: bool,
    last_step: Option<Step>,
}

impl Handler {
    /// A handler in `machine`'s initial state, with no contact, running with the thresholds `config`.
    pub fn new(machine: StateMachine, config: HandlerConfig) -> Self {
        Self {
            state: machine.initial(),
            machine,
            config,
            episode: None,
            felt_since: None,
            missed_since: None,
            contact_operation: false,
            last_step: None,
        }
    }

    /// The behaviour state machine it runs.
    pub fn machine(&self) -> &StateMachine {
        &self.machine
    }
    /// The thresholds it runs with.
    pub fn config(&self) -> &HandlerConfig {
        &self.config
    }
    /// The current state: an index into the machine's states ([`StateMachine::name`]).
    pub fn state(&self) -> usize {
        self.state
    }
    /// What the last step did (`None` before the first).
    pub fn last_step(&self) -> Option<&Step> {
        self.last_step.as_ref()
    }

    /// One control step: classes from `estimate` and `context`, at most one transition, the reaction.
    pub fn step(&mut self, estimate: &Estimate, context: &Context) -> Reaction {
        self.step_sensed(&Sensed::from(estimate), context)
    }

    /// [`step`](Self::step) on what was read of the estimate.
    pub fn step_sensed(&mut self, sensed: &Sensed, context: &Context) -> Reaction {
        let mut fired = [false; 9];
        let (detected, force) = (sensed.detected, sensed.force);
        let location = sensed.link.map(|link| {
            if link >= self.config.tool_link {
                Location::Tool
            } else {
                Location::Link
            }
        });
        let mut ended = None;
        let now = context.time;
        match (&mut self.episode, detected) {
            (None, true) => {
                let since = *self.felt_since.get_or_insert(now);
                if now - since >= self.config.min_contact {
                    fired[Trigger::Began as usize] = true;
                    self.felt_since = None;
                    self.episode = Some(Episode {
                        start: since,
                        long: false,
                        nature: None,
                        location,
                        guiding: false,
                        point: sensed.point,
                    });
                }
            }
            (Some(episode), true) => {
                self.missed_since = None;
                if location.is_some() {
                    episode.location = location;
                    episode.point = sensed.point;
                }
            }
            (Some(_), false) => {
                let since = *self.missed_since.get_or_insert(now);
                if now - since >= self.config.release_after {
                    fired[Trigger::Ended as usize] = true;
                    self.missed_since = None;
                    ended = self.episode.take();
                }
            }
            (None, false) => self.felt_since = None,
        }
        if let Some(episode) = &mut self.episode
            && !episode.long
            && now - episode.start >= self.config.long_after
        {
            episode.long = true;
            fired[Trigger::BecameLong as usize] = true;
        }
        if let Some(episode) = &mut self.episode {
            if episode.nature.is_none() && context.nature.is_some() {
                episode.nature = context.nature;
                fired[Trigger::Classified as usize] = true;
            }
            if !episode.guiding
                && force >= self.config.guiding_force
                && episode.nature == Some(Nature::Soft)
            {
                episode.guiding = true;
                fired[Trigger::Guiding as usize] = true;
            }
        }
        let over_limit = force > self.config.force_limit;
        fired[Trigger::OverLimit as usize] = over_limit;
        // An acknowledgement counts only once the force is back under the limit.
        fired[Trigger::OperatorClear as usize] = context.operator_clear && !over_limit;
        fired[Trigger::ProgramContact as usize] =
            context.contact_operation && !self.contact_operation;
        fired[Trigger::ProgramFree as usize] = !context.contact_operation && self.contact_operation;
        self.contact_operation = context.contact_operation;

        let episode = self.episode.or(ended);
        let classes = Classes {
            duration: episode.and_then(|e| match (e.long, ended.is_some()) {
                (true, _) => Some(Duration::Long),
                (false, true) => Some(Duration::Short),
                (false, false) => None,
            }),
            nature: episode.and_then(|e| e.nature),
            location: episode.and_then(|e| e.location),
            intent: Some(context.intent),
        };
        let from = self.state;
        let transition = self.machine.next(self.state, &fired, &classes);
        if let Some(t) = transition {
            self.state = self.machine.transitions()[t].to;
        }
        self.last_step = Some(Step {
            from,
            fired,
            classes,
            transition,
        });
        Reaction::of(
            self.state,
            self.machine.mode(self.state),
            episode.and_then(|e| e.point),
        )
    }
}
