//! Epochs: moving every disk to the boundary, renumbering the disks along the Hilbert curve, and
//! rebuilding the cell lists and the queue from the disks alone (what makes a resumed run exact);
//! the runaway report of an epoch that used up its event budget.

use std::f64::consts::TAU;

use super::super::error::EngineError;
use super::super::queue::EventQueue;
use super::records::{FloorModel, UNSCHEDULED};
use super::Engine;

impl<const PX: bool, const PZ: bool, Q: EventQueue, const BF: bool> Engine<PX, PZ, Q, BF> {
    /// Renumbers the disks cell by cell (cells along the Hilbert curve, `cell_rank`; by state
    /// index within a cell).
    pub(super) fn renumber(&mut self) {
        let n = self.disks.len();
        let ncells = self.cells.ncx * self.cells.ncz;
        // A counting sort over the disks in the state's order: stable, so within a cell the
        // order is the state's, whatever the engine's numbering was before.
        let mut start = vec![0u32; ncells + 1];
        let cell_of: Vec<u32> = self
            .int
            .iter()
            .map(|&i| {
                let d = &self.disks[i as usize];
                let (cx, cz) = self.cells.locate(d.x, d.z);
                let c = self.cell_rank[self.cells.index(cx, cz)] as usize;
                start[c + 1] += 1;
                c as u32
            })
            .collect();
        for c in 0..ncells {
            start[c + 1] += start[c];
        }
        let mut order = vec![0u32; n];
        for (&c, &i) in cell_of.iter().zip(&self.int) {
            let slot = &mut start[c as usize];
            order[*slot as usize] = i;
            *slot += 1;
        }
        // The disk with new index k is the one with old index order[k].
        fn permute<T: Copy>(v: &mut Vec<T>, order: &[u32]) {
            *v = order.iter().map(|&o| v[o as usize]).collect();
        }
        permute(&mut self.disks, &order);
        permute(&mut self.ext, &order);
        permute(&mut self.books, &order);
        permute(&mut self.recent, &order);
        for (k, &e) in self.ext.iter().enumerate() {
            self.int[e as usize] = k as u32;
        }
    }

    /// Rebuilds the cell lists and the queue from the disks alone (index order throughout),
    /// after renumbering them.
    pub(super) fn rebuild(&mut self) {
        self.renumber();
        self.cells.clear();
        for i in 0..self.disks.len() {
            let (x, z) = (self.disks[i].x, self.disks[i].z);
            let (cx, cz) = self.cells.locate(x, z);
            self.cells.insert(i, cx, cz);
        }
        for book in &mut self.books {
            book.set_sched(UNSCHEDULED);
            book.count = 0;
        }
        for recent in &mut self.recent {
            recent.rapid = 0;
        }
        self.disk_events.fill(0);
        self.epoch_events = 0;
        self.queue.clear();
        self.tally.rebuild_predictions += self.disks.len() as u64;
        for i in 0..self.disks.len() {
            self.predict(i);
        }
    }

    /// Moves every disk to relative time `tau`, starts a new epoch there, and rebuilds.
    pub(super) fn start_epoch_at(&mut self, tau: f64) -> Result<(), EngineError> {
        self.now = tau;
        for i in 0..self.disks.len() {
            self.bring_to_now(i);
            let d = &mut self.disks[i];
            d.t = 0.0;
            if PX {
                d.x = d.x.rem_euclid(self.lx);
            }
            if PZ {
                d.z = d.z.rem_euclid(self.lz);
            }
            if !(d.x.is_finite() && d.z.is_finite() && d.vx.is_finite() && d.vz.is_finite()) {
                return Err(EngineError::NonFinite {
                    site: "epoch boundary",
                    disk: self.ext[i] as usize,
                    time: self.time + tau,
                });
            }
            self.recent[i].last_collision -= tau;
        }
        if let Some(FloorModel::Vibrating(b)) = &mut self.floor {
            b.phase = (b.phase + b.omega * tau).rem_euclid(TAU);
        }
        self.time += tau;
        self.now = 0.0;
        self.rebuild();
        self.check_all_overlaps()
    }

    pub(super) fn runaway(&self) -> EngineError {
        let mut idx: Vec<usize> = (0..self.disks.len()).collect();
        idx.sort_by_key(|&i| std::cmp::Reverse(self.disk_events[i]));
        idx.truncate(5);
        // A bed settling at rest on the floor: its lowest disks hop at the contact tolerance and
        // knock the disks above them, ever faster as the bed loses its energy.
        let on_floor = idx
            .iter()
            .filter(|&&i| self.cells.row_of(i) < self.floor_rows)
            .count();
        let hint = if self.g > 0.0 && self.tc == 0.0 && 2 * on_floor > idx.len() {
            // NOTE: measured (tests/suite/extreme.rs, `dense_bed_*`): a nearly elastic bed at
            // area fraction 0.8 that stops here at t = 3.5 runs through with tc = 1e-3.
            "; the most active disks are on the floor, as in a dense bed coming to rest: the TC \
             cut-off `tc` (in [restitution] of a scene file, e.g. tc = 1e-3) keeps it running"
                .to_string()
        } else {
            String::new()
        };
        let idx = idx.into_iter().map(|i| self.ext[i] as usize).collect();
        EngineError::Runaway {
            events: self.epoch_events,
            budget: self.budget,
            time: self.time + self.now,
            disks: idx,
            hint,
        }
    }
}
