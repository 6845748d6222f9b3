//! The interaction classes of thesis Fig. 5.2: duration, nature, location and intent.

/// Short or Long: the contact's duration against a threshold (§5.2.3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Duration {
    /// Ended before [`HandlerConfig::long_after`](super::HandlerConfig::long_after).
    Short,
    /// Lasted [`HandlerConfig::long_after`](super::HandlerConfig::long_after) or longer (known while it
    /// lasts).
    Long,
}

impl Duration {
    /// The name the text forms use: "short", "long".
    pub fn as_str(self) -> &'static str {
        match self {
            Duration::Short => "short",
            Duration::Long => "long",
        }
    }
}

/// Soft (a person, by assumption of §5.2.3) or Hard (the environment).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Nature {
    /// Compliant, as human tissue (1–10 kN/m): taken for a person.
    Soft,
    /// Stiff, as the environment (100–500 kN/m).
    Hard,
}

impl Nature {
    /// Every nature, in the order names are offered.
    pub const ALL: [Nature; 2] = [Nature::Soft, Nature::Hard];

    /// The name the text forms and command lines use: "soft", "hard".
    pub fn as_str(self) -> &'static str {
        match self {
            Nature::Soft => "soft",
            Nature::Hard => "hard",
        }
    }
}

impl std::str::FromStr for Nature {
    type Err = UnknownClass;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        parse_named(s, "nature", &Nature::ALL, |n| n.as_str())
    }
}

/// Tool (the end-effector) or an intermediate Link, from the estimated contact point.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Location {
    /// On [`HandlerConfig::tool_link`](super::HandlerConfig::tool_link) or a link beyond it.
    Tool,
    /// On a link before the tool.
    Link,
}

impl Location {
    /// The name the text forms use: "tool", "link".
    pub fn as_str(self) -> &'static str {
        match self {
            Location::Tool => "tool",
            Location::Link => "link",
        }
    }
}

/// Intentional or Accidental: set by the robot program for the segment it runs (§5.2.3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Intent {
    /// The program expects contacts (a person guiding the robot, a tool at work).
    Intentional,
    /// The program expects none: a contact is a collision.
    Accidental,
}

impl Intent {
    /// Every intent, in the order names are offered (the default first).
    pub const ALL: [Intent; 2] = [Intent::Accidental, Intent::Intentional];

    /// The name the text forms and command lines use: "intentional", "accidental".
    pub fn as_str(self) -> &'static str {
        match self {
            Intent::Intentional => "intentional",
            Intent::Accidental => "accidental",
        }
    }
}

impl std::str::FromStr for Intent {
    type Err = UnknownClass;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        parse_named(s, "intent", &Intent::ALL, |i| i.as_str())
    }
}

/// A name that is none of a class's: the class (`what`: "nature", "intent"), the name given, and the
/// names it could have been.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "{what} '{given}': expected {}",
    names.iter().map(|n| format!("'{n}'")).collect::<Vec<_>>().join(" or ")
)]
pub struct UnknownClass {
    /// The class: "nature" or "intent".
    pub what: &'static str,
    /// The name given.
    pub given: String,
    /// The class's names, in the order they are offered.
    pub names: Vec<&'static str>,
}

/// The member of `all` named `s`, or the error naming `what` and the names it could have been.
fn parse_named<T: Copy>(
    s: &str,
    what: &'static str,
    all: &[T],
    name: impl Fn(T) -> &'static str,
) -> Result<T, UnknownClass> {
    all.iter()
        .copied()
        .find(|&t| name(t) == s)
        .ok_or_else(|| UnknownClass {
            what,
            given: s.to_string(),
            names: all.iter().map(|&t| name(t)).collect(),
        })
}

/// Stiffness from which a contact is hard \[N/m\]: the soft ones are 1–10 kN/m (human tissue), the hard
/// ones 100–500 kN/m.
pub const HARD_STIFFNESS: f64 = 1e5;

/// The class a simulated contact's stiffness puts it in.
pub fn nature_of_stiffness(stiffness: f64) -> Nature {
    if stiffness >= HARD_STIFFNESS {
        Nature::Hard
    } else {
        Nature::Soft
    }
}
