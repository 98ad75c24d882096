//! The transitions a run is classified for, and the classes on their two sides: the names that
//! measurements, refinements and claims share (the rule that decides a class is `classify`).

use serde::{Deserialize, Serialize};

/// The transition a refinement locates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Transition {
    /// No convection | one or more rolls.
    Onset,
    /// One roll | two or more rolls (located along chains, from both ends).
    TwoRolls,
}

impl Transition {
    pub fn name(self) -> &'static str {
        match self {
            Transition::Onset => "onset",
            Transition::TwoRolls => "two-rolls",
        }
    }

    /// The class on the transition's upper side (convecting; two or more rolls).
    pub fn upper(self) -> Class {
        match self {
            Transition::Onset => Class::Convecting,
            Transition::TwoRolls => Class::TwoRolls,
        }
    }

    /// The class on the transition's lower side (still; one roll).
    pub fn lower(self) -> Class {
        match self {
            Transition::Onset => Class::Still,
            Transition::TwoRolls => Class::OneRoll,
        }
    }

    /// The transition called `name` (as `name` spells it).
    pub fn from_name(name: &str) -> Option<Transition> {
        [Transition::Onset, Transition::TwoRolls]
            .into_iter()
            .find(|t| t.name() == name)
    }
}

/// The side of a transition a probe is on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Class {
    Still,
    Convecting,
    OneRoll,
    TwoRolls,
}

impl Class {
    pub fn name(self) -> &'static str {
        match self {
            Class::Still => "still",
            Class::Convecting => "convecting",
            Class::OneRoll => "one-roll",
            Class::TwoRolls => "two-rolls",
        }
    }
}
