//! A saved system: disks at one common time, base phase, RNG and accounts; and its compact,
//! versioned, checksummed binary encoding (which round-trips every bit).

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::accounts::Accounts;
use super::error::StateError;

const MAGIC: &[u8; 4] = b"SWPS";
/// Bumped whenever the layout changes; older layouts are refused with a clear error.
pub const STATE_VERSION: u16 = 1;

/// The position in a ChaCha8 stream: enough to continue it exactly.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RngState {
    pub seed: [u8; 32],
    pub stream: u64,
    pub word_pos: u128,
}

impl RngState {
    pub fn capture(rng: &ChaCha8Rng) -> RngState {
        RngState {
            seed: rng.get_seed(),
            stream: rng.get_stream(),
            word_pos: rng.get_word_pos(),
        }
    }

    pub fn restore(&self) -> ChaCha8Rng {
        use rand::SeedableRng;
        let mut rng = ChaCha8Rng::from_seed(self.seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(self.word_pos);
        rng
    }
}

/// Every disk at time `time`. Invariant: this is all an engine needs to continue exactly; the
/// cell lists, queue and collision counters are rebuilt from it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Global simulated time.
    pub time: f64,
    /// omega t + phase of the base at `time`, reduced to [0, 2 pi).
    pub phase: f64,
    pub x: Vec<f64>,
    pub z: Vec<f64>,
    pub vx: Vec<f64>,
    pub vz: Vec<f64>,
    /// Species index of each disk (0 or 1).
    pub species: Vec<u8>,
    /// Time of each disk's last pair collision relative to `time` (<= 0; -inf for none).
    pub last_collision: Vec<f64>,
    pub rng: RngState,
    pub accounts: Accounts,
}

impl State {
    /// A state at time 0 from explicit disks (for hand-built tests and scenes), with the
    /// engine's random stream seeded by `seed`.
    pub fn from_disks(
        x: Vec<f64>,
        z: Vec<f64>,
        vx: Vec<f64>,
        vz: Vec<f64>,
        species: Vec<u8>,
        phase: f64,
        seed: u64,
    ) -> State {
        use rand::SeedableRng;
        let n = x.len();
        assert!(
            z.len() == n && vx.len() == n && vz.len() == n && species.len() == n,
            "one entry per disk"
        );
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(1);
        State {
            time: 0.0,
            phase: phase.rem_euclid(std::f64::consts::TAU),
            x,
            z,
            vx,
            vz,
            species,
            last_collision: vec![f64::NEG_INFINITY; n],
            rng: RngState::capture(&rng),
            accounts: Accounts::default(),
        }
    }

    pub fn n(&self) -> usize {
        self.x.len()
    }

    pub fn time(&self) -> f64 {
        self.time
    }

    /// Number of disks of each species (two entries).
    pub fn species_counts(&self) -> [usize; 2] {
        let n2 = self.species.iter().filter(|&&s| s == 1).count();
        [self.n() - n2, n2]
    }

    /// Makes disks 0..n2 species 2 and the rest species 1 (a chain step in chi at fixed N).
    /// Disks are placed in random order, so the relabelled disks are spread through the box.
    pub fn relabel_species(&mut self, n2: usize) {
        for (i, s) in self.species.iter_mut().enumerate() {
            *s = u8::from(i < n2);
        }
    }

    /// Restarts the clock at 0 keeping the base phase (a chain step starts its windows at 0).
    pub fn restart_clock(&mut self) {
        self.time = 0.0;
    }

    pub fn to_bytes(&self) -> Vec<u8> {
        let n = self.n();
        let mut b = Vec::with_capacity(128 + n * 41);
        b.extend_from_slice(MAGIC);
        b.extend_from_slice(&STATE_VERSION.to_le_bytes());
        b.extend_from_slice(&(n as u64).to_le_bytes());
        for v in [self.time, self.phase] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b.extend_from_slice(&self.rng.seed);
        b.extend_from_slice(&self.rng.stream.to_le_bytes());
        b.extend_from_slice(&self.rng.word_pos.to_le_bytes());
        let a = &self.accounts;
        for v in [
            a.injected,
            a.dissipated,
            a.virial,
            a.floor_impulse,
            a.lid_impulse,
        ] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for v in [
            a.pair_collisions,
            a.floor_collisions,
            a.wall_collisions,
            a.lid_collisions,
            a.cell_crossings,
            a.stale_events,
            a.tc_elastic,
        ] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for arr in [&self.x, &self.z, &self.vx, &self.vz, &self.last_collision] {
            for v in arr.iter() {
                b.extend_from_slice(&v.to_le_bytes());
            }
        }
        b.extend_from_slice(&self.species);
        let crc = crc32fast::hash(&b);
        b.extend_from_slice(&crc.to_le_bytes());
        b
    }

    pub fn from_bytes(bytes: &[u8]) -> Result<State, StateError> {
        if bytes.len() < 6 || &bytes[..4] != MAGIC {
            return Err(StateError::BadMagic);
        }
        let version = u16::from_le_bytes([bytes[4], bytes[5]]);
        if version != STATE_VERSION {
            return Err(StateError::Version {
                found: version,
                supported: STATE_VERSION,
            });
        }
        if bytes.len() < 10 {
            return Err(StateError::Malformed("no length".into()));
        }
        let (body, tail) = bytes.split_at(bytes.len() - 4);
        let stored = u32::from_le_bytes(tail.try_into().unwrap());
        let computed = crc32fast::hash(body);
        if stored != computed {
            return Err(StateError::Checksum { stored, computed });
        }
        let mut r = Reader { b: body, at: 6 };
        let n = r.u64()?;
        // Checked: a damaged count must not overflow the size it implies.
        let expected = n
            .checked_mul(41)
            .and_then(|b| b.checked_add(6 + 8 + 16 + 32 + 8 + 16 + 40 + 56));
        if expected != Some(body.len() as u64) {
            let expected = expected.map_or("more than 2^64".to_string(), |e| e.to_string());
            return Err(StateError::Malformed(format!(
                "{} bytes for {n} disks, expected {expected}",
                body.len()
            )));
        }
        let n = n as usize;
        let time = r.f64()?;
        let phase = r.f64()?;
        let seed: [u8; 32] = r.take(32)?.try_into().unwrap();
        let stream = r.u64()?;
        let word_pos = u128::from_le_bytes(r.take(16)?.try_into().unwrap());
        let mut accounts = Accounts {
            injected: r.f64()?,
            dissipated: r.f64()?,
            virial: r.f64()?,
            floor_impulse: r.f64()?,
            lid_impulse: r.f64()?,
            ..Accounts::default()
        };
        accounts.pair_collisions = r.u64()?;
        accounts.floor_collisions = r.u64()?;
        accounts.wall_collisions = r.u64()?;
        accounts.lid_collisions = r.u64()?;
        accounts.cell_crossings = r.u64()?;
        accounts.stale_events = r.u64()?;
        accounts.tc_elastic = r.u64()?;
        let mut arr = || -> Result<Vec<f64>, StateError> { (0..n).map(|_| r.f64()).collect() };
        let (x, z, vx, vz, last_collision) = (arr()?, arr()?, arr()?, arr()?, arr()?);
        let species = r.take(n)?.to_vec();
        if let Some(s) = species.iter().find(|&&s| s > 1) {
            return Err(StateError::Malformed(format!("species index {s}")));
        }
        Ok(State {
            time,
            phase,
            x,
            z,
            vx,
            vz,
            species,
            last_collision,
            rng: RngState {
                seed,
                stream,
                word_pos,
            },
            accounts,
        })
    }
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, k: usize) -> Result<&'a [u8], StateError> {
        let s = self
            .b
            .get(self.at..self.at.saturating_add(k))
            .ok_or_else(|| StateError::Malformed("truncated".into()))?;
        self.at += k;
        Ok(s)
    }
    fn u64(&mut self) -> Result<u64, StateError> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    fn f64(&mut self) -> Result<f64, StateError> {
        Ok(f64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngCore, SeedableRng};

    fn sample() -> State {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        rng.set_stream(1);
        rng.next_u64();
        State {
            time: 12.5,
            phase: 1.0 / 3.0,
            x: vec![1.0, 2.0, f64::MIN_POSITIVE],
            z: vec![0.1, 0.2, 0.3],
            vx: vec![-1.0, 0.0, 1e300],
            vz: vec![-0.0, 5.0, -7.0],
            species: vec![0, 1, 0],
            last_collision: vec![f64::NEG_INFINITY, -0.25, 0.0],
            rng: RngState::capture(&rng),
            accounts: Accounts {
                injected: 1.5,
                pair_collisions: 7,
                ..Accounts::default()
            },
        }
    }

    #[test]
    fn round_trips_every_bit() {
        let s = sample();
        let back = State::from_bytes(&s.to_bytes()).unwrap();
        assert_eq!(back.to_bytes(), s.to_bytes());
        assert_eq!(back.vz[0].to_bits(), (-0.0f64).to_bits());
        let (mut a, mut b) = (s.rng.restore(), back.rng.restore());
        assert_eq!(a.next_u64(), b.next_u64());
    }

    #[test]
    fn damaged_and_foreign_blobs_are_refused() {
        let mut b = sample().to_bytes();
        b[40] ^= 1;
        assert!(matches!(
            State::from_bytes(&b),
            Err(StateError::Checksum { .. })
        ));
        assert_eq!(State::from_bytes(b"nope"), Err(StateError::BadMagic));
        let mut v = sample().to_bytes();
        v[4] = 9;
        assert!(matches!(
            State::from_bytes(&v),
            Err(StateError::Version { found: 9, .. })
        ));
        let t = sample().to_bytes();
        assert!(State::from_bytes(&t[..t.len() - 9]).is_err());
    }

    #[test]
    fn relabelling_sets_the_composition() {
        let mut s = sample();
        s.relabel_species(2);
        assert_eq!(s.species_counts(), [1, 2]);
    }
}
