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

/// A complete binary tree whose every node holds the (time, disk) of the earliest leaf below it.
// NOTE: nodes carry the time itself rather than an index into a time array, so a level of the
// walk reads two adjacent nodes (one cache line) instead of two random places.
pub struct TournamentTree {
    leaves: usize,
    /// Node k in 1..2 leaves; leaves at leaves..2 leaves.
    nodes: Vec<(f64, u32)>,
}

impl TournamentTree {
    #[inline(always)]
    fn earlier(a: (f64, u32), b: (f64, u32)) -> (f64, u32) {
        // Strict `<` keeps the left (lower index) child on ties.
        if b.0 < a.0 {
            b
        } else {
            a
        }
    }
}

impl EventQueue for TournamentTree {
    fn with_len(n: usize) -> Self {
        let leaves = n.max(1).next_power_of_two();
        let mut nodes = vec![(f64::INFINITY, 0u32); 2 * leaves];
        for k in 0..leaves {
            nodes[leaves + k] = (f64::INFINITY, k as u32);
        }
        for k in (1..leaves).rev() {
            nodes[k] = nodes[2 * k];
        }
        TournamentTree { leaves, nodes }
    }

    #[inline]
    fn set(&mut self, i: usize, t: f64) {
        let mut k = self.leaves + i;
        self.nodes[k].0 = t;
        while k > 1 {
            let sibling = self.nodes[k ^ 1];
            let mine = self.nodes[k];
            let (l, r) = if k & 1 == 0 {
                (mine, sibling)
            } else {
                (sibling, mine)
            };
            let w = Self::earlier(l, r);
            k >>= 1;
            // NOTE: when the parent already holds this very entry, nothing above can change and
            // the walk stops (most updates push a disk into the future and stop within a few levels).
            let old = self.nodes[k];
            if old.1 == w.1 && old.0.to_bits() == w.0.to_bits() {
                break;
            }
            self.nodes[k] = w;
        }
    }

    #[inline]
    fn min(&mut self) -> (usize, f64) {
        // With one leaf, node 1 is the leaf itself.
        let (t, i) = self.nodes[1];
        (i as usize, t)
    }

    fn clear(&mut self) {
        for k in 0..self.leaves {
            self.nodes[self.leaves + k].0 = f64::INFINITY;
        }
        for k in (1..self.leaves).rev() {
            self.nodes[k] = self.nodes[2 * k];
        }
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
    fn tournament_tree_is_a_priority_queue() {
        agrees_with_linear_scan::<TournamentTree>();
    }

    #[test]
    fn lazy_heap_is_a_priority_queue() {
        agrees_with_linear_scan::<LazyHeap>();
    }

    #[test]
    fn single_disk() {
        let mut q = TournamentTree::with_len(1);
        q.set(0, 2.0);
        assert_eq!(q.min(), (0, 2.0));
    }
}
