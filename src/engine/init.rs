//! Initial states: non-overlapping random placement (lattice fallback when dense), Maxwellian
//! velocities, zero total momentum along periodic directions; everything from one seed.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::accounts::Accounts;
use super::cells::grid_shape;
use super::error::SceneError;
use super::scene::{Floor, Lateral, Scene, Vertical};
use super::state::{RngState, State};

/// The densest packing fraction of equal disks in the plane, pi / (2 sqrt 3) (Thue, Fejes
/// Toth); mixtures of sizes can exceed it.
const DENSEST_PACKING: f64 = 0.906_899_682_117_108_9;

/// Random insertion attempts per disk before falling back to a lattice.
const ATTEMPTS_PER_DISK: usize = 200;
/// Gap kept between placed disks, in units of the largest diameter.
const GAP: f64 = 1e-6;

/// The region where disk centres may be placed: [x_lo, x_hi] x [z_lo, z_hi] for a disk of the
/// largest radius, above the highest point of the base's stroke.
fn region(scene: &Scene) -> (f64, f64, f64, f64) {
    let a = 0.5 * scene.max_diameter() * (1.0 + GAP);
    let (x_lo, x_hi) = match scene.lateral {
        Lateral::Fixed => (a, scene.lx - a),
        Lateral::Periodic => (0.0, scene.lx),
    };
    let (z_lo, z_hi) = match &scene.vertical {
        Vertical::Periodic => (0.0, scene.lz),
        Vertical::Walled { floor } => {
            let top = match floor {
                Floor::Vibrating { amplitude, .. } => amplitude.abs(),
                Floor::Thermal { .. } => 0.0,
            };
            (top + a, scene.lz - a)
        }
    };
    (x_lo, x_hi, z_lo, z_hi)
}

/// Builds the initial state of `scene` at temperature `temperature` from `seed`.
pub fn initial_state(scene: &Scene, seed: u64, temperature: f64) -> Result<State, SceneError> {
    scene.validate()?;
    let n = scene.n();
    // No placement packs equal disks beyond the densest packing of the plane (the triangular
    // lattice), nor disks of any sizes beyond the box's area: refuse at once what random
    // insertion would try for minutes.
    let packing = scene.area_fraction();
    let one_size = scene
        .species
        .iter()
        .all(|s| s.diameter == scene.species[0].diameter);
    let densest = if one_size { DENSEST_PACKING } else { 1.0 };
    if packing > densest {
        return Err(SceneError::TooDense {
            n,
            packing,
            max: densest,
        });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // Species labels in random order, so that a prefix of the disks is a random subset.
    let mut species: Vec<u8> = scene
        .counts
        .iter()
        .enumerate()
        .flat_map(|(s, &c)| std::iter::repeat_n(s as u8, c))
        .collect();
    for i in (1..n).rev() {
        species.swap(i, rng.gen_range(0..=i));
    }
    let diam: Vec<f64> = species
        .iter()
        .map(|&s| scene.species[s as usize].diameter)
        .collect();
    let (x, z) = match place_random(scene, &diam, &mut rng) {
        Some(p) => p,
        None => place_lattice(scene, n)?,
    };
    let mut vx = Vec::with_capacity(n);
    let mut vz = Vec::with_capacity(n);
    for &s in &species {
        let sd = (temperature / scene.species[s as usize].mass).sqrt();
        let (a, b) = gaussian_pair(&mut rng);
        vx.push(sd * a);
        vz.push(sd * b);
    }
    let masses: Vec<f64> = species
        .iter()
        .map(|&s| scene.species[s as usize].mass)
        .collect();
    if scene.lateral == Lateral::Periodic {
        remove_drift(&mut vx, &masses);
    }
    if scene.vertical == Vertical::Periodic {
        remove_drift(&mut vz, &masses);
    }
    let (phase, stream) = match &scene.vertical {
        Vertical::Walled {
            floor: Floor::Vibrating { phase, .. },
        } => (phase.rem_euclid(std::f64::consts::TAU), 1),
        _ => (0.0, 1),
    };
    // The engine's own stream (thermal floor draws) is separate from the one used here.
    let mut engine_rng = ChaCha8Rng::seed_from_u64(seed);
    engine_rng.set_stream(stream);
    Ok(State {
        time: 0.0,
        phase,
        x,
        z,
        vx,
        vz,
        species,
        last_collision: vec![f64::NEG_INFINITY; n],
        rng: RngState::capture(&engine_rng),
        accounts: Accounts::default(),
    })
}

/// Two independent standard normal deviates (Box-Muller).
pub fn gaussian_pair(rng: &mut ChaCha8Rng) -> (f64, f64) {
    let u1: f64 = 1.0 - rng.gen::<f64>(); // (0, 1]
    let u2: f64 = rng.gen::<f64>();
    let r = (-2.0 * u1.ln()).sqrt();
    let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
    (r * c, r * s)
}

fn remove_drift(v: &mut [f64], m: &[f64]) {
    let p: f64 = v.iter().zip(m).map(|(v, m)| v * m).sum();
    let mt: f64 = m.iter().sum();
    let mean = p / mt;
    v.iter_mut().for_each(|v| *v -= mean);
}

/// Most cells of the placement's hash grid for `n` disks (`cells::grid_shape` widens its cells
/// to fit).
fn hash_cells(n: usize) -> usize {
    n.saturating_mul(8).max(1 << 16)
}

/// Random sequential insertion; None when it runs out of attempts.
fn place_random(scene: &Scene, diam: &[f64], rng: &mut ChaCha8Rng) -> Option<(Vec<f64>, Vec<f64>)> {
    let n = diam.len();
    let (x_lo, x_hi, z_lo, z_hi) = region(scene);
    let dmax = scene.max_diameter() * (1.0 + GAP);
    let periodic_x = scene.lateral == Lateral::Periodic;
    let periodic_z = scene.vertical == Vertical::Periodic;
    // A hash grid over the region for overlap checks: cells at least one largest diameter wide,
    // and no more than `hash_cells(n)` of them (a tall or wide box with few disks gets wider
    // cells, not a grid that outgrows memory). Only the speed of the overlap test depends on it.
    let (ncx, ncz) = grid_shape(x_hi - x_lo, z_hi - z_lo, dmax, hash_cells(n));
    let (wx, wz) = ((x_hi - x_lo) / ncx as f64, (z_hi - z_lo) / ncz as f64);
    let mut grid: Vec<Vec<u32>> = vec![Vec::new(); ncx * ncz];
    let (mut xs, mut zs) = (Vec::with_capacity(n), Vec::with_capacity(n));
    let mut attempts = ATTEMPTS_PER_DISK * n;
    for i in 0..n {
        let a = 0.5 * diam[i];
        // Smaller disks may go closer to the walls than the region (made for the largest) allows.
        let placed = loop {
            if attempts == 0 {
                return None;
            }
            attempts -= 1;
            let x: f64 = x_lo + (x_hi - x_lo) * rng.gen::<f64>();
            let z: f64 = z_lo + (z_hi - z_lo) * rng.gen::<f64>();
            let cx = (((x - x_lo) / wx) as usize).min(ncx - 1);
            let cz = (((z - z_lo) / wz) as usize).min(ncz - 1);
            let mut ok = true;
            'scan: for dz in -1isize..=1 {
                for dx in -1isize..=1 {
                    let (kx, kz) = (cx as isize + dx, cz as isize + dz);
                    let kx = if periodic_x {
                        kx.rem_euclid(ncx as isize)
                    } else {
                        kx
                    };
                    let kz = if periodic_z {
                        kz.rem_euclid(ncz as isize)
                    } else {
                        kz
                    };
                    if kx < 0 || kz < 0 || kx >= ncx as isize || kz >= ncz as isize {
                        continue;
                    }
                    for &j in &grid[kz as usize * ncx + kx as usize] {
                        let j = j as usize;
                        let mut ddx: f64 = x - xs[j];
                        let mut ddz: f64 = z - zs[j];
                        if periodic_x {
                            ddx -= scene.lx * (ddx / scene.lx).round();
                        }
                        if periodic_z {
                            ddz -= scene.lz * (ddz / scene.lz).round();
                        }
                        let s = (a + 0.5 * diam[j]) * (1.0 + GAP);
                        if ddx * ddx + ddz * ddz < s * s {
                            ok = false;
                            break 'scan;
                        }
                    }
                }
            }
            if ok {
                break (x, z, cx, cz);
            }
        };
        xs.push(placed.0);
        zs.push(placed.1);
        grid[placed.3 * ncx + placed.2].push(i as u32);
    }
    Some((xs, zs))
}

/// A triangular lattice of spacing one largest diameter (plus the gap), filled row by row from
/// the bottom; errors when the box cannot hold `n` disks.
fn place_lattice(scene: &Scene, n: usize) -> Result<(Vec<f64>, Vec<f64>), SceneError> {
    let (x_lo, x_hi, z_lo, z_hi) = region(scene);
    let d = scene.max_diameter() * (1.0 + 2.0 * GAP);
    let dz = d * 3f64.sqrt() / 2.0;
    let periodic_x = scene.lateral == Lateral::Periodic;
    let periodic_z = scene.vertical == Vertical::Periodic;
    let width = x_hi - x_lo;
    let height = z_hi - z_lo;
    // Periodic directions need a whole number of spacings to close up.
    let per_row = if periodic_x {
        (width / d).floor() as usize
    } else {
        (width / d).floor() as usize + 1
    };
    let rows = if periodic_z {
        ((height / dz).floor() as usize) & !1
    } else {
        (height / dz).floor() as usize + 1
    };
    let odd_fits = |k: usize| {
        if periodic_x || x_lo + 0.5 * d + (per_row - 1) as f64 * d <= x_hi + 1e-12 {
            per_row
        } else {
            per_row - k.min(1)
        }
    };
    let capacity: usize = (0..rows)
        .map(|r| if r % 2 == 1 { odd_fits(1) } else { per_row })
        .sum();
    if per_row == 0 || rows == 0 || capacity < n {
        let disk_area: f64 = scene.area_fraction() * scene.lx * scene.lz;
        return Err(SceneError::TooDense {
            n,
            packing: disk_area / (scene.lx * scene.lz),
            max: capacity as f64 / n as f64 * scene.area_fraction(),
        });
    }
    let (mut xs, mut zs) = (Vec::with_capacity(n), Vec::with_capacity(n));
    'rows: for r in 0..rows {
        let shift = if r % 2 == 1 { 0.5 * d } else { 0.0 };
        let count = if r % 2 == 1 { odd_fits(1) } else { per_row };
        for k in 0..count {
            if xs.len() == n {
                break 'rows;
            }
            xs.push(x_lo + shift + k as f64 * d);
            zs.push(z_lo + r as f64 * dz);
        }
    }
    Ok((xs, zs))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(lx: f64, lz: f64, n: usize, periodic: bool) -> Scene {
        let b = Scene::builder(lx, lz).disks(n);
        if periodic {
            b.periodic_x().periodic_z().build()
        } else {
            b.gravity(1.0).vibrating(0.5, 50.0, 0.0).build()
        }
    }

    fn min_distance(s: &State, sc: &Scene) -> f64 {
        let mut best = f64::INFINITY;
        for i in 0..s.n() {
            for j in 0..i {
                let mut dx = s.x[i] - s.x[j];
                let mut dz = s.z[i] - s.z[j];
                if sc.lateral == Lateral::Periodic {
                    dx -= sc.lx * (dx / sc.lx).round();
                }
                if sc.vertical == Vertical::Periodic {
                    dz -= sc.lz * (dz / sc.lz).round();
                }
                best = best.min((dx * dx + dz * dz).sqrt());
            }
        }
        best
    }

    #[test]
    fn random_placement_has_no_overlap_and_is_seeded() {
        let sc = scene(30.0, 30.0, 300, false);
        let a = initial_state(&sc, 5, 2.0).unwrap();
        assert!(min_distance(&a, &sc) >= 1.0);
        assert!(a.z.iter().all(|&z| (1.0..=29.5).contains(&z)));
        assert_eq!(a, initial_state(&sc, 5, 2.0).unwrap());
        assert_ne!(a.x, initial_state(&sc, 6, 2.0).unwrap().x);
    }

    #[test]
    fn dense_periodic_box_uses_the_lattice_and_has_zero_momentum() {
        // Area fraction 0.8: random insertion jams long before.
        let n = 800;
        let l = (n as f64 * std::f64::consts::PI / 4.0 / 0.8).sqrt();
        let sc = scene(l, l, n, true);
        let s = initial_state(&sc, 1, 1.0).unwrap();
        assert!(min_distance(&s, &sc) >= 1.0 - 1e-12);
        let px: f64 = s.vx.iter().sum();
        let pz: f64 = s.vz.iter().sum();
        assert!(px.abs() < 1e-10 && pz.abs() < 1e-10);
    }

    #[test]
    fn impossible_packing_names_the_fraction() {
        let sc = scene(10.0, 10.0, 200, false);
        let e = initial_state(&sc, 1, 1.0).unwrap_err();
        assert!(matches!(e, SceneError::TooDense { n: 200, .. }), "{e}");
        assert!(e.to_string().contains("packing fraction"));
    }

    #[test]
    fn maxwellian_has_the_requested_temperature() {
        let sc = scene(200.0, 200.0, 10_000, true);
        let s = initial_state(&sc, 2, 3.0).unwrap();
        // T = m <vx^2 + vz^2> / 2 in 2D; the standard error of the mean of v^2/2 is T/sqrt(N).
        let t: f64 =
            s.vx.iter()
                .zip(&s.vz)
                .map(|(a, b)| 0.5 * (a * a + b * b))
                .sum::<f64>()
                / s.n() as f64;
        assert!(
            (t - 3.0).abs() < 4.0 * 3.0 / (s.n() as f64).sqrt(),
            "T = {t}"
        );
    }
}
