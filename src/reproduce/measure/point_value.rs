//! What the kinds measured at one point as a value over its seeds share (`phi`,
//! `correlation`, `species-height`, `density-ratio`): the comparisons they take, a sign or a
//! range the value lies within, and what they need of the plan, the point.

use super::{check_point, KeyError};
use crate::plan::Plan;
use crate::reproduce::expect::{Expect, PointSel};

/// The comparisons, in words, for the refusal.
pub const TAKES: &str = "sign or within";

/// Whether a point's value can be compared by `expect`.
pub fn accepts(expect: &Expect) -> bool {
    matches!(expect, Expect::Sign(_) | Expect::Within(_))
}

/// The point must be one of the plan's.
pub fn check(plan: &Plan, point: &PointSel) -> Result<(), KeyError> {
    check_point(plan, point)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reproduce::expect::{Expected, Parity, Sign};

    #[test]
    fn a_value_takes_a_sign_or_a_range_only() {
        assert!(accepts(&Expect::Sign(Sign::Positive)));
        assert!(accepts(&Expect::Within([0.0, 1.0])));
        for no in [
            Expect::Equals(Expected::Count(1)),
            Expect::AtLeast(2),
            Expect::Parity(Parity::Even),
            Expect::Above(0.0),
            Expect::Below(0.0),
            Expect::Contains(0.5),
        ] {
            assert!(!accepts(&no), "{no:?}");
        }
    }
}
