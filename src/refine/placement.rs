//! Placement by information: where the next realisations of a boundary go, as a pure and
//! deterministic function of the decided ones (the state is the database alone).
//!
//! The rule is the Psi-marginal method of psychophysics (Kontsevich and Tyler's Psi method,
//! with Prins' marginalisation over the slope as a nuisance): a posterior over a grid of
//! (threshold m, slope s) of the same logistic curve as `ensemble`, uniform in m over the bracket
//! and in ln s a priori; each candidate value is scored by the expected entropy of the
//! threshold's marginal posterior after its outcome, and the lowest wins. A round of `k` probes
//! is chosen greedily: the j-th pick is scored by the expected entropy after the outcomes of
//! all j picks (the 2^j joint outcomes enumerated), so a round spreads its probes where their
//! outcomes are informative together, and may give one value several seeds. Ties go to the
//! lowest candidate. The posterior only places probes; the reported estimate and interval are
//! `ensemble`'s likelihood fit.

use super::ensemble::{logistic, Scale, Trial};

/// Candidate values: the interior points of a grid of this many cells over the bracket (in u).
const CANDIDATE_CELLS: usize = 32;
/// The posterior grid: thresholds over the bracket, slopes (in units of 1 / the bracket's width
/// in u) log-spaced from a curve as wide as the bracket (s = ln 9 / 0.5 puts P = 0.1 and 0.9
/// near its ends) to one a thousandth of it.
const M_POINTS: usize = 81;
const S_POINTS: usize = 21;
const LN_S_MIN: f64 = 1.480_974_856_149_293_5; // ln (ln 9 / 0.5)
const LN_S_MAX: f64 = 8.388_677_769_180_59; // ln (ln 9 / 0.0005)
/// Most probes chosen jointly (2^this joint outcomes); beyond it the picks repeat the rule on
/// the last ones' outcomes only.
const MAX_JOINT: usize = 8;

/// The grid: (m, s) of every cell, m-major.
fn grid() -> Vec<(f64, f64)> {
    let mut cells = Vec::with_capacity(M_POINTS * S_POINTS);
    for i in 0..M_POINTS {
        let m = -0.5 + i as f64 / (M_POINTS - 1) as f64;
        for j in 0..S_POINTS {
            let t = LN_S_MIN + (LN_S_MAX - LN_S_MIN) * j as f64 / (S_POINTS - 1) as f64;
            cells.push((m, t.exp()));
        }
    }
    cells
}

/// The posterior over the grid given the trials, normalised to 1.
pub fn posterior(scale: &Scale, trials: &[Trial]) -> Vec<f64> {
    let cells = grid();
    let z: Vec<(f64, bool)> = trials
        .iter()
        .map(|t| (scale.position(t.x), t.upper))
        .collect();
    let log_post: Vec<f64> = cells
        .iter()
        .map(|&(m, s)| {
            z.iter()
                .map(|&(z, upper)| {
                    let p = logistic(s * (z - m));
                    if upper {
                        p.ln()
                    } else {
                        (1.0 - p).ln()
                    }
                })
                .sum()
        })
        .collect();
    let top = log_post.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let w: Vec<f64> = log_post.iter().map(|l| (l - top).exp()).collect();
    let total: f64 = w.iter().sum();
    w.into_iter().map(|x| x / total).collect()
}

/// The mass of `w` and the entropy of its marginal over the threshold (normalised).
fn marginal_entropy(w: &[f64]) -> (f64, f64) {
    let mut marginal = [0.0; M_POINTS];
    for (i, row) in w.chunks(S_POINTS).enumerate() {
        marginal[i] = row.iter().sum();
    }
    let mass: f64 = marginal.iter().sum();
    if mass <= 0.0 {
        return (0.0, 0.0);
    }
    let h = marginal
        .iter()
        .filter(|&&q| q > 0.0)
        .map(|&q| {
            let q = q / mass;
            -q * q.ln()
        })
        .sum();
    (mass, h)
}

/// Which seeds a new realisation may take.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SeedUse {
    /// A seed once per value: a design that reuses seeds across values (the synthetic tests
    /// compare it with `Once`).
    PerValue,
    /// A seed once in all: fresh runs (a seed's initial state and noise would repeat at another
    /// value) and chain steps (a seed's end state starts one realisation only).
    Once,
}

/// The next `k` realisations: (value, seed) each, the first seed of `seeds` that `rule` leaves
/// free; fewer when the candidates run out of seeds. `used` holds the (value, seed) of every
/// probe so far.
pub fn next_probes(
    scale: &Scale,
    trials: &[Trial],
    seeds: &[u64],
    used: &[(f64, u64)],
    rule: SeedUse,
    k: usize,
) -> Vec<(f64, u64)> {
    let cells = grid();
    let candidates: Vec<f64> = (1..CANDIDATE_CELLS)
        .map(|i| scale.at(-0.5 + i as f64 / CANDIDATE_CELLS as f64))
        .collect();
    // P(upper | cell) at each candidate.
    let p: Vec<Vec<f64>> = candidates
        .iter()
        .map(|&x| {
            let z = scale.position(x);
            cells.iter().map(|&(m, s)| logistic(s * (z - m))).collect()
        })
        .collect();
    let taken = |x: f64, sd: u64, by: &[(f64, u64)]| match rule {
        SeedUse::PerValue => by.contains(&(x, sd)),
        SeedUse::Once => by.iter().any(|&(_, s)| s == sd),
    };
    let free_seeds = |x: f64, picked: &[(f64, u64)]| -> Vec<u64> {
        seeds
            .iter()
            .copied()
            .filter(|&sd| !taken(x, sd, used) && !taken(x, sd, picked))
            .collect()
    };
    let mut branches = vec![posterior(scale, trials)];
    let mut picked: Vec<(f64, u64)> = Vec::new();
    for _ in 0..k {
        let mut best: Option<(f64, usize, u64)> = None;
        for (c, &x) in candidates.iter().enumerate() {
            let Some(&seed) = free_seeds(x, &picked).first() else {
                continue;
            };
            let mut expected = 0.0;
            for b in &branches {
                let up: Vec<f64> = b.iter().zip(&p[c]).map(|(w, q)| w * q).collect();
                let down: Vec<f64> = b.iter().zip(&p[c]).map(|(w, q)| w * (1.0 - q)).collect();
                for w in [up, down] {
                    let (mass, h) = marginal_entropy(&w);
                    expected += mass * h;
                }
            }
            if best.is_none_or(|(e, _, _)| expected < e) {
                best = Some((expected, c, seed));
            }
        }
        let Some((_, c, seed)) = best else { break };
        picked.push((candidates[c], seed));
        if branches.len() >= 1 << MAX_JOINT {
            // Keep the count bounded: condition on the likelier outcome of each branch only.
            branches = branches
                .iter()
                .map(|b| {
                    let up: Vec<f64> = b.iter().zip(&p[c]).map(|(w, q)| w * q).collect();
                    let down: Vec<f64> = b.iter().zip(&p[c]).map(|(w, q)| w * (1.0 - q)).collect();
                    if up.iter().sum::<f64>() >= down.iter().sum::<f64>() {
                        up
                    } else {
                        down
                    }
                })
                .collect();
        } else {
            branches = branches
                .iter()
                .flat_map(|b| {
                    [
                        b.iter()
                            .zip(&p[c])
                            .map(|(w, q)| w * q)
                            .collect::<Vec<f64>>(),
                        b.iter().zip(&p[c]).map(|(w, q)| w * (1.0 - q)).collect(),
                    ]
                })
                .collect();
        }
    }
    picked
}

#[cfg(test)]
mod tests {
    use super::*;

    const LINEAR: Scale = Scale {
        lo: 0.0,
        hi: 1.0,
        log: false,
    };

    /// With no trials the prior is symmetric about the bracket's centre: the first probe goes
    /// to the centre (the candidate grid holds it), where the outcome is least predictable.
    #[test]
    fn the_first_probe_goes_to_the_centre() {
        let next = next_probes(&LINEAR, &[], &[7], &[], SeedUse::PerValue, 1);
        assert_eq!(next, vec![(0.5, 7)]);
    }

    /// Trials that put the threshold near 0.3 draw the next probes there, and a value keeps
    /// receiving new seeds, never one it has used.
    #[test]
    fn probes_follow_the_posterior_and_never_reuse_a_seed() {
        let mut trials = Vec::new();
        for (x, upper) in [(0.0, false), (1.0, true), (0.25, false), (0.35, true)] {
            trials.push(Trial { x, upper });
        }
        let used = vec![(0.25, 1), (0.35, 1)];
        let next = next_probes(&LINEAR, &trials, &[1, 2, 3], &used, SeedUse::PerValue, 4);
        assert_eq!(next.len(), 4);
        for (x, seed) in &next {
            assert!((0.2..=0.4).contains(x), "{next:?}");
            assert!(!used.contains(&(*x, *seed)));
        }
        let mut distinct = next.clone();
        distinct.dedup();
        assert_eq!(distinct.len(), next.len());
        // The same inputs give the same probes.
        assert_eq!(
            next,
            next_probes(&LINEAR, &trials, &[1, 2, 3], &used, SeedUse::PerValue, 4)
        );
    }

    /// A value whose seeds are all used is not a candidate.
    #[test]
    fn seeds_run_out() {
        let used: Vec<(f64, u64)> = (1..32).map(|i| (i as f64 / 32.0, 1)).collect();
        assert!(next_probes(&LINEAR, &[], &[1], &used, SeedUse::PerValue, 2).is_empty());
    }

    /// Chain steps take a seed once in all: a round of three picks three seeds, none used
    /// before at any value, and with two free seeds only two probes come back.
    #[test]
    fn chain_steps_never_share_a_seed() {
        let trials = [
            Trial {
                x: 0.3,
                upper: false,
            },
            Trial {
                x: 0.6,
                upper: true,
            },
        ];
        let used = vec![(0.3, 1), (0.6, 2)];
        let next = next_probes(&LINEAR, &trials, &[1, 2, 3, 4, 5], &used, SeedUse::Once, 3);
        let seeds: Vec<u64> = next.iter().map(|p| p.1).collect();
        assert_eq!(seeds, vec![3, 4, 5], "{next:?}");
        let next = next_probes(&LINEAR, &trials, &[1, 2, 3, 4], &used, SeedUse::Once, 3);
        assert_eq!(next.len(), 2, "{next:?}");
        // Per value, the same round may give seed 1 again at a new value.
        let next = next_probes(&LINEAR, &trials, &[1, 2, 3, 4], &used, SeedUse::PerValue, 3);
        assert!(next.iter().any(|p| p.1 == 1), "{next:?}");
    }
}
