//! The Hilbert curve over a 2^k x 2^k grid: an order of the cells in which consecutive cells are
//! always side by side, and cells close on the curve are close in the plane. The engine numbers
//! its disks in this order of their cells (`CellGrid::curve_ranks`), so that the disks around any
//! disk sit in a few nearby stretches of memory, whichever way the neighbour lies.

/// Position of cell (x, y) along the Hilbert curve over the grid of side 2^`bits`
/// (x, y < 2^bits). The curve starts at (0, 0) and ends at (2^bits - 1, 0).
pub fn hilbert_index(bits: u32, x: u32, y: u32) -> u64 {
    debug_assert!(bits <= 31 && (x as u64) < 1 << bits && (y as u64) < 1 << bits);
    let (mut x, mut y) = (x as u64, y as u64);
    let mut d = 0u64;
    let mut s = if bits == 0 { 0 } else { 1u64 << (bits - 1) };
    while s > 0 {
        // Which quadrant of the current square of side 2s: its rank along the curve is
        // 0 (lower left), 1 (upper left), 2 (upper right), 3 (lower right).
        let rx = (x & s != 0) as u64;
        let ry = (y & s != 0) as u64;
        d += s * s * ((3 * rx) ^ ry);
        // Into the quadrant's own frame: the lower quadrants are the curve turned by a quarter
        // (transposed, and mirrored for the lower right one); the upper ones are the curve as is.
        if ry == 0 {
            if rx == 1 {
                x = s - 1 - (x & (s - 1));
                y = s - 1 - (y & (s - 1));
            }
            std::mem::swap(&mut x, &mut y);
        }
        x &= s - 1;
        y &= s - 1;
        s >>= 1;
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curve(bits: u32) -> Vec<(u32, u32)> {
        let side = 1u32 << bits;
        let mut cells = vec![(u32::MAX, u32::MAX); (side * side) as usize];
        for x in 0..side {
            for y in 0..side {
                let d = hilbert_index(bits, x, y) as usize;
                assert_eq!(cells[d], (u32::MAX, u32::MAX), "index {d} given twice");
                cells[d] = (x, y);
            }
        }
        cells
    }

    #[test]
    fn visits_every_cell_once_stepping_to_a_side_neighbour() {
        for bits in 0..=6 {
            let cells = curve(bits);
            assert_eq!(cells[0], (0, 0));
            assert_eq!(*cells.last().unwrap(), ((1 << bits) - 1, 0));
            for w in cells.windows(2) {
                let (a, b) = (w[0], w[1]);
                let step = a.0.abs_diff(b.0) + a.1.abs_diff(b.1);
                assert_eq!(step, 1, "{a:?} -> {b:?} at bits = {bits}");
            }
        }
    }

    #[test]
    fn the_first_order_curve_is_a_cup() {
        assert_eq!(curve(1), vec![(0, 0), (0, 1), (1, 1), (1, 0)]);
    }

    #[test]
    fn each_quadrant_is_a_quarter_of_the_curve() {
        // The self-similarity the locality rests on: a quadrant's cells are one contiguous
        // quarter of the indices.
        let bits = 5;
        let half = 1 << (bits - 1);
        for (qx, qy) in [(0, 0), (0, 1), (1, 1), (1, 0)] {
            let mut ds: Vec<u64> = (0..half)
                .flat_map(|x| (0..half).map(move |y| (x, y)))
                .map(|(x, y)| hilbert_index(bits, qx * half + x, qy * half + y))
                .collect();
            ds.sort_unstable();
            let first = ds[0];
            assert_eq!(first % (half as u64 * half as u64), 0);
            assert!(ds.windows(2).all(|w| w[1] == w[0] + 1));
        }
    }
}
