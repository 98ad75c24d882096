//! Pair contact prediction: the relative motion of two disks is a straight line (gravity cancels),
//! so contact is the smaller root of |dr + dv t| = sigma, computed in the numerically stable form.

use super::select::pick;

/// Time until disks separated by (dx, dz) with relative velocity (dvx, dvz) touch at distance
/// `sigma`. `None` when they are moving apart or miss each other. Touching (or overlapping by
/// round-off) and approaching gives `Some(0.0)`; touching and moving apart gives `None`.
#[inline(always)]
pub fn predict_disk_disk(dx: f64, dz: f64, dvx: f64, dvz: f64, sigma: f64) -> Option<f64> {
    let b = dx * dvx + dz * dvz;
    if b >= 0.0 {
        return None;
    }
    let v2 = dvx * dvx + dvz * dvz;
    let c = dx * dx + dz * dz - sigma * sigma;
    if c <= 0.0 {
        return Some(0.0);
    }
    let disc = b * b - v2 * c;
    if disc < 0.0 {
        return None;
    }
    // c / (-b + sqrt(disc)) equals (-b - sqrt(disc)) / v2 without the cancellation that loses
    // all digits for grazing contacts (b^2 >> v2 c).
    Some(c / (disc.sqrt() - b))
}

/// `predict_disk_disk` without branches: the delay, or infinity for no contact. The event loop
/// scans its neighbours with this one: whether a neighbour approaches or misses is a coin toss
/// to the branch predictor, and a mispredicted branch costs more than the square root and the
/// division it would skip. Agrees bit for bit with `predict_disk_disk` (tested).
// The negated comparisons keep `predict_disk_disk`'s answer for NaN inputs as well.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
#[inline(always)]
pub fn contact_delay(dx: f64, dz: f64, dvx: f64, dvz: f64, sigma: f64) -> f64 {
    let b = dx * dvx + dz * dvz;
    let v2 = dvx * dvx + dvz * dvz;
    let c = dx * dx + dz * dz - sigma * sigma;
    let disc = b * b - v2 * c;
    let root = c / (disc.sqrt() - b);
    // The same tests as `predict_disk_disk`.
    let touching = c <= 0.0;
    let contact = !(b >= 0.0) & (touching | !(disc < 0.0));
    pick(contact, pick(touching, 0.0, root), f64::INFINITY)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn agree(dx: f64, dz: f64, dvx: f64, dvz: f64, s: f64) {
        let reference = predict_disk_disk(dx, dz, dvx, dvz, s).unwrap_or(f64::INFINITY);
        assert_eq!(
            contact_delay(dx, dz, dvx, dvz, s).to_bits(),
            reference.to_bits(),
            "({dx}, {dz}, {dvx}, {dvz}, {s})"
        );
    }

    #[test]
    fn branch_free_delay_agrees_on_the_edge_cases() {
        for (dx, dz, dvx, dvz, s) in [
            (3.0, 0.0, -2.0, 0.0, 1.0),
            (1.0, 0.0, 1.0, 0.0, 1.0),
            (1.0, 0.0, -1.0, 0.0, 1.0),
            (0.999, 0.0, -1.0, 0.0, 1.0),
            (0.999, 0.0, 1.0, 0.0, 1.0),
            (5.0, 0.0, 0.0, 0.0, 1.0),
            (3.0, 1.0 - 1e-12, -1.0, 0.0, 1.0),
            (3.0, 1.0 + 1e-12, -1.0, 0.0, 1.0),
            (1.0 + 1e-12, 0.0, -1.0, 0.0, 1.0),
            (0.0, 0.0, 0.0, 0.0, 1.0),
        ] {
            agree(dx, dz, dvx, dvz, s);
        }
    }

    proptest! {
        #[test]
        fn branch_free_delay_agrees_everywhere(
            dx in -4.0f64..4.0, dz in -4.0f64..4.0,
            dvx in -3.0f64..3.0, dvz in -3.0f64..3.0, s in 0.5f64..2.0,
        ) {
            agree(dx, dz, dvx, dvz, s);
        }
    }

    #[test]
    fn head_on_pair() {
        // Centres 3 apart, closing at 2: contact when the gap of 2 closes, after 1.
        assert_eq!(predict_disk_disk(3.0, 0.0, -2.0, 0.0, 1.0), Some(1.0));
    }

    #[test]
    fn oblique_pair_touches_at_sigma() {
        let (dx, dz, dvx, dvz, s) = (2.0, 0.7, -1.3, -0.1, 1.0);
        let t = predict_disk_disk(dx, dz, dvx, dvz, s).unwrap();
        let (x, z) = (dx + dvx * t, dz + dvz * t);
        assert!(((x * x + z * z).sqrt() - s).abs() < 1e-14);
    }

    #[test]
    fn nearly_touching_pair_keeps_its_digits() {
        // A gap of 1e-12 closing at 1: the naive root (-b - sqrt(disc)) / v2 cancels to ~1e-4
        // relative error; the stable form gives the time to round-off.
        let t = predict_disk_disk(1.0 + 1e-12, 0.0, -1.0, 0.0, 1.0).unwrap();
        let exact = (1.0 + 1e-12) - 1.0; // the representable gap
        assert!((t - exact).abs() / exact < 1e-12, "{t} vs {exact}");
    }

    #[test]
    fn grazing_pair_touches_once() {
        // Impact parameter sigma (1 - 1e-12): a grazing hit at distance sigma.
        let b = 1.0 - 1e-12;
        let t = predict_disk_disk(3.0, b, -1.0, 0.0, 1.0).unwrap();
        let exact = 3.0 - (1.0 - b * b).sqrt();
        assert!((t - exact).abs() < 1e-9, "{t} vs {exact}");
        // Impact parameter just above sigma: a miss.
        assert_eq!(predict_disk_disk(3.0, 1.0 + 1e-12, -1.0, 0.0, 1.0), None);
    }

    #[test]
    fn separating_touching_and_overlapping() {
        assert_eq!(
            predict_disk_disk(1.0, 0.0, 1.0, 0.0, 1.0),
            None,
            "touching, moving apart"
        );
        assert_eq!(
            predict_disk_disk(1.0, 0.0, -1.0, 0.0, 1.0),
            Some(0.0),
            "touching, approaching"
        );
        assert_eq!(
            predict_disk_disk(0.999, 0.0, -1.0, 0.0, 1.0),
            Some(0.0),
            "overlap, approaching"
        );
        assert_eq!(predict_disk_disk(5.0, 0.0, 0.0, 0.0, 1.0), None, "at rest");
    }
}
