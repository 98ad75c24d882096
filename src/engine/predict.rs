//! Pair contact prediction: the relative motion of two disks is a straight line (gravity cancels),
//! so contact is the smaller root of |dr + dv t| = sigma, computed in the numerically stable form.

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

#[cfg(test)]
mod tests {
    use super::*;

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
