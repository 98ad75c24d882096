//! Prediction: a disk's next interaction (pair contact by the cell scan, walls, lid, floor) and
//! its next cell crossing, and scheduling the earlier of the two in the queue.

use super::super::base::BaseContact;
use super::super::cells::NONE;
use super::super::flight::{fall_delay, rise_delay, time_to_fall, time_to_rise};
use super::super::predict::{contact_delay, predict_disk_disk};
use super::super::queue::EventQueue;
use super::super::select::{pick, pick_u32};
use super::records::{FloorModel, Kind, Schedule};
use super::{nearest_image, Engine};

impl<const PX: bool, const PZ: bool, Q: EventQueue, const BF: bool> Engine<PX, PZ, Q, BF> {
    /// The separation and relative velocity of disk `i` (at (x, z, vx, vz) now) from disk `j`
    /// now, nearest periodic image, and their contact distance.
    #[inline(always)]
    pub(super) fn relative(&self, i: usize, j: u32, p: (f64, f64, f64, f64)) -> [f64; 5] {
        let (x, z, vx, vz) = p;
        let d = &self.disks[j as usize];
        let dt = self.now - d.t;
        let mut dx = x - (d.x + d.vx * dt);
        let mut dz = z - (d.z + d.vz * dt - 0.5 * self.g * dt * dt);
        let dvz = vz - (d.vz - self.g * dt);
        if PX {
            dx = nearest_image(dx, self.lx);
        }
        if PZ {
            dz = nearest_image(dz, self.lz);
        }
        [dx, dz, vx - d.vx, dvz, self.disks[i].radius + d.radius]
    }

    /// Keeps in `best` the earlier of itself and the contact of disk `i` (at `p` now) with disk
    /// `j`. The strict comparison keeps the first of equal times.
    #[inline(always)]
    pub(super) fn consider(
        &self,
        i: usize,
        j: u32,
        p: (f64, f64, f64, f64),
        best: &mut (f64, u32),
    ) {
        let [dx, dz, dvx, dvz, sigma] = self.relative(i, j, p);
        let t = self.now + contact_delay(dx, dz, dvx, dvz, sigma);
        // As a branch, this comparison is mispredicted about half the time.
        let better = t < best.0;
        *best = (pick(better, t, best.0), pick_u32(better, j, best.1));
    }

    /// Earliest contact of disk `i` with the disks in `cells`: `gather_cells`, or for large N
    /// `walk_cells` (see `EngineOptions::branch_free_below`).
    #[inline(always)]
    pub(super) fn scan_cells<const K: usize>(
        &self,
        i: usize,
        cells: [usize; K],
        p: (f64, f64, f64, f64),
        best: &mut (f64, u32),
    ) {
        if BF {
            self.gather_cells(i, cells, p, best)
        } else {
            self.walk_cells(i, cells, p, best)
        }
    }

    /// `gather_cells` with branches: each cell's list followed, and only approaching pairs
    /// solved. The same contacts; of equal times the first in cell order wins.
    #[inline(always)]
    pub(super) fn walk_cells<const K: usize>(
        &self,
        i: usize,
        cells: [usize; K],
        p: (f64, f64, f64, f64),
        best: &mut (f64, u32),
    ) {
        for c in cells {
            let mut j = self.cells.first(c);
            while j != NONE {
                if j as usize != i {
                    let [dx, dz, dvx, dvz, sigma] = self.relative(i, j, p);
                    if let Some(tau) = predict_disk_disk(dx, dz, dvx, dvz, sigma) {
                        let t = self.now + tau;
                        if t < best.0 {
                            *best = (t, j);
                        }
                    }
                }
                j = self.cells.next_in_cell(j);
            }
        }
    }

    /// Earliest contact of disk `i` with the disks in `cells`. The first disk of every cell is
    /// gathered without a branch (cells hold about 0.4 disks at area fraction 0.3, so whether a
    /// cell is empty is a coin toss to the branch predictor), the rarer further ones by a loop.
    /// Candidates are considered heads first, then the rest cell by cell; of equal times the
    /// first considered wins.
    #[inline(always)]
    pub(super) fn gather_cells<const K: usize>(
        &self,
        i: usize,
        cells: [usize; K],
        p: (f64, f64, f64, f64),
        best: &mut (f64, u32),
    ) {
        let mut heads = [NONE; K];
        let mut second = [NONE; K];
        let mut n = 0;
        let me = i as u32;
        for k in 0..K {
            let h = self.cells.first(cells[k]);
            heads[n] = h;
            n += ((h != NONE) & (h != me)) as usize;
            second[k] = self.cells.next_or_none(h);
        }
        for &j in &heads[..n] {
            self.consider(i, j, p, best);
        }
        for &h in &second {
            let mut j = h;
            while j != NONE {
                if j != me {
                    self.consider(i, j, p, best);
                }
                j = self.cells.next_in_cell(j);
            }
        }
    }

    /// Next crossing of disk `i` out of its cell: (time, direction). No crossing towards a wall
    /// (the wall's event takes over there). Every way out is computed and the earliest chosen
    /// without branches: the signs of a disk's velocity are coin tosses to the branch predictor.
    #[inline]
    pub(super) fn predict_crossing(&self, i: usize, p: (f64, f64, f64, f64)) -> (f64, u8) {
        let (x, z, vx, vz) = p;
        let c = &self.cells;
        let (cx, cz) = c.of(i);
        let x_lo = c.x0 + cx as f64 * c.wx;
        let z_lo = c.z0 + cz as f64 * c.wz;
        let right = (vx > 0.0) & (PX || cx + 1 < c.ncx);
        let left = (vx < 0.0) & (PX || cx > 0);
        let t_right = ((x_lo + c.wx - x) / vx).max(0.0);
        let t_left = ((x - x_lo) / -vx).max(0.0);
        let tx = pick(right, t_right, pick(left, t_left, f64::INFINITY));
        let up = pick(
            PZ || cz + 1 < c.ncz,
            rise_delay(z_lo + c.wz - z, vz, self.g),
            f64::INFINITY,
        );
        let down = pick(
            PZ || cz > 0,
            fall_delay(z - z_lo, vz, self.g),
            f64::INFINITY,
        );
        // Up if the disk reaches the cell's top, else down (if it can come down).
        let rises = up < f64::INFINITY;
        let tz = pick(rises, up, down);
        let vertical = tz < tx;
        let dir = pick_u32(vertical, pick_u32(rises, 3, 2), right as u32);
        (self.now + pick(vertical, tz, tx), dir as u8)
    }

    /// Walls and lid reachable from disk `i`'s cell, earlier than `best`.
    #[inline]
    pub(super) fn predict_walls(&self, i: usize, p: (f64, f64, f64, f64), best: &mut (f64, Kind)) {
        let (x, z, vx, vz) = p;
        let a = self.disks[i].radius;
        let (cx, cz) = self.cells.of(i);
        if !PX {
            if cx == 0 && vx < 0.0 {
                let t = self.now + ((x - a) / -vx).max(0.0);
                if t < best.0 {
                    *best = (t, Kind::WallLeft);
                }
            }
            if cx + 1 == self.cells.ncx && vx > 0.0 {
                let t = self.now + ((self.lx - a - x) / vx).max(0.0);
                if t < best.0 {
                    *best = (t, Kind::WallRight);
                }
            }
        }
        if !PZ && cz + 1 == self.cells.ncz {
            if let Some(tau) = time_to_rise(self.lz - a - z, vz, self.g) {
                let t = self.now + tau;
                if t < best.0 {
                    *best = (t, Kind::Lid);
                }
            }
        }
    }

    /// The floor contact of disk `i`, searched up to `horizon`, if its cell is near the floor.
    #[inline]
    pub(super) fn predict_floor(
        &mut self,
        i: usize,
        p: (f64, f64, f64, f64),
        horizon: f64,
        best: &mut (f64, Kind),
    ) {
        let cz = self.cells.row_of(i);
        if cz >= self.floor_rows {
            return;
        }
        let a = self.disks[i].radius;
        let (_, z, _, vz) = p;
        match &self.floor {
            Some(FloorModel::Vibrating(b)) => {
                let (contact, steps) = b.search_disk_base(z, vz, a, self.g, self.now, horizon);
                self.tally.floor_searches += 1;
                self.tally.floor_steps += steps as u64;
                match contact {
                    BaseContact::At(t) => *best = (t, Kind::Floor),
                    BaseContact::Recheck(t) => *best = (t, Kind::Recheck),
                    BaseContact::None => {}
                }
            }
            Some(FloorModel::Thermal { .. }) => {
                if let Some(tau) = time_to_fall(z - a, vz, self.g) {
                    let t = self.now + tau;
                    if t < horizon {
                        *best = (t, Kind::Floor);
                    }
                }
            }
            None => {}
        }
    }

    /// Predicts everything for disk `i` from scratch and schedules it.
    pub(super) fn predict(&mut self, i: usize) {
        let p = self.at(i, self.now);
        let (cx, cz) = self.cells.of(i);
        let mut pair = (f64::INFINITY, NONE);
        let ncx = self.cells.ncx;
        if cx > 0 && cx + 1 < ncx && cz > 0 && cz + 1 < self.cells.ncz {
            // NOTE: interior cells (most of them) index their neighbours directly, without the
            // wrap and wall tests of the general path.
            let b = self.cells.index(cx - 1, cz - 1);
            let (m, t) = (b + ncx, b + 2 * ncx);
            let around = [b, b + 1, b + 2, m, m + 1, m + 2, t, t + 1, t + 2];
            self.scan_cells(i, around, p, &mut pair);
        } else {
            // At the edges: wrapped neighbours, and the empty cell beyond a wall.
            let mut around = [self.cells.empty_cell(); 9];
            for (k, dz) in (-1..=1isize).enumerate() {
                let Some(row) = self.cells.row(cz, dz) else {
                    continue;
                };
                for (l, dx) in (-1..=1isize).enumerate() {
                    if let Some(col) = self.cells.column(cx, dx) {
                        around[3 * k + l] = self.cells.index(col, row);
                    }
                }
            }
            self.scan_cells(i, around, p, &mut pair);
        }
        // The scan only ever stores a partner with a finite time: no partner, infinite time.
        let mut best = (
            pair.0,
            if pair.1 != NONE {
                Kind::Pair
            } else {
                Kind::None
            },
        );
        self.predict_walls(i, p, &mut best);
        let (t_cross, dir) = self.predict_crossing(i, p);
        self.predict_floor(i, p, best.0.min(t_cross), &mut best);
        let partner = if best.1 == Kind::Pair { pair.1 } else { NONE };
        self.schedule(i, best.0, best.1, partner, t_cross, dir);
    }

    #[inline(always)]
    pub(super) fn schedule(
        &mut self,
        i: usize,
        t_int: f64,
        kind: Kind,
        partner: u32,
        t_cross: f64,
        cross_dir: u8,
    ) {
        let partner_count = if partner != NONE {
            self.books[partner as usize].count
        } else {
            0
        };
        self.books[i].set_sched(Schedule {
            t_int,
            t_cross,
            partner,
            partner_count,
            kind,
            cross_dir,
        });
        self.queue.set(i, t_int.min(t_cross));
    }
}
