//! Choices without branches. The event loop's choices between two values often depend on data
//! the branch predictor cannot learn (is a neighbour approaching, which way does a disk move);
//! a mispredicted branch costs more than computing both sides. These selects are bitwise, so
//! the compiler cannot turn them back into branches, and they return one side's bits exactly.

/// `yes` when `cond`, else `no`.
#[inline(always)]
pub fn pick(cond: bool, yes: f64, no: f64) -> f64 {
    let m = (cond as u64).wrapping_neg();
    f64::from_bits((yes.to_bits() & m) | (no.to_bits() & !m))
}

/// `yes` when `cond`, else `no`.
#[inline(always)]
pub fn pick_u32(cond: bool, yes: u32, no: u32) -> u32 {
    let m = (cond as u32).wrapping_neg();
    (yes & m) | (no & !m)
}

/// `yes` when `cond`, else `no`.
#[inline(always)]
pub fn pick_usize(cond: bool, yes: usize, no: usize) -> usize {
    let m = (cond as usize).wrapping_neg();
    (yes & m) | (no & !m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn picks_return_the_chosen_bits() {
        assert_eq!(pick(true, -0.0, 1.0).to_bits(), (-0.0f64).to_bits());
        assert_eq!(pick(false, 1.0, -0.0).to_bits(), (-0.0f64).to_bits());
        assert!(pick(true, f64::NAN, 1.0).is_nan());
        assert_eq!(pick(false, f64::NAN, f64::INFINITY), f64::INFINITY);
        assert_eq!(pick_u32(true, 7, u32::MAX), 7);
        assert_eq!(pick_u32(false, 7, u32::MAX), u32::MAX);
        assert_eq!(pick_usize(true, 3, 9), 3);
        assert_eq!(pick_usize(false, 3, 9), 9);
    }
}
