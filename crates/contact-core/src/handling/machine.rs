//! The behaviour state machine of thesis §5.2.2 (Fig. 5.1) as a table: named states, each showing one
//! behaviour mode of §5.2.1, and ordered transitions `from, trigger, conditions → to`. The first listed
//! transition that matches a step is taken; nothing else changes the state.
//!
//! Text form, one item per line (`#` starts a comment):
//!
//! ```text
//! state pause_until_release pause           # name, mode
//! initial non_contact
//! any over_limit -> emergency_stop           # from (a state or `any`), trigger, conditions…, -> to
//! pause_until_release ended short soft -> pause_until_touch
//! ```
//!
//! Triggers: `began`, `ended`, `became_long` (the contact outlasts the short/long threshold), `classified`
//! (its nature becomes known), `guiding` (a soft contact's force rises past the guiding threshold),
//! `over_limit` (the force exceeds the safe limit), `operator_clear` (acknowledged with the force under
//! the limit), `program_contact`,
//! `program_free`. Conditions: `short`/`long`, `soft`/`hard`, `tool`/`link`, `intentional`/`accidental`;
//! a condition on a class not yet known does not hold.

use super::classes::{Duration, Intent, Location, Nature};

/// The robot behaviour modes of §5.2.1.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Mode {
    /// Following the program with nothing felt.
    NonContact,
    /// Following the program in contact, as it expects (a tool at work).
    Contact,
    /// Holding position until the contact changes (released, or touched again).
    Pause,
    /// Yielding to the contact with low joint stiffness: a person guides the tool.
    Compliant,
    /// Keeping the end-effector's path while the redundancy yields at the touched link.
    Redundant,
    /// Going on around the obstacle at the contact point.
    ObstacleAvoidance,
    /// Stopped after too much force, until an operator clears it.
    EmergencyStop,
}

impl Mode {
    /// Every mode, in the order of §5.2.1.
    pub const ALL: [Mode; 7] = [
        Mode::NonContact,
        Mode::Contact,
        Mode::Pause,
        Mode::Compliant,
        Mode::Redundant,
        Mode::ObstacleAvoidance,
        Mode::EmergencyStop,
    ];

    /// The name the text form and `/contact/mode` use: "non_contact", "emergency_stop", ….
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::NonContact => "non_contact",
            Mode::Contact => "contact",
            Mode::Pause => "pause",
            Mode::Compliant => "compliant",
            Mode::Redundant => "redundant",
            Mode::ObstacleAvoidance => "obstacle_avoidance",
            Mode::EmergencyStop => "emergency_stop",
        }
    }
}

/// What happened at a step that a transition can wait for (declared in the order of [`Trigger::ALL`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Trigger {
    /// A contact began: felt for [`HandlerConfig::min_contact`](super::HandlerConfig::min_contact).
    Began,
    /// The contact ended: not felt for [`HandlerConfig::release_after`](super::HandlerConfig::release_after).
    Ended,
    /// The contact has lasted [`HandlerConfig::long_after`](super::HandlerConfig::long_after): it is Long.
    BecameLong,
    /// The contact's nature (Soft/Hard) became known.
    Classified,
    /// A soft contact's force rose to [`HandlerConfig::guiding_force`](super::HandlerConfig::guiding_force).
    Guiding,
    /// The force is over [`HandlerConfig::force_limit`](super::HandlerConfig::force_limit) (at every
    /// such step).
    OverLimit,
    /// The operator acknowledged, with the force under the limit.
    OperatorClear,
    /// The program started a contact operation.
    ProgramContact,
    /// The program ended its contact operation.
    ProgramFree,
}

impl Trigger {
    /// Every trigger, in declaration order: `Trigger::ALL[t as usize] == t`, the index into
    /// [`Step::fired`](super::Step::fired).
    pub const ALL: [Trigger; 9] = [
        Trigger::Began,
        Trigger::Ended,
        Trigger::BecameLong,
        Trigger::Classified,
        Trigger::Guiding,
        Trigger::OverLimit,
        Trigger::OperatorClear,
        Trigger::ProgramContact,
        Trigger::ProgramFree,
    ];

    /// The name the text form uses: "began", "over_limit", ….
    pub fn as_str(self) -> &'static str {
        match self {
            Trigger::Began => "began",
            Trigger::Ended => "ended",
            Trigger::BecameLong => "became_long",
            Trigger::Classified => "classified",
            Trigger::Guiding => "guiding",
            Trigger::OverLimit => "over_limit",
            Trigger::OperatorClear => "operator_clear",
            Trigger::ProgramContact => "program_contact",
            Trigger::ProgramFree => "program_free",
        }
    }
}

/// Interaction classes (Fig. 5.2): those known at a step, or those a transition requires; `None`: not yet
/// known, or any.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Classes {
    /// Short or Long (Long once the contact has lasted long enough; Short once it ended sooner).
    pub duration: Option<Duration>,
    /// Soft or Hard, once classified.
    pub nature: Option<Nature>,
    /// Tool or Link, from the reported contact's link.
    pub location: Option<Location>,
    /// Intentional or Accidental, as the program declares.
    pub intent: Option<Intent>,
}

impl Classes {
    /// As required classes: each is known in `seen` and equal.
    pub fn hold(&self, seen: &Classes) -> bool {
        fn ok<T: PartialEq>(want: Option<T>, have: Option<T>) -> bool {
            want.is_none() || (have.is_some() && want == have)
        }
        ok(self.duration, seen.duration)
            && ok(self.nature, seen.nature)
            && ok(self.location, seen.location)
            && ok(self.intent, seen.intent)
    }
}

/// One row of the table; `from` `None` is any state but `to`.
#[derive(Clone, Debug, PartialEq)]
pub struct Transition {
    /// The state it leaves (an index into the machine's states); `None`: any state but `to`.
    pub from: Option<usize>,
    /// What must fire at the step for it to be taken.
    pub trigger: Trigger,
    /// The classes it requires.
    pub conditions: Classes,
    /// The state it enters.
    pub to: usize,
}

/// The states and transitions.
#[derive(Clone, Debug, PartialEq)]
pub struct StateMachine {
    names: Vec<String>,
    modes: Vec<Mode>,
    initial: usize,
    transitions: Vec<Transition>,
}

/// Why a state-machine text was refused, with its line (1-based).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("state machine line {line}: {what}")]
pub struct MachineError {
    /// The line of the text, counted from 1.
    pub line: usize,
    /// What is wrong on it.
    pub what: String,
}

/// The thesis's machine (§5.2.2 and the four stages of §5.4.2): an accidental touch pauses the robot at
/// once; a brief soft one waits for a second touch, anything longer for the force to go (a soft tool
/// contact pulled past the guiding force turns compliant, a soft link contact redundant); intentional
/// link contacts are handled by the redundancy, intentional soft tool contacts by compliance, hard ones by
/// avoidance; too much force stops everything until an operator clears it.
pub const THESIS: &str = "\
state non_contact non_contact
state contact contact
state pause_until_release pause
state pause_until_touch pause
state compliant compliant
state redundant redundant
state obstacle_avoidance obstacle_avoidance
state emergency_stop emergency_stop
initial non_contact

any over_limit -> emergency_stop
emergency_stop operator_clear -> non_contact

non_contact program_contact -> contact
contact program_free -> non_contact

# Accidental: stop first (§5.2.2: the simplest and safest reaction), then see what it is.
non_contact began accidental -> pause_until_release
pause_until_release ended short soft -> pause_until_touch
pause_until_touch ended short -> non_contact
pause_until_release became_long soft link -> redundant
pause_until_release guiding soft long tool -> compliant
pause_until_release ended -> non_contact

# Intentional.
non_contact became_long intentional link -> redundant
non_contact guiding intentional soft tool -> compliant
non_contact classified intentional hard tool -> obstacle_avoidance

# Contact operation: only redundancy or a pause (§5.2.2).
contact began intentional link -> redundant
contact began accidental -> pause_until_release

compliant ended -> non_contact
redundant ended -> non_contact
obstacle_avoidance ended -> non_contact
";

impl StateMachine {
    /// The thesis's machine, [`THESIS`].
    pub fn thesis() -> Self {
        Self::parse(THESIS).expect("the built-in machine parses")
    }

    /// Reads the text form (module documentation).
    pub fn parse(text: &str) -> Result<Self, MachineError> {
        let mut names: Vec<String> = Vec::new();
        let mut modes = Vec::new();
        let mut initial = None;
        let mut rows = Vec::new();
        for (number, raw) in text.lines().enumerate() {
            let line = number + 1;
            let fail = |what: String| MachineError { line, what };
            let words: Vec<&str> = raw
                .split('#')
                .next()
                .unwrap_or("")
                .split_whitespace()
                .collect();
            match words.as_slice() {
                [] => {}
                ["state", name, mode] => {
                    let mode = Mode::ALL
                        .into_iter()
                        .find(|m| m.as_str() == *mode)
                        .ok_or_else(|| fail(format!("unknown mode '{mode}'")))?;
                    if names.iter().any(|n| n == name) {
                        return Err(fail(format!("state '{name}' defined twice")));
                    }
                    names.push(name.to_string());
                    modes.push(mode);
                }
                ["initial", name] => initial = Some((line, name.to_string())),
                [from, trigger, rest @ ..] => rows.push((line, *from, *trigger, rest.to_vec())),
                _ => return Err(fail(format!("cannot read '{}'", raw.trim()))),
            }
        }
        let index = |line: usize, name: &str| {
            names
                .iter()
                .position(|n| n == name)
                .ok_or_else(|| MachineError {
                    line,
                    what: format!("unknown state '{name}'"),
                })
        };
        let (initial_line, initial_name) = initial.ok_or(MachineError {
            line: 0,
            what: "no 'initial' state".into(),
        })?;
        let initial = index(initial_line, &initial_name)?;
        let mut transitions = Vec::new();
        for (line, from, trigger, rest) in rows {
            let fail = |what: String| MachineError { line, what };
            let from = if from == "any" {
                None
            } else {
                Some(index(line, from)?)
            };
            let trigger = Trigger::ALL
                .into_iter()
                .find(|t| t.as_str() == trigger)
                .ok_or_else(|| fail(format!("unknown trigger '{trigger}'")))?;
            let arrow = rest
                .iter()
                .position(|w| *w == "->")
                .ok_or_else(|| fail("no '-> state'".into()))?;
            let [to] = rest[arrow + 1..] else {
                return Err(fail("expected one state after '->'".into()));
            };
            let to = index(line, to)?;
            let mut conditions = Classes::default();
            for word in &rest[..arrow] {
                match *word {
                    "short" => conditions.duration = Some(Duration::Short),
                    "long" => conditions.duration = Some(Duration::Long),
                    "soft" => conditions.nature = Some(Nature::Soft),
                    "hard" => conditions.nature = Some(Nature::Hard),
                    "tool" => conditions.location = Some(Location::Tool),
                    "link" => conditions.location = Some(Location::Link),
                    "intentional" => conditions.intent = Some(Intent::Intentional),
                    "accidental" => conditions.intent = Some(Intent::Accidental),
                    other => return Err(fail(format!("unknown condition '{other}'"))),
                }
            }
            transitions.push(Transition {
                from,
                trigger,
                conditions,
                to,
            });
        }
        Ok(Self {
            names,
            modes,
            initial,
            transitions,
        })
    }

    /// The state the handler starts in (an index into the states).
    pub fn initial(&self) -> usize {
        self.initial
    }
    /// The name of `state`, as the text gives it (panics beyond the states).
    pub fn name(&self, state: usize) -> &str {
        &self.names[state]
    }
    /// The behaviour mode `state` shows (panics beyond the states).
    pub fn mode(&self, state: usize) -> Mode {
        self.modes[state]
    }
    /// The transitions, in the order they are tried.
    pub fn transitions(&self) -> &[Transition] {
        &self.transitions
    }

    /// The first transition out of `state` that the step's triggers (`fired[trigger as usize]`) and
    /// classes take, if any.
    pub fn next(&self, state: usize, fired: &[bool; 9], classes: &Classes) -> Option<usize> {
        self.transitions.iter().position(|t| {
            t.from.map_or(t.to != state, |from| from == state)
                && fired[t.trigger as usize]
                && t.conditions.hold(classes)
        })
    }
}
