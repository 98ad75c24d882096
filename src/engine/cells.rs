//! The cell grid: cells at least one largest diameter wide, so that a disk can only touch disks
//! in its own and the eight neighbouring cells; each cell holds an intrusive doubly linked list.

use super::hilbert::hilbert_index;
use super::prefetch::prefetch;

pub const NONE: u32 = u32::MAX;

/// Where a disk is filed: its cell's column and row, and its neighbours in the cell's list, side
/// by side so that filing or looking up a disk touches one place (16 bytes, four to a cache line).
// NOTE: stored rather than computed, the column and row save two integer divisions per lookup
// (~10% of the event loop); the cell's index is a multiply-add away, so it is not stored.
#[derive(Clone, Copy, Debug)]
pub struct Link {
    pub next: u32,
    pub prev: u32,
    /// The column and row of the cell the disk is filed in (its logical cell; within round-off
    /// of its position).
    pub col: u32,
    pub row: u32,
}

const UNFILED: Link = Link {
    next: NONE,
    prev: NONE,
    col: 0,
    row: 0,
};

/// Geometry of the grid and the lists of disks per cell.
#[derive(Clone, Debug)]
pub struct CellGrid {
    pub ncx: usize,
    pub ncz: usize,
    pub x0: f64,
    pub z0: f64,
    pub wx: f64,
    pub wz: f64,
    pub periodic_x: bool,
    pub periodic_z: bool,
    head: Vec<u32>,
    links: Vec<Link>,
}

/// Columns and rows of a grid over `lx` x `lz` whose cells are at least `min_width` wide and
/// at most about `max_cells` in all: the width grows by a quarter until the count fits.
pub(crate) fn grid_shape(lx: f64, lz: f64, min_width: f64, max_cells: usize) -> (usize, usize) {
    let mut width = min_width;
    loop {
        let ncx = ((lx / width).floor() as usize).max(1);
        let ncz = ((lz / width).floor() as usize).max(1);
        if ncx.saturating_mul(ncz) <= max_cells.max(1) {
            return (ncx, ncz);
        }
        width *= 1.25;
    }
}

impl CellGrid {
    /// A grid over [x0, x0 + lx) x [z0, z0 + lz) with cells at least `min_width` wide,
    /// and at most about `max_cells` cells in all.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        n: usize,
        x0: f64,
        lx: f64,
        z0: f64,
        lz: f64,
        min_width: f64,
        periodic_x: bool,
        periodic_z: bool,
        max_cells: usize,
    ) -> CellGrid {
        let (ncx, ncz) = grid_shape(lx, lz, min_width * (1.0 + 1e-9), max_cells);
        CellGrid {
            ncx,
            ncz,
            x0,
            z0,
            wx: lx / ncx as f64,
            wz: lz / ncz as f64,
            periodic_x,
            periodic_z,
            // One more than the cells: the last stays empty (`empty_cell`).
            head: vec![NONE; ncx * ncz + 1],
            // One more than the disks: the last is never filed, so that `next_or_none`
            // can read a link for NONE.
            links: vec![UNFILED; n + 1],
        }
    }

    #[inline]
    pub fn index(&self, cx: usize, cz: usize) -> usize {
        cz * self.ncx + cx
    }

    /// The column and row a position falls in (clamped to the grid).
    pub fn locate(&self, x: f64, z: f64) -> (usize, usize) {
        let cx = (((x - self.x0) / self.wx).floor().max(0.0) as usize).min(self.ncx - 1);
        let cz = (((z - self.z0) / self.wz).floor().max(0.0) as usize).min(self.ncz - 1);
        (cx, cz)
    }

    /// Column and row of disk `i`'s cell.
    #[inline(always)]
    pub fn of(&self, i: usize) -> (usize, usize) {
        let l = &self.links[i];
        (l.col as usize, l.row as usize)
    }

    /// Row of disk `i`'s cell.
    #[inline(always)]
    pub fn row_of(&self, i: usize) -> usize {
        self.links[i].row as usize
    }

    pub fn clear(&mut self) {
        self.head.fill(NONE);
        self.links.fill(UNFILED);
    }

    #[inline]
    pub fn insert(&mut self, i: usize, cx: usize, cz: usize) {
        let c = self.index(cx, cz);
        let h = self.head[c];
        self.links[i] = Link {
            next: h,
            prev: NONE,
            col: cx as u32,
            row: cz as u32,
        };
        if h != NONE {
            self.links[h as usize].prev = i as u32;
        }
        self.head[c] = i as u32;
    }

    #[inline]
    pub fn remove(&mut self, i: usize) {
        let Link {
            next,
            prev,
            col,
            row,
        } = self.links[i];
        if prev != NONE {
            self.links[prev as usize].next = next;
        } else {
            let c = self.index(col as usize, row as usize);
            self.head[c] = next;
        }
        if next != NONE {
            self.links[next as usize].prev = prev;
        }
    }

    /// A cell that never holds a disk: what a scan of a fixed number of cells reads in place
    /// of a neighbour beyond a wall.
    #[inline(always)]
    pub fn empty_cell(&self) -> usize {
        self.head.len() - 1
    }

    #[inline]
    pub fn first(&self, c: usize) -> u32 {
        self.head[c]
    }

    #[inline]
    pub fn next_in_cell(&self, i: u32) -> u32 {
        self.links[i as usize].next
    }

    /// As `next_in_cell`, and NONE after NONE: a read, without a branch, for scans that do not
    /// know whether they hold a disk.
    #[inline(always)]
    pub fn next_or_none(&self, i: u32) -> u32 {
        let unfiled = (self.links.len() - 1) as u32;
        self.links[i.min(unfiled) as usize].next
    }

    /// Each cell's rank along the Hilbert curve over the smallest power-of-two square that holds
    /// the grid (0 .. ncx * ncz, indexed like `index`): an order of the cells in which the cells
    /// around any cell come close together.
    pub fn curve_ranks(&self) -> Vec<u32> {
        let side = self.ncx.max(self.ncz).next_power_of_two();
        let bits = side.trailing_zeros();
        let mut cells: Vec<(u64, u32)> = (0..self.ncz)
            .flat_map(|cz| (0..self.ncx).map(move |cx| (cx, cz)))
            .map(|(cx, cz)| {
                let d = hilbert_index(bits, cx as u32, cz as u32);
                (d, self.index(cx, cz) as u32)
            })
            .collect();
        cells.sort_unstable();
        let mut rank = vec![0u32; cells.len()];
        for (r, &(_, c)) in cells.iter().enumerate() {
            rank[c as usize] = r as u32;
        }
        rank
    }

    /// Starts loading disk `i`'s link.
    #[inline(always)]
    pub fn prefetch_link(&self, i: usize) {
        prefetch(&self.links[i]);
    }

    /// Starts loading the heads of the cells around disk `i`'s (the three rows at its column;
    /// clamped at the grid's edges, where a wrapped row is left to the scan itself).
    #[inline(always)]
    pub fn prefetch_around(&self, i: usize) {
        let Link { col, row, .. } = self.links[i];
        let (cx, cz) = (col as usize, row as usize);
        for r in [cz.saturating_sub(1), cz, (cz + 1).min(self.ncz - 1)] {
            prefetch(&self.head[self.index(cx, r)]);
        }
    }

    /// Column `cx + d` (d in -1..=1), wrapped when periodic, None past a wall.
    #[inline]
    pub fn column(&self, cx: usize, d: isize) -> Option<usize> {
        shift(cx, d, self.ncx, self.periodic_x)
    }

    /// Row `cz + d` (d in -1..=1), wrapped when periodic, None past the floor or lid.
    #[inline]
    pub fn row(&self, cz: usize, d: isize) -> Option<usize> {
        shift(cz, d, self.ncz, self.periodic_z)
    }
}

#[inline]
fn shift(c: usize, d: isize, n: usize, periodic: bool) -> Option<usize> {
    let k = c as isize + d;
    if k >= 0 && (k as usize) < n {
        Some(k as usize)
    } else if periodic {
        Some(k.rem_euclid(n as isize) as usize)
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_are_at_least_one_diameter() {
        let g = CellGrid::new(10, 0.0, 10.5, -0.5, 20.0, 1.0, false, false, 1 << 20);
        assert_eq!((g.ncx, g.ncz), (10, 19));
        assert!(g.wx >= 1.0 && g.wz >= 1.0);
        let g = CellGrid::new(10, 0.0, 100.0, 0.0, 100.0, 1.0, false, false, 100);
        assert!(g.ncx * g.ncz <= 100 && g.wx >= 1.0);
    }

    #[test]
    fn lists_insert_and_remove() {
        let mut g = CellGrid::new(4, 0.0, 3.5, 0.0, 3.5, 1.0, true, false, 100);
        for i in 0..4 {
            let (cx, cz) = g.locate(0.5 + (i % 2) as f64, 0.5);
            g.insert(i, cx, cz);
        }
        g.remove(2);
        let mut seen = vec![];
        let mut k = g.first(0);
        while k != NONE {
            seen.push(k);
            k = g.next_in_cell(k);
        }
        assert_eq!(seen, vec![0]);
        assert_eq!(g.first(g.empty_cell()), NONE);
        assert_eq!(g.empty_cell(), g.ncx * g.ncz);
        // Disks 1 and 3 share cell 1 (3 filed last, so first); NONE follows NONE.
        let c1 = g.index(1, 0);
        assert_eq!(g.first(c1), 3);
        assert_eq!(g.next_or_none(3), 1);
        assert_eq!(g.next_or_none(1), NONE);
        assert_eq!(g.next_or_none(NONE), NONE);
        assert_eq!(g.column(0, -1), Some(2));
        assert_eq!(g.row(0, -1), None);
        assert_eq!(g.locate(-5.0, 99.0), (0, 2));
        assert_eq!(g.of(3), (1, 0));
    }

    #[test]
    fn curve_ranks_order_every_cell_once_with_side_steps() {
        // 5 x 3 cells: the curve over the 8 x 8 square, restricted to the grid. Every rank once;
        // the first cell is the corner (0, 0); and within a 4 x 4 quadrant that lies wholly in the
        // grid, consecutive ranks are side neighbours.
        let g = CellGrid::new(1, 0.0, 5.5, 0.0, 3.5, 1.0, false, false, 100);
        assert_eq!((g.ncx, g.ncz), (5, 3));
        let rank = g.curve_ranks();
        let mut seen = rank.clone();
        seen.sort_unstable();
        assert_eq!(seen, (0..15).collect::<Vec<u32>>());
        assert_eq!(rank[g.index(0, 0)], 0);
        let g = CellGrid::new(1, 0.0, 8.5, 0.0, 8.5, 1.0, false, false, 100);
        let rank = g.curve_ranks();
        let mut by_rank = vec![(0, 0); 64];
        for cz in 0..8 {
            for cx in 0..8 {
                by_rank[rank[g.index(cx, cz)] as usize] = (cx, cz);
            }
        }
        for w in by_rank.windows(2) {
            assert_eq!(w[0].0.abs_diff(w[1].0) + w[0].1.abs_diff(w[1].1), 1);
        }
    }
}
