//! Events: the loop that pops the queue, and what each event does: a cell crossing (new
//! neighbours only), a pair collision, a wall, lid or floor collision; the runner-up prefetch.

use rand::Rng;

use super::super::cells::NONE;
use super::super::error::EngineError;
use super::super::init::gaussian_pair;
use super::super::prefetch::prefetch;
use super::super::queue::EventQueue;
use super::super::select::pick_usize;
use super::records::{FloorModel, Kind, Schedule};
use super::{nearest_image, Engine};

impl<const PX: bool, const PZ: bool, Q: EventQueue, const BF: bool> Engine<PX, PZ, Q, BF> {
    /// Processes events strictly before relative time `stop`.
    // `!(t < stop)` also stops on a NaN time, which `t >= stop` would not.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub(super) fn run_events(&mut self, stop: f64) -> Result<(), EngineError> {
        loop {
            let (i, t) = self.queue.min();
            if !(t < stop) {
                return Ok(());
            }
            self.now = t;
            self.events += 1;
            self.epoch_events += 1;
            if self.epoch_events > self.budget / 2 {
                self.disk_events[i] += 1;
            }
            if self.epoch_events > self.budget {
                return Err(self.runaway());
            }
            // The next event's disk is loaded while this one is processed: most often it is
            // the runner-up of the queue.
            let ahead = if self.lookahead {
                let r = self.queue.runner_up();
                self.prefetch_records(r);
                r
            } else {
                0
            };
            self.process(i)?;
            if self.lookahead {
                self.prefetch_surroundings(ahead);
            }
        }
    }

    /// Starts loading disk `i`'s own records.
    #[inline(always)]
    pub(super) fn prefetch_records(&self, i: usize) {
        prefetch(&self.books[i]);
        prefetch(&self.disks[i]);
        self.cells.prefetch_link(i);
        self.queue.prefetch(i);
    }

    /// Starts loading what disk `i`'s next event will read beyond its own records: the heads of
    /// the cells around it, and a partner's records. Reads `i`'s records, which
    /// `prefetch_records` asked for one event earlier.
    #[inline(always)]
    pub(super) fn prefetch_surroundings(&self, i: usize) {
        self.cells.prefetch_around(i);
        let b = &self.books[i];
        if b.t_int < b.t_cross && b.partner != NONE {
            self.prefetch_records(b.partner as usize);
            prefetch(&self.recent[i]);
            prefetch(&self.recent[b.partner as usize]);
        }
    }

    /// Processes the event at the head of the queue, disk `i`'s, at the clock.
    #[inline(always)]
    pub(super) fn process(&mut self, i: usize) -> Result<(), EngineError> {
        let s = self.books[i].sched();
        if s.t_cross <= s.t_int {
            self.tally.crossing += 1;
            self.cross(i, s.cross_dir);
            return Ok(());
        }
        match s.kind {
            Kind::Pair => {
                let j = s.partner as usize;
                if self.books[j].count != s.partner_count {
                    self.accounts.stale_events += 1;
                    self.tally.stale += 1;
                    self.predict(i);
                } else {
                    self.tally.pair += 1;
                    self.collide_pair(i, j)?;
                    self.predict(i);
                    self.predict(j);
                    if self.options.check {
                        self.check_disk(i)?;
                        self.check_disk(j)?;
                    }
                }
            }
            Kind::Recheck => {
                self.tally.recheck += 1;
                self.predict(i);
            }
            Kind::None => {
                unreachable!("a disk with no event is never at the head of the queue")
            }
            wall => {
                self.collide_boundary(i, wall)?;
                self.predict(i);
                if self.options.check {
                    self.check_disk(i)?;
                }
            }
        }
        Ok(())
    }

    pub(super) fn cross(&mut self, i: usize, dir: u8) {
        self.accounts.cell_crossings += 1;
        let (cx, cz) = self.cells.of(i);
        // A table, not a match: the direction is a coin toss to the branch predictor.
        const STEP: [(isize, isize); 4] = [(-1, 0), (1, 0), (0, -1), (0, 1)];
        let (dx, dz) = STEP[dir as usize & 3];
        let (ncx, ncz) = (self.cells.ncx, self.cells.ncz);
        let ncxi = cx as isize + dx;
        let nczi = cz as isize + dz;
        // Wrapping through a periodic boundary shifts the disk's reference point by a period.
        if PX && ncxi < 0 {
            self.disks[i].x += self.lx;
        } else if PX && ncxi >= ncx as isize {
            self.disks[i].x -= self.lx;
        }
        if PZ && nczi < 0 {
            self.disks[i].z += self.lz;
        } else if PZ && nczi >= ncz as isize {
            self.disks[i].z -= self.lz;
        }
        let wrap = |k: isize, n: usize| {
            if k < 0 {
                n - 1
            } else if k as usize >= n {
                0
            } else {
                k as usize
            }
        };
        let ncx_new = wrap(ncxi, ncx);
        let ncz_new = wrap(nczi, ncz);
        self.cells.remove(i);
        self.cells.insert(i, ncx_new, ncz_new);
        let p = self.at(i, self.now);
        let (t_cross, cross_dir) = self.predict_crossing(i, p);
        // The cells that just became adjacent: one row or column further in the direction of motion.
        let mut pair = (f64::INFINITY, NONE);
        let (fx, fz) = (ncx_new as isize + 2 * dx, ncz_new as isize + 2 * dz);
        let interior = fx >= 1 && fz >= 1 && (fx as usize) + 1 < ncx && (fz as usize) + 1 < ncz;
        if interior {
            // The three new cells are a row or column of the interior: index them directly.
            let (ax, az) = (
                (ncx_new as isize + dx) as usize,
                (ncz_new as isize + dz) as usize,
            );
            // A column (moving sideways) or a row, centred on (ax, az).
            let step = pick_usize(dx != 0, ncx, 1);
            let first = self.cells.index(ax, az) - step;
            self.scan_cells(i, [first, first + step, first + 2 * step], p, &mut pair);
        } else {
            let mut fresh = [self.cells.empty_cell(); 3];
            for (slot, k) in fresh.iter_mut().zip(-1..=1isize) {
                let cell = if dx != 0 {
                    self.cells
                        .column(ncx_new, dx)
                        .zip(self.cells.row(ncz_new, k))
                } else {
                    self.cells
                        .column(ncx_new, k)
                        .zip(self.cells.row(ncz_new, dz))
                };
                if let Some((col, row)) = cell {
                    *slot = self.cells.index(col, row);
                }
            }
            self.scan_cells(i, fresh, p, &mut pair);
        }
        let s = self.books[i].sched();
        let mut best = (s.t_int, s.kind);
        let mut fresh_pair = NONE;
        if pair.0 < best.0 {
            best = (pair.0, Kind::Pair);
            fresh_pair = pair.1;
        }
        let before = best.0;
        self.predict_walls(i, p, &mut best);
        self.predict_floor(i, p, best.0.min(t_cross), &mut best);
        if best.0 == s.t_int && best.1 == s.kind && fresh_pair == NONE {
            // The old interaction stands, with the partner counter it was predicted against.
            self.books[i].set_sched(Schedule {
                t_cross,
                cross_dir,
                ..s
            });
            self.queue.set(i, s.t_int.min(t_cross));
        } else {
            let partner = if best.0 == before && best.1 == Kind::Pair {
                fresh_pair
            } else {
                NONE
            };
            self.schedule(i, best.0, best.1, partner, t_cross, cross_dir);
        }
    }

    pub(super) fn collide_pair(&mut self, i: usize, j: usize) -> Result<(), EngineError> {
        self.bring_to_now(i);
        self.bring_to_now(j);
        let (di, dj) = (self.disks[i], self.disks[j]);
        let mut dx = di.x - dj.x;
        let mut dz = di.z - dj.z;
        if PX {
            dx = nearest_image(dx, self.lx);
        }
        if PZ {
            dz = nearest_image(dz, self.lz);
        }
        let r2 = dx * dx + dz * dz;
        let dist = r2.sqrt();
        // b = V_n |d|: the normal is never normalised (see the impulse below).
        let b = (di.vx - dj.vx) * dx + (di.vz - dj.vz) * dz;
        let vn = b / dist;
        let now = self.now;
        for k in [i, j] {
            let recent = &mut self.recent[k];
            if now - recent.last_collision < self.options.collapse_window {
                recent.rapid += 1;
                if recent.rapid > self.options.collapse_count {
                    return Err(EngineError::InelasticCollapse {
                        disks: vec![self.ext[i] as usize, self.ext[j] as usize],
                        count: recent.rapid as u64,
                        window: self.options.collapse_window,
                        time: self.time + now,
                    });
                }
            } else {
                recent.rapid = 0;
            }
        }
        let elastic_by_tc = self.tc > 0.0
            && (now - self.recent[i].last_collision < self.tc
                || now - self.recent[j].last_collision < self.tc);
        for k in [i, j] {
            self.recent[k].last_collision = now;
            let book = &mut self.books[k];
            book.count = book.count.wrapping_add(1);
        }
        self.accounts.pair_collisions += 1;
        if vn >= 0.0 {
            // Touching and already separating (round-off at a grazing contact): nothing to do.
            return Ok(());
        }
        let alpha = if elastic_by_tc {
            self.accounts.tc_elastic += 1;
            1.0
        } else {
            self.restitution
                .alpha(self.books[i].species, self.books[j].species, vn)
        };
        let (mi, mj) = (self.mass(i), self.mass(j));
        let mu = mi * mj / (mi + mj);
        let impulse = -(1.0 + alpha) * mu * vn;
        // NOTE: the impulse is applied along d / |d|^2 rather than a rounded unit normal: the
        // rounding of d / |d| made the elastic energy drift upwards by ~1.5e-19 per collision
        // (docs/VALIDATION.md); the projection b d / |d|^2 has no such bias.
        let k = -(1.0 + alpha) * mu * b / r2;
        let (ki, kj) = (k / mi, k / mj);
        let a = &mut self.disks[i];
        a.vx += ki * dx;
        a.vz += ki * dz;
        let d = &mut self.disks[j];
        d.vx -= kj * dx;
        d.vz -= kj * dz;
        let lost = 0.5 * mu * vn * vn * (1.0 - alpha * alpha);
        self.accounts.dissipated += lost;
        self.accounts.virial += dist * impulse;
        let (a, d) = (self.disks[i], self.disks[j]);
        if let Some(p) = &mut self.pair_energy {
            let energy = |m: f64, vx: f64, vz: f64| 0.5 * m * (vx * vx + vz * vz);
            p.record(
                di.z,
                dj.z,
                energy(mi, a.vx, a.vz) - energy(mi, di.vx, di.vz),
                energy(mj, d.vx, d.vz) - energy(mj, dj.vx, dj.vz),
                lost,
                dist * impulse,
            );
        }
        if !(a.vx.is_finite() && a.vz.is_finite() && d.vx.is_finite() && d.vz.is_finite()) {
            return Err(EngineError::NonFinite {
                site: "pair collision",
                disk: self.ext[i] as usize,
                time: self.time + now,
            });
        }
        Ok(())
    }

    pub(super) fn collide_boundary(&mut self, i: usize, kind: Kind) -> Result<(), EngineError> {
        self.bring_to_now(i);
        self.books[i].count = self.books[i].count.wrapping_add(1);
        let m = self.mass(i);
        let now = self.now;
        match kind {
            Kind::WallLeft | Kind::WallRight => {
                self.disks[i].vx = -self.disks[i].vx;
                self.accounts.wall_collisions += 1;
                self.tally.wall += 1;
            }
            Kind::Lid => {
                let vz = self.disks[i].vz;
                self.disks[i].vz = -vz;
                self.accounts.lid_impulse += 2.0 * m * vz.abs();
                self.accounts.lid_collisions += 1;
                self.tally.lid += 1;
            }
            Kind::Floor => {
                let (vx, vz) = (self.disks[i].vx, self.disks[i].vz);
                let (vx_new, vz_new) = match &self.floor {
                    Some(FloorModel::Vibrating(b)) => {
                        (vx, b.collide(now, vz, self.disks[i].radius, self.g))
                    }
                    Some(FloorModel::Thermal { temperature }) => {
                        // Re-emission from the flux-weighted Maxwellian: vz is Rayleigh distributed.
                        let sd = (temperature / m).sqrt();
                        let u: f64 = 1.0 - self.rng.gen::<f64>();
                        let vz_new = sd * (-2.0 * u.ln()).sqrt();
                        let (gx, _) = gaussian_pair(&mut self.rng);
                        (sd * gx, vz_new)
                    }
                    None => unreachable!("no floor events without a floor"),
                };
                self.disks[i].vx = vx_new;
                self.disks[i].vz = vz_new;
                self.accounts.injected +=
                    0.5 * m * (vx_new * vx_new + vz_new * vz_new - vx * vx - vz * vz);
                self.accounts.floor_impulse += m * (vz_new - vz);
                self.accounts.floor_collisions += 1;
                self.tally.floor += 1;
                if !(vz_new.is_finite() && vx_new.is_finite()) {
                    return Err(EngineError::NonFinite {
                        site: "floor collision",
                        disk: self.ext[i] as usize,
                        time: self.time + now,
                    });
                }
            }
            _ => unreachable!(),
        }
        Ok(())
    }
}
