//! The comparison vocabulary of a claim: the point it names (`PointSel`), the fields it
//! correlates, and how a measured value is compared (`Expect`). Read by `claims` (the tables),
//! `measure` (each kind's `accepts`) and `verdict`; it knows nothing of any of them.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::observe::Class;

/// A point of the sweep: its grid coordinates (as written in `[grid]`), and where the sweep has
/// them, its variant (index into `grid.variants`) and chain step (0-based). Every seed of the
/// point is used.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointSel {
    #[serde(default)]
    pub at: BTreeMap<String, f64>,
    #[serde(default)]
    pub variant: Option<usize>,
    #[serde(default)]
    pub step: Option<usize>,
}

/// A field a correlation is taken of.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FieldName {
    /// The number density of species 1.
    Density,
    /// The granular temperature of species 1.
    Temperature,
    /// The number density of all species.
    TotalDensity,
    /// The vertical component of the mass-weighted mean velocity (positive upwards).
    VerticalVelocity,
    /// |gamma - 1|, gamma = n_2 / n_1: how far a cell is from the mixture's even composition.
    Segregation,
}

/// An expected count or class.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Expected {
    Count(i64),
    Class(Class),
}

/// The sign a value is expected to have.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Sign {
    Negative,
    Positive,
}

/// Whether a count is expected even or odd.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Parity {
    Even,
    Odd,
}

/// The shape a sequence of intervals is expected to have.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Trend {
    Increasing,
    Decreasing,
    NonMonotone,
}

/// How a claim compares what was measured.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum Expect {
    /// A count or class, by majority of at least `MIN_SEEDS` seeds.
    Equals(Expected),
    /// A count of at least this, by majority of at least `MIN_SEEDS` seeds.
    AtLeast(i64),
    /// A count's parity, by majority of at least `MIN_SEEDS` seeds.
    Parity(Parity),
    /// The sign of a value with an uncertainty (decided at 2 standard errors).
    Sign(Sign),
    /// A value above a threshold.
    Above(f64),
    /// A value below a threshold.
    Below(f64),
    /// A value (at 2 standard errors) or an interval inside [lo, hi].
    Within([f64; 2]),
    /// An interval that contains the paper's value.
    Contains(f64),
    /// A sequence of intervals ordered so.
    Trend(Trend),
    /// A sequence of intervals that is not constant: two of them disjoint (it disagrees when
    /// all of them lie within this span of each other).
    Changes(f64),
}

pub fn expect_name(e: &Expect) -> String {
    match e {
        Expect::Equals(Expected::Count(n)) => format!("equals = {n}"),
        Expect::Equals(Expected::Class(c)) => format!("equals = \"{}\"", c.name()),
        Expect::Sign(_) => "sign".into(),
        Expect::Parity(_) => "parity".into(),
        Expect::AtLeast(n) => format!("at-least = {n}"),
        Expect::Above(_) => "above".into(),
        Expect::Below(_) => "below".into(),
        Expect::Within(_) => "within".into(),
        Expect::Contains(_) => "contains".into(),
        Expect::Trend(_) => "trend".into(),
        Expect::Changes(_) => "changes".into(),
    }
}
