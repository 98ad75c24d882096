//! Per-cell, per-species sums over disk-samples, kept in consecutive blocks of samples so that
//! every averaged quantity can be re-evaluated block by block for its statistical error.
//!
//! A block holds, for every cell `c` and species `s`, the four sums [`COUNT`] (disk-samples),
//! [`SUM_VX`], [`SUM_VZ`] and [`SUM_V2`] (`|v|^2`), at flat index `(c * n_species + s) * 4 + q`.
//! Full blocks all hold `block_len` samples (a power of two). When `max_blocks` full blocks
//! exist, neighbouring pairs are merged and `block_len` doubles: this is the first step of
//! Flyvbjerg-Petersen blocking done on the fly, so memory stays bounded whatever the window.

use serde::{Deserialize, Serialize};

/// Number of sums per cell and species.
pub const MOMENTS: usize = 4;
pub const COUNT: usize = 0;
pub const SUM_VX: usize = 1;
pub const SUM_VZ: usize = 2;
pub const SUM_V2: usize = 3;

/// Budget for the stored blocks, in f64 values.
// NOTE: 2^20 values = 8 MiB; a 20 x 20 grid with two species gives 256 blocks.
const BUDGET: usize = 1 << 20;
const MAX_BLOCKS: usize = 256;
const MIN_BLOCKS: usize = 16;

/// The binned sums of one measurement.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MomentBlocks {
    cells: usize,
    species: usize,
    block_len: u64,
    max_blocks: usize,
    full: Vec<Vec<f64>>,
    partial: Vec<f64>,
    partial_samples: u64,
}

impl MomentBlocks {
    pub fn new(cells: usize, species: usize) -> MomentBlocks {
        let width = cells * species * MOMENTS;
        let fit = (BUDGET / width.max(1)).max(1);
        // Largest power of two not above `fit`, within [MIN_BLOCKS, MAX_BLOCKS].
        let pow2 = 1usize << (usize::BITS - 1 - fit.leading_zeros());
        let max_blocks = pow2.clamp(MIN_BLOCKS, MAX_BLOCKS);
        MomentBlocks {
            cells,
            species,
            block_len: 1,
            max_blocks,
            full: Vec::new(),
            partial: vec![0.0; width],
            partial_samples: 0,
        }
    }

    /// Whether `self` (read from a checkpoint) has the shape of `fresh`, the blocks its
    /// measurement would start with: the same cells, species and block budget, every block as
    /// wide, a power-of-two block length, so that adding disks stays inside them.
    pub fn check_shape(&self, fresh: &MomentBlocks) -> Result<(), String> {
        let width = fresh.partial.len();
        if (self.cells, self.species, self.max_blocks)
            != (fresh.cells, fresh.species, fresh.max_blocks)
        {
            return Err(format!(
                "its field sums are for {} cells, {} species and {} blocks, the scene's for {}, {} and {}",
                self.cells, self.species, self.max_blocks, fresh.cells, fresh.species, fresh.max_blocks
            ));
        }
        if self.partial.len() != width || self.full.iter().any(|b| b.len() != width) {
            return Err(format!("its field sums are not all {width} values wide"));
        }
        if !self.block_len.is_power_of_two()
            || self.partial_samples >= self.block_len
            || self.full.len() > self.max_blocks
        {
            return Err(format!(
                "its field sums have {} blocks of {} samples and {} samples in the current one",
                self.full.len(),
                self.block_len,
                self.partial_samples
            ));
        }
        Ok(())
    }

    /// Flat index of sum `q` of species `s` in cell `c`.
    #[inline]
    pub fn index(&self, c: usize, s: usize, q: usize) -> usize {
        (c * self.species + s) * MOMENTS + q
    }

    /// Adds one disk of species `s` in cell `c` to the current sample.
    #[inline]
    pub fn add_disk(&mut self, c: usize, s: usize, vx: f64, vz: f64) {
        let i = self.index(c, s, 0);
        let p = &mut self.partial[i..i + MOMENTS];
        p[COUNT] += 1.0;
        p[SUM_VX] += vx;
        p[SUM_VZ] += vz;
        p[SUM_V2] += vx * vx + vz * vz;
    }

    /// Closes the current sample. Returns true when it completed a block.
    pub fn end_sample(&mut self) -> bool {
        self.partial_samples += 1;
        if self.partial_samples < self.block_len {
            return false;
        }
        let width = self.partial.len();
        self.full
            .push(std::mem::replace(&mut self.partial, vec![0.0; width]));
        self.partial_samples = 0;
        if self.full.len() == self.max_blocks {
            let merged = self
                .full
                .chunks_exact(2)
                .map(|p| p[0].iter().zip(&p[1]).map(|(a, b)| a + b).collect())
                .collect();
            self.full = merged;
            self.block_len *= 2;
        }
        true
    }

    /// Samples in each full block.
    pub fn block_len(&self) -> u64 {
        self.block_len
    }

    /// The full blocks, oldest first.
    pub fn full_blocks(&self) -> &[Vec<f64>] {
        &self.full
    }

    /// Samples in the full blocks.
    pub fn full_samples(&self) -> u64 {
        self.full.len() as u64 * self.block_len
    }

    /// All samples so far.
    pub fn samples(&self) -> u64 {
        self.full_samples() + self.partial_samples
    }

    /// Sums over all samples so far.
    pub fn totals(&self) -> Vec<f64> {
        let mut t = self.partial.clone();
        for b in &self.full {
            t.iter_mut().zip(b).for_each(|(t, b)| *t += b);
        }
        t
    }

    /// Every block with its sample count, oldest first, the unfinished one last (if not empty).
    pub fn all_blocks(&self) -> Vec<(&[f64], u64)> {
        let mut v: Vec<(&[f64], u64)> = self
            .full
            .iter()
            .map(|b| (b.as_slice(), self.block_len))
            .collect();
        if self.partial_samples > 0 {
            v.push((&self.partial, self.partial_samples));
        }
        v
    }

    /// Sums over `groups` consecutive runs of blocks of (nearly) equal length, with their sample
    /// counts and first sample index; fewer groups when there are fewer blocks.
    pub fn groups(&self, groups: usize) -> Vec<(Vec<f64>, u64, u64)> {
        let blocks = self.all_blocks();
        let n = blocks.len();
        let g = groups.min(n);
        let mut out = Vec::with_capacity(g);
        let mut first = 0u64;
        for k in 0..g {
            let (a, b) = (k * n / g, (k + 1) * n / g);
            let mut sum = vec![0.0; self.partial.len()];
            let mut samples = 0;
            for (blk, s) in &blocks[a..b] {
                sum.iter_mut().zip(blk.iter()).for_each(|(t, v)| *t += v);
                samples += s;
            }
            out.push((sum, samples, first));
            first += samples;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merging_keeps_the_totals_and_doubles_the_block_length() {
        let mut m = MomentBlocks::new(1, 1);
        let max = m.max_blocks as u64;
        for k in 0..(max + 3) {
            m.add_disk(0, 0, k as f64, 1.0);
            m.end_sample();
        }
        assert_eq!(m.block_len(), 2);
        assert_eq!(m.full_blocks().len() as u64, (max + 2) / 2);
        assert_eq!(m.samples(), max + 3);
        // Sums of small integers are exact.
        let n = (max + 3) as f64;
        assert_eq!(m.totals()[SUM_VX], n * (n - 1.0) / 2.0);
        assert_eq!(m.totals()[COUNT], n);
        let groups = m.groups(4);
        assert_eq!(groups.iter().map(|g| g.1).sum::<u64>(), max + 3);
        assert_eq!(groups[1].2, groups[0].1);
    }
}
