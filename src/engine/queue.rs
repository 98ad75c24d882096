//! Event queues keyed by disk: each disk has one key (the time of its next event) and the queue
//! yields the disk with the smallest key. Ties go to the lower disk index, so the order of events
//! is a function of the keys alone (determinism).
//!
//! Two implementations, chosen by measurement (`sweep bench --queues`, figures in README):
//! a complete binary tournament tree (update O(log N), no stale entries) and a binary heap with
//! lazy deletion (push on every update, discard stale entries on pop).

use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// A priority queue over disks 0..n with one time each.
pub trait EventQueue: Send {
    fn with_len(n: usize) -> Self;
    /// Sets disk `i`'s time (INFINITY: nothing scheduled).
    fn set(&mut self, i: usize, t: f64);
    /// The disk with the smallest time, and that time.
    fn min(&mut self) -> (usize, f64);
    /// Sets every time to INFINITY.
    fn clear(&mut self);
}

/// A complete D-ary tournament tree: every node holds the (time, disk) of the earliest leaf
/// below it, so the root is the minimum and an update walks one path to the root.
// NOTE: nodes carry the time itself rather than an index into a time array, so a level of the
// walk reads D adjacent nodes instead of D random places. Wider nodes mean fewer levels: the
// disk just processed is the winner on its whole path, so every update of it walks to the root
// (measured with `sweep bench --queues`; figures in README).
pub struct TournamentTree<const D: usize = 8> {
    /// levels[0] are the leaves (padded to a power of D), the last level is the root.
    levels: Vec<Vec<(f64, u32)>>,
}

/// The binary tournament tree (D = 2).
pub type BinaryTournamentTree = TournamentTree<2>;

impl<const D: usize> TournamentTree<D> {
    #[inline(always)]
    fn earliest(children: &[(f64, u32)]) -> (f64, u32) {
        let mut w = children[0];
        for &c in &children[1..] {
            // Strict `<` keeps the lower index on ties.
            if c.0 < w.0 {
                w = c;
            }
        }
        w
    }

    fn rebuild_internal(&mut self) {
        for l in 1..self.levels.len() {
            let (lower, upper) = self.levels.split_at_mut(l);
            let below = &lower[l - 1];
            for (p, node) in upper[0].iter_mut().enumerate() {
                *node = Self::earliest(&below[p * D..p * D + D]);
            }
        }
    }
}

impl<const D: usize> EventQueue for TournamentTree<D> {
    fn with_len(n: usize) -> Self {
        assert!(D >= 2 && D.is_power_of_two(), "D is a power of two >= 2");
        let mut width = 1;
        while width < n.max(1) {
            width *= D;
        }
        let mut levels = vec![(0..width)
            .map(|k| (f64::INFINITY, k as u32))
            .collect::<Vec<_>>()];
        while levels.last().unwrap().len() > 1 {
            let len = levels.last().unwrap().len() / D;
            levels.push(vec![(f64::INFINITY, 0); len]);
        }
        let mut tree = TournamentTree { levels };
        tree.rebuild_internal();
        tree
    }

    #[inline]
    fn set(&mut self, i: usize, t: f64) {
        self.levels[0][i].0 = t;
        let mut k = i;
        for l in 1..self.levels.len() {
            let p = k / D;
            let w = Self::earliest(&self.levels[l - 1][p * D..p * D + D]);
            let node = &mut self.levels[l][p];
            // NOTE: when the parent already holds this very entry, nothing above can change.
            if node.1 == w.1 && node.0.to_bits() == w.0.to_bits() {
                break;
            }
            *node = w;
            k = p;
        }
    }

    #[inline]
    fn min(&mut self) -> (usize, f64) {
        let (t, i) = self.levels.last().unwrap()[0];
        (i as usize, t)
    }

    fn clear(&mut self) {
        for (k, leaf) in self.levels[0].iter_mut().enumerate() {
            *leaf = (f64::INFINITY, k as u32);
        }
        self.rebuild_internal();
    }
}

#[derive(Clone, Copy, PartialEq)]
struct Entry {
    t: f64,
    disk: u32,
    stamp: u32,
}

impl Eq for Entry {}
impl Ord for Entry {
    fn cmp(&self, o: &Self) -> Ordering {
        // Reversed: BinaryHeap is a max-heap. Ties by disk index, lower first.
        o.t.total_cmp(&self.t).then(o.disk.cmp(&self.disk))
    }
}
impl PartialOrd for Entry {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

/// A binary heap of (time, disk, stamp); an entry whose stamp is not the disk's latest is stale.
pub struct LazyHeap {
    heap: BinaryHeap<Entry>,
    stamps: Vec<u32>,
    times: Vec<f64>,
}

impl EventQueue for LazyHeap {
    fn with_len(n: usize) -> Self {
        LazyHeap {
            heap: BinaryHeap::with_capacity(4 * n),
            stamps: vec![0; n],
            times: vec![f64::INFINITY; n],
        }
    }

    #[inline]
    fn set(&mut self, i: usize, t: f64) {
        self.stamps[i] = self.stamps[i].wrapping_add(1);
        self.times[i] = t;
        if t.is_finite() {
            self.heap.push(Entry {
                t,
                disk: i as u32,
                stamp: self.stamps[i],
            });
        }
    }

    #[inline]
    fn min(&mut self) -> (usize, f64) {
        while let Some(e) = self.heap.peek() {
            if e.stamp == self.stamps[e.disk as usize] {
                return (e.disk as usize, e.t);
            }
            self.heap.pop();
        }
        (0, f64::INFINITY)
    }

    fn clear(&mut self) {
        self.heap.clear();
        self.stamps.iter_mut().for_each(|s| *s = s.wrapping_add(1));
        self.times.iter_mut().for_each(|t| *t = f64::INFINITY);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn agrees_with_linear_scan<Q: EventQueue>() {
        let n = 37;
        let mut q = Q::with_len(n);
        let mut times = vec![f64::INFINITY; n];
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for step in 0..20_000 {
            let i = rng.gen_range(0..n);
            // Coarse times so that ties happen often.
            let t = if rng.gen_bool(0.05) {
                f64::INFINITY
            } else {
                (rng.gen_range(0..50) as f64) * 0.5
            };
            q.set(i, t);
            times[i] = t;
            let (mut best, mut bt) = (0, f64::INFINITY);
            for (k, &tk) in times.iter().enumerate() {
                if tk < bt {
                    best = k;
                    bt = tk;
                }
            }
            let (w, wt) = q.min();
            assert_eq!(wt, bt, "step {step}");
            if bt.is_finite() {
                assert_eq!(w, best, "ties go to the lower index (step {step})");
            }
        }
        q.clear();
        assert_eq!(q.min().1, f64::INFINITY);
    }

    #[test]
    fn tournament_trees_are_priority_queues() {
        agrees_with_linear_scan::<TournamentTree<2>>();
        agrees_with_linear_scan::<TournamentTree<4>>();
        agrees_with_linear_scan::<TournamentTree<8>>();
        agrees_with_linear_scan::<TournamentTree<16>>();
    }

    #[test]
    fn lazy_heap_is_a_priority_queue() {
        agrees_with_linear_scan::<LazyHeap>();
    }

    #[test]
    fn single_disk() {
        let mut q = TournamentTree::<8>::with_len(1);
        q.set(0, 2.0);
        assert_eq!(q.min(), (0, 2.0));
    }
}
