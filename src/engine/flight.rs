//! Free flight under gravity: exact parabolas, and the times at which a height is reached.
//!
//! All functions take heights relative to the disk and never divide by g, so g = 0 (straight
//! lines) goes through the same code. Times are `None` when the level is never reached.

use super::select::pick;

/// Time for a disk at height 0 moving up at `vz` to rise to `dh` >= 0 above it
/// (the first root of dh = vz t - g t^2 / 2). `dh` slightly negative (round-off) counts as 0.
#[inline]
pub fn time_to_rise(dh: f64, vz: f64, g: f64) -> Option<f64> {
    if vz <= 0.0 {
        return None;
    }
    let dh = dh.max(0.0);
    let disc = vz * vz - 2.0 * g * dh;
    if disc < 0.0 {
        return None;
    }
    // Stable form of (vz - sqrt(disc)) / g.
    Some(2.0 * dh / (vz + disc.sqrt()))
}

/// Time for a disk at height `dh` >= 0 above a level, moving at `vz`, to come down to it
/// (the root of dh + vz t - g t^2 / 2 = 0 where the disk moves down). `dh` < 0 counts as 0.
#[inline]
pub fn time_to_fall(dh: f64, vz: f64, g: f64) -> Option<f64> {
    let dh = dh.max(0.0);
    let s = (vz * vz + 2.0 * g * dh).sqrt();
    if vz < 0.0 {
        // Stable form of (vz + s) / g, valid for g = 0 too.
        Some(2.0 * dh / (s - vz))
    } else if g > 0.0 {
        Some((vz + s) / g)
    } else {
        None
    }
}

/// `time_to_rise` without branches: the time, or infinity when the level is never reached.
/// Agrees bit for bit with `time_to_rise` (tested); see `select` for why.
// The negated comparisons keep `time_to_rise`'s answer for NaN inputs as well.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
#[inline(always)]
pub fn rise_delay(dh: f64, vz: f64, g: f64) -> f64 {
    let dh = dh.max(0.0);
    let disc = vz * vz - 2.0 * g * dh;
    let t = 2.0 * dh / (vz + disc.sqrt());
    pick(!(vz <= 0.0) & !(disc < 0.0), t, f64::INFINITY)
}

/// `time_to_fall` without branches: the time, or infinity when the level is never reached.
/// Both roots are computed; the one divided by g is only chosen when g > 0. Agrees bit for bit
/// with `time_to_fall` (tested).
#[inline(always)]
pub fn fall_delay(dh: f64, vz: f64, g: f64) -> f64 {
    let dh = dh.max(0.0);
    let s = (vz * vz + 2.0 * g * dh).sqrt();
    let down = 2.0 * dh / (s - vz);
    let after_apex = (vz + s) / g;
    pick(vz < 0.0, down, pick(g > 0.0, after_apex, f64::INFINITY))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn agree(dh: f64, vz: f64, g: f64) {
        let rise = time_to_rise(dh, vz, g).unwrap_or(f64::INFINITY);
        let fall = time_to_fall(dh, vz, g).unwrap_or(f64::INFINITY);
        assert_eq!(
            rise_delay(dh, vz, g).to_bits(),
            rise.to_bits(),
            "rise {dh} {vz} {g}"
        );
        assert_eq!(
            fall_delay(dh, vz, g).to_bits(),
            fall.to_bits(),
            "fall {dh} {vz} {g}"
        );
    }

    #[test]
    fn branch_free_delays_agree_on_the_edge_cases() {
        for dh in [-1e-17, 0.0, 1.0, 6.0] {
            for vz in [-3.0, -0.0, 0.0, 1.0, 10.0] {
                for g in [0.0, 1.0, 9.81] {
                    agree(dh, vz, g);
                }
            }
        }
    }

    proptest! {
        #[test]
        fn branch_free_delays_agree_everywhere(
            dh in -0.1f64..3.0, vz in -5.0f64..5.0, g in prop_oneof![Just(0.0), 0.0f64..30.0],
        ) {
            agree(dh, vz, g);
        }
    }

    fn height(vz: f64, g: f64, t: f64) -> f64 {
        vz * t - 0.5 * g * t * t
    }

    #[test]
    fn rise_reaches_the_level_first_time() {
        let (vz, g) = (10.0, 9.81);
        let t = time_to_rise(3.0, vz, g).unwrap();
        assert!((height(vz, g, t) - 3.0).abs() < 1e-12);
        assert!(t < vz / g, "first root is before the apex");
        // Apex is vz^2 / 2g = 5.097: 6 is never reached.
        assert_eq!(time_to_rise(6.0, vz, g), None);
        assert_eq!(time_to_rise(1.0, -1.0, g), None);
    }

    #[test]
    fn fall_from_above_and_from_below_the_apex() {
        let g = 2.0;
        // Moving up first, then down through the level 1 below the start.
        let t = time_to_fall(1.0, 3.0, g).unwrap();
        assert!((1.0 + height(3.0, g, t)).abs() < 1e-12);
        assert!(t > 3.0 / g);
        // Moving down.
        let t = time_to_fall(1.0, -3.0, g).unwrap();
        assert!((1.0 + height(-3.0, g, t)).abs() < 1e-12);
    }

    #[test]
    fn zero_gravity_is_a_straight_line() {
        assert_eq!(time_to_rise(2.0, 4.0, 0.0), Some(0.5));
        assert_eq!(time_to_fall(2.0, -4.0, 0.0), Some(0.5));
        assert_eq!(time_to_fall(2.0, 4.0, 0.0), None);
        assert_eq!(time_to_fall(2.0, 0.0, 0.0), None);
    }

    #[test]
    fn touching_levels_give_zero_or_the_return_time() {
        assert_eq!(time_to_fall(0.0, -1.0, 1.0), Some(0.0));
        assert_eq!(time_to_fall(-1e-17, -1.0, 1.0), Some(0.0));
        // At the level moving up: the next downward pass is after 2 vz / g.
        assert!((time_to_fall(0.0, 1.0, 1.0).unwrap() - 2.0).abs() < 1e-15);
        assert_eq!(time_to_rise(0.0, 1.0, 1.0), Some(0.0));
    }
}
