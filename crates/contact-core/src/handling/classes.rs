//! The interaction classes of thesis Fig. 5.2: duration, nature, location and intent.

/// Short or Long: the contact's duration against a threshold (§5.2.3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Duration {
    Short,
    Long,
}

impl Duration {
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
    Soft,
    Hard,
}

impl Nature {
    pub const ALL: [Nature; 2] = [Nature::Soft, Nature::Hard];

    pub fn as_str(self) -> &'static str {
        match self {
            Nature::Soft => "soft",
            Nature::Hard => "hard",
        }
    }
}

impl std::str::FromStr for Nature {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        parse_named(s, "nature", &Nature::ALL, |n| n.as_str())
    }
}

/// Tool (the end-effector) or an intermediate Link, from the estimated contact point.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Location {
    Tool,
    Link,
}

impl Location {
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
    Intentional,
    Accidental,
}

impl Intent {
    pub const ALL: [Intent; 2] = [Intent::Accidental, Intent::Intentional];

    pub fn as_str(self) -> &'static str {
        match self {
            Intent::Intentional => "intentional",
            Intent::Accidental => "accidental",
        }
    }
}

impl std::str::FromStr for Intent {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        parse_named(s, "intent", &Intent::ALL, |i| i.as_str())
    }
}

/// The member of `all` named `s`, or a message naming `what` and the names it could have been.
fn parse_named<T: Copy>(
    s: &str,
    what: &str,
    all: &[T],
    name: impl Fn(T) -> &'static str,
) -> Result<T, String> {
    all.iter().copied().find(|&t| name(t) == s).ok_or_else(|| {
        let names: Vec<String> = all.iter().map(|&t| format!("'{}'", name(t))).collect();
        format!("{what} '{s}': expected {}", names.join(" or "))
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
