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
    pub fn as_str(self) -> &'static str {
        match self {
            Nature::Soft => "soft",
            Nature::Hard => "hard",
        }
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
    pub fn as_str(self) -> &'static str {
        match self {
            Intent::Intentional => "intentional",
            Intent::Accidental => "accidental",
        }
    }
}
