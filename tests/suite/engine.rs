//! Engine against exact cases: each event type, conservation laws, determinism, save and resume,
//! and the hard-disk equation of state.

use std::f64::consts::FRAC_PI_2;

use sweep::engine::*;

// ----- helpers ---------------------------------------------------------------------------------

fn one_species(
    lx: f64,
    lz: f64,
    g: f64,
    n: usize,
    r: f64,
    lateral: Lateral,
    vertical: Vertical,
) -> Scene {
    Scene::builder(lx, lz)
        .gravity(g)
        .disks(n)
        .restitution(r)
        .lateral(lateral)
        .vertical(vertical)
        .build()
}

fn vibrating(amplitude: f64, omega: f64, phase: f64) -> Vertical {
    Vertical::Walled {
        floor: Floor::Vibrating {
            amplitude,
            omega,
            phase,
            restitution: 1.0,
        },
    }
}

fn fixed_floor() -> Vertical {
    vibrating(0.0, 0.0, 0.0)
}

fn periodic_box(n: usize, phi: f64) -> Scene {
    Scene::periodic_box(n, phi, 1.0)
}

fn checked() -> EngineOptions {
    EngineOptions {
        check: true,
        ..EngineOptions::default()
    }
}

/// Records snapshots at given times.
struct Recorder {
    times: Vec<f64>,
    next: usize,
    seen: Vec<(f64, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>, Accounts)>,
}

impl Recorder {
    fn at(times: &[f64]) -> Recorder {
        Recorder {
            times: times.to_vec(),
            next: 0,
            seen: vec![],
        }
    }
}

impl Observer for Recorder {
    fn next_sample(&self) -> f64 {
        self.times.get(self.next).copied().unwrap_or(f64::INFINITY)
    }
    fn sample(&mut self, s: &Snapshot<'_>) {
        self.next += 1;
        self.seen.push((
            s.time,
            s.x.to_vec(),
            s.z.to_vec(),
            s.vx.to_vec(),
            s.vz.to_vec(),
            s.accounts.clone(),
        ));
    }
}

fn total_energy(e: &dyn Dynamics) -> f64 {
    let en = e.energies();
    en.kinetic + en.potential
}

fn momentum(s: &State) -> (f64, f64) {
    (s.vx.iter().sum(), s.vz.iter().sum())
}

// ----- single events against exact motion --------------------------------------------------------

#[test]
fn head_on_pair_collides_at_the_exact_time_with_restitution() {
    let r = 0.8;
    let sc = one_species(20.0, 20.0, 0.0, 2, r, Lateral::Fixed, fixed_floor());
    // Centres 3 apart, closing at 2: contact at t = 1 when they are 1 apart.
    let st = State::from_disks(
        vec![5.0, 8.0],
        vec![5.0, 5.0],
        vec![1.0, -1.0],
        vec![0.0, 0.0],
        vec![0, 0],
        0.0,
        1,
    );
    let mut e = build(&sc, st, checked()).unwrap();
    let mut rec = Recorder::at(&[0.999_999, 2.0]);
    e.advance_to(2.0, &mut rec).unwrap();
    assert_eq!(rec.seen[0].5.pair_collisions, 0);
    let (_, x, _, vx, _, acc) = &rec.seen[1];
    assert_eq!(acc.pair_collisions, 1);
    // Equal masses: each velocity becomes -r times its own. Contact at x = 6 and 7.
    assert!(
        (vx[0] + r).abs() < 1e-15 && (vx[1] - r).abs() < 1e-15,
        "{vx:?}"
    );
    assert!(
        (x[0] - (6.0 - r)).abs() < 1e-12 && (x[1] - (7.0 + r)).abs() < 1e-12,
        "{x:?}"
    );
    // Energy lost: (1 - r^2) mu V_n^2 / 2 with mu = 1/2, V_n = 2.
    assert!((acc.dissipated - (1.0 - r * r) * 0.25 * 4.0).abs() < 1e-14);
    // The virial sum is sigma |J|, J = (1 + r) mu |V_n|.
    assert!((acc.virial - (1.0 + r)).abs() < 1e-14);
}

#[test]
fn grazing_pair_deflects_little_and_conserves_momentum() {
    let sc = one_species(30.0, 30.0, 0.0, 2, 1.0, Lateral::Fixed, fixed_floor());
    let b = 1.0 - 1e-6;
    let st = State::from_disks(
        vec![5.0, 10.0],
        vec![10.0, 10.0 + b],
        vec![1.0, 0.0],
        vec![0.0, 0.0],
        vec![0, 0],
        0.0,
        1,
    );
    let mut e = build(&sc, st, checked()).unwrap();
    e.advance_to(6.0, &mut NoObserver).unwrap();
    let s = e.state();
    assert_eq!(e.accounts().pair_collisions, 1);
    let (px, pz) = momentum(&s);
    assert!((px - 1.0).abs() < 1e-14 && pz.abs() < 1e-14);
    // Normal along z to within 1e-6: the struck disk gets |V_n| = cos(theta) = sqrt(1 - b^2).
    let kick = (1.0 - b * b).sqrt();
    let v1 = (s.vx[1] * s.vx[1] + s.vz[1] * s.vz[1]).sqrt();
    assert!((v1 - kick).abs() < 1e-9, "{v1} vs {kick}");
}

#[test]
fn parabola_onto_the_lid_reflects_exactly() {
    let g = 2.0;
    let sc = one_species(10.0, 10.0, g, 1, 1.0, Lateral::Fixed, fixed_floor());
    // From z = 5 at vz = 6: the top of the disk (z + 0.5) reaches the lid at 10 when z = 9.5.
    let st = State::from_disks(vec![5.0], vec![5.0], vec![0.0], vec![6.0], vec![0], 0.0, 1);
    let t_hit = (6.0 - (36.0f64 - 2.0 * g * 4.5).sqrt()) / g;
    let v_hit = 6.0 - g * t_hit;
    let t_obs = t_hit + 0.1;
    let mut e = build(&sc, st, checked()).unwrap();
    let mut rec = Recorder::at(&[t_obs]);
    e.advance_to(t_obs, &mut rec).unwrap();
    let (_, _, z, _, vz, acc) = &rec.seen[0];
    assert_eq!(acc.lid_collisions, 1);
    let dt = 0.1;
    assert!((vz[0] - (-v_hit - g * dt)).abs() < 1e-12, "{}", vz[0]);
    assert!((z[0] - (9.5 - v_hit * dt - 0.5 * g * dt * dt)).abs() < 1e-12);
    assert!((acc.lid_impulse - 2.0 * v_hit).abs() < 1e-12);
}

#[test]
fn side_walls_reflect_and_periodic_sides_wrap() {
    let sc = one_species(10.0, 10.0, 0.0, 1, 1.0, Lateral::Fixed, fixed_floor());
    let st = State::from_disks(vec![5.0], vec![5.0], vec![2.0], vec![0.0], vec![0], 0.0, 1);
    let mut e = build(&sc, st.clone(), checked()).unwrap();
    e.advance_to(3.0, &mut NoObserver).unwrap();
    // Hits x = 9.5 at t = 2.25, then comes back for 0.75 at speed 2.
    let s = e.state();
    assert!((s.x[0] - 8.0).abs() < 1e-12 && s.vx[0] == -2.0 && e.accounts().wall_collisions == 1);

    let sc = one_species(10.0, 10.0, 0.0, 1, 1.0, Lateral::Periodic, fixed_floor());
    let mut e = build(&sc, st, checked()).unwrap();
    e.advance_to(3.0, &mut NoObserver).unwrap();
    let s = e.state();
    assert!((s.x[0] - 1.0).abs() < 1e-12 && s.vx[0] == 2.0 && e.accounts().wall_collisions == 0);
}

/// The first contact of a parabola with the sinusoidal base, by marching and bisection.
fn brute_force_base_contact(
    z0: f64,
    vz0: f64,
    a: f64,
    g: f64,
    amp: f64,
    omega: f64,
    phase: f64,
) -> f64 {
    let gap = |t: f64| z0 + vz0 * t - 0.5 * g * t * t - a - amp * (omega * t + phase).sin();
    let dt = 1e-6;
    let mut t = 0.0;
    while gap(t + dt) > 0.0 {
        t += dt;
    }
    let (mut lo, mut hi) = (t, t + dt);
    for _ in 0..100 {
        let m = 0.5 * (lo + hi);
        if gap(m) > 0.0 {
            lo = m
        } else {
            hi = m
        }
    }
    lo
}

#[test]
fn drop_onto_the_moving_base_matches_brute_force() {
    let (amp, omega, g) = (0.5, 50.0, 1.0);
    for &(z0, vz0, phase) in &[
        (4.0, 0.0, 0.0),
        (2.0, -3.0, 1.0),
        (1.3, 0.5, 2.5),
        (8.0, 2.0, 4.0),
    ] {
        let sc = one_species(
            10.0,
            20.0,
            g,
            1,
            1.0,
            Lateral::Fixed,
            vibrating(amp, omega, phase),
        );
        let st = State::from_disks(vec![5.0], vec![z0], vec![0.0], vec![vz0], vec![0], phase, 1);
        let tc = brute_force_base_contact(z0, vz0, 0.5, g, amp, omega, phase);
        let mut e = build(&sc, st, checked()).unwrap();
        let mut rec = Recorder::at(&[tc - 1e-7, tc + 1e-7]);
        e.advance_to(tc + 1e-7, &mut rec).unwrap();
        assert_eq!(
            rec.seen[0].5.floor_collisions, 0,
            "no contact before the brute-force time"
        );
        assert_eq!(
            rec.seen[1].5.floor_collisions, 1,
            "contact by the brute-force time"
        );
        // Elastic in the base frame: v' = 2 v_b - v.
        let v_in = vz0 - g * tc;
        let v_b = amp * omega * (omega * tc + phase).cos();
        let v_out = rec.seen[1].4[0] + g * 1e-7;
        assert!(
            (v_out - (2.0 * v_b - v_in)).abs() < 1e-4,
            "{v_out} vs {}",
            2.0 * v_b - v_in
        );
        let injected = rec.seen[1].5.injected;
        assert!(
            (injected - 0.5 * ((2.0 * v_b - v_in).powi(2) - v_in * v_in)).abs()
                < 1e-3 * injected.abs().max(1.0)
        );
    }
}

#[test]
fn disk_resting_on_the_rising_base_is_lifted_and_leaves_where_the_base_decelerates_past_g() {
    // Base at its trough (phase -pi/2), at rest and accelerating up at A omega^2 = 1250 >> g.
    let (amp, omega, g) = (0.5, 50.0, 1.0);
    let sc = one_species(
        10.0,
        400.0,
        g,
        1,
        1.0,
        Lateral::Fixed,
        vibrating(amp, omega, -FRAC_PI_2),
    );
    let st = State::from_disks(
        vec![5.0],
        vec![-amp + 0.5],
        vec![0.0],
        vec![0.0],
        vec![0],
        -FRAC_PI_2,
        1,
    );
    // Riding the base (the elastic limit of ever smaller bounces), the disk leaves when the base's
    // deceleration reaches g: sin(omega t + phase) = g / (A omega^2), with the base's velocity.
    let leave_phase = (g / (amp * omega * omega)).asin();
    let t_leave = (leave_phase + FRAC_PI_2) / omega;
    let v_leave = amp * omega * leave_phase.cos();
    let t_obs = t_leave + 0.02;
    let mut e = build(&sc, st, checked()).unwrap();
    let mut rec = Recorder::at(&[t_obs]);
    e.advance_to(t_obs, &mut rec).unwrap();
    let vz = rec.seen[0].4[0];
    let expected = v_leave - g * 0.02;
    assert!(
        (vz - expected).abs() < 1e-3 * v_leave,
        "vz = {vz}, riding limit {expected}"
    );
    assert!(
        rec.seen[0].5.floor_collisions > 10,
        "lifted by many micro-bounces"
    );
}

#[test]
fn thermal_floor_re_emits_at_its_temperature() {
    // Dilute elastic gas on a thermal floor at T = 2: the mean kinetic energy per disk of the
    // disks leaving the floor is not T, but the gas in a box with no other dissipation
    // equilibrates to T (the wall is a heat bath): <m v^2 / 2> -> T.
    let t_base = 2.0;
    let sc = Scene::builder(60.0, 60.0)
        .gravity(0.5)
        .disks(200)
        .restitution(1.0)
        .thermal(t_base)
        .build();
    let st = initial_state(&sc, 3, 0.5).unwrap();
    let mut e = build(
        &sc,
        st,
        EngineOptions {
            epoch: 10.0,
            ..EngineOptions::default()
        },
    )
    .unwrap();
    e.advance_to(300.0, &mut NoObserver).unwrap();
    let times: Vec<f64> = (0..200).map(|k| 300.0 + 2.0 * k as f64).collect();
    let mut rec = Recorder::at(&times);
    e.advance_to(700.0, &mut rec).unwrap();
    let mean_t: f64 = rec
        .seen
        .iter()
        .map(|(_, _, _, vx, vz, _)| {
            vx.iter()
                .zip(vz)
                .map(|(a, b)| 0.5 * (a * a + b * b))
                .sum::<f64>()
                / vx.len() as f64
        })
        .sum::<f64>()
        / rec.seen.len() as f64;
    assert!((mean_t - t_base).abs() < 0.05 * t_base, "T = {mean_t}");
}

// ----- conservation -------------------------------------------------------------------------------

#[test]
fn elastic_periodic_gas_conserves_energy_and_momentum_over_a_million_events() {
    let sc = periodic_box(2000, 0.4);
    let st = initial_state(&sc, 11, 1.0).unwrap();
    let p0 = momentum(&st);
    let mut e = build(
        &sc,
        st,
        EngineOptions {
            epoch: 5.0,
            ..EngineOptions::default()
        },
    )
    .unwrap();
    let e0 = total_energy(e.as_ref());
    while e.events() < 1_000_000 {
        let t = e.time() + 10.0;
        e.advance_to(t, &mut NoObserver).unwrap();
    }
    let s = e.state();
    let p = momentum(&s);
    let drift = (total_energy(e.as_ref()) - e0) / e0;
    assert!(drift.abs() < 1e-11, "relative energy drift {drift:e}");
    assert!(
        (p.0 - p0.0).abs() < 1e-10 && (p.1 - p0.1).abs() < 1e-10,
        "momentum {p:?} vs {p0:?}"
    );
    assert!(e.max_overlap() < 1e-8, "overlap {}", e.max_overlap());
}

#[test]
fn elastic_gas_under_gravity_conserves_total_energy() {
    let sc = one_species(40.0, 40.0, 1.0, 400, 1.0, Lateral::Fixed, fixed_floor());
    let st = initial_state(&sc, 5, 4.0).unwrap();
    let mut e = build(
        &sc,
        st,
        EngineOptions {
            epoch: 2.0,
            check: true,
            ..EngineOptions::default()
        },
    )
    .unwrap();
    let e0 = total_energy(e.as_ref());
    e.advance_to(400.0, &mut NoObserver).unwrap();
    assert!(
        e.events() > 1_000_000,
        "{} events {:?}",
        e.events(),
        e.accounts()
    );
    let drift = (total_energy(e.as_ref()) - e0) / e0;
    assert!(drift.abs() < 1e-10, "relative drift {drift:e}");
}

#[test]
fn driven_inelastic_gas_balances_injected_and_dissipated_energy() {
    let mut sc = one_species(
        40.0,
        60.0,
        1.0,
        300,
        0.9,
        Lateral::Fixed,
        vibrating(0.5, 50.0, 0.0),
    );
    sc.law = RestitutionLaw::VelocityDependent { v0: None };
    let st = initial_state(&sc, 2, 10.0).unwrap();
    let mut e = build(
        &sc,
        st,
        EngineOptions {
            epoch: 1.0,
            check: true,
            ..EngineOptions::default()
        },
    )
    .unwrap();
    let e0 = total_energy(e.as_ref());
    e.advance_to(30.0, &mut NoObserver).unwrap();
    let a = e.accounts().clone();
    assert!(
        a.injected > 0.0 && a.dissipated > 0.0 && a.floor_collisions > 100,
        "{a:?}"
    );
    let balance = total_energy(e.as_ref()) - e0 - (a.injected - a.dissipated);
    assert!(
        balance.abs() < 1e-9 * a.injected,
        "energy not accounted for: {balance:e} of {}",
        a.injected
    );
}

// ----- determinism, save and resume ---------------------------------------------------------------

/// The driven mixture, still open to a change of floor or side walls.
fn driven_mixture_builder() -> SceneBuilder {
    Scene::builder(40.0, 50.0)
        .gravity(1.0)
        .species(1.0, 1.0, 150)
        .species(0.8, 0.6, 100)
        .restitution_table(vec![0.9, 0.85, 0.85, 0.8])
        .velocity_law()
        .tc(Some(1e-6))
        .vibrating(0.5, 50.0, 0.3)
}

fn driven_mixture() -> Scene {
    driven_mixture_builder().build()
}

#[test]
fn same_seed_same_bits_and_resume_equals_uninterrupted() {
    for sc in [
        driven_mixture(),
        driven_mixture_builder().thermal(5.0).build(),
        driven_mixture_builder().periodic_x().build(),
    ] {
        let opts = EngineOptions {
            epoch: 0.5,
            ..EngineOptions::default()
        };
        let run = |t: f64| {
            let mut e = build(&sc, initial_state(&sc, 9, 20.0).unwrap(), opts.clone()).unwrap();
            e.advance_to(t, &mut NoObserver).unwrap();
            e.state().to_bytes()
        };
        let full = run(10.0);
        assert_eq!(full, run(10.0), "two runs, same bits");
        // Stop at an epoch boundary, serialise, resume.
        let mut e = build(&sc, initial_state(&sc, 9, 20.0).unwrap(), opts.clone()).unwrap();
        e.advance_to(4.0, &mut NoObserver).unwrap();
        assert!(e.at_epoch_boundary());
        let saved = State::from_bytes(&e.state().to_bytes()).unwrap();
        let mut resumed = build(&sc, saved, opts.clone()).unwrap();
        resumed.advance_to(10.0, &mut NoObserver).unwrap();
        assert_eq!(
            resumed.state().to_bytes(),
            full,
            "resume continues bit for bit"
        );
        // Snapshots do not perturb the trajectory.
        let mut e = build(&sc, initial_state(&sc, 9, 20.0).unwrap(), opts.clone()).unwrap();
        let times: Vec<f64> = (1..97).map(|k| k as f64 * 0.1037).collect();
        e.advance_to(10.0, &mut Recorder::at(&times)).unwrap();
        assert_eq!(e.state().to_bytes(), full, "measuring changes nothing");
    }
}

/// The sha256 of the final state of `driven_mixture` (and its thermal-floor and periodic-side
/// variants) at t = 10 from seed 9, and of a periodic gas at t = 3 from seed 8: a refactoring or
/// a speed-up of the engine changes no bit of them. A change of the physics (a collision rule, a
/// contact search) that moves them must say so, and by how much, where it updates them.
///
/// The two scenes with a vibrating base moved when base contacts were refined to the root of the
/// gap (`VibratingBase::refine_contact`): about half of the contacts move, by 1e-13 on average
/// and 3e-12 at most in the one-roll scene, and the trajectories then part as chaos has it.
#[test]
fn final_states_of_the_check_scenes_are_pinned() {
    let thermal = driven_mixture_builder().thermal(5.0).build();
    let periodic_sides = driven_mixture_builder().periodic_x().build();
    let cases = [
        (
            driven_mixture(),
            9,
            10.0,
            "ad399d1ca44419f84ae27428d47370ff57ed2e2ac6ccf55040976555a0817cb5",
        ),
        (
            thermal,
            9,
            10.0,
            "8cc65034774f8da1daff0b2e678ff46ae4af6d786b95dcb7819d683ab4ce9623",
        ),
        (
            periodic_sides,
            9,
            10.0,
            "a85bffadcb3c6d52eb123f799ccbecf42f239d0f5574b7e1d40efa6b1c1dc0c6",
        ),
        (
            periodic_box(2000, 0.4),
            8,
            3.0,
            "462d260e0ebe01e122d3da8806580cdfb94c87997f580cde0403989ad4f5aa23",
        ),
    ];
    let mut got = vec![];
    for (sc, seed, t, _) in &cases {
        let opts = EngineOptions {
            epoch: 0.5,
            ..EngineOptions::default()
        };
        let mut e = build(sc, initial_state(sc, *seed, 20.0).unwrap(), opts).unwrap();
        e.advance_to(*t, &mut NoObserver).unwrap();
        got.push(sweep::plan::hex_sha256(&e.state().to_bytes()));
    }
    let want: Vec<&str> = cases.iter().map(|c| c.3).collect();
    assert_eq!(got, want);
}

#[test]
fn determinism_holds_across_threads() {
    let sc = driven_mixture();
    let run = || {
        let mut e = build(
            &sc,
            initial_state(&sc, 4, 20.0).unwrap(),
            EngineOptions::default(),
        )
        .unwrap();
        e.advance_to(5.0, &mut NoObserver).unwrap();
        e.state().to_bytes()
    };
    let here = run();
    let there: Vec<Vec<u8>> = std::thread::scope(|s| {
        let hs: Vec<_> = (0..2).map(|_| s.spawn(run)).collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert!(there.iter().all(|b| *b == here));
}

// ----- the hard-disk equation of state ------------------------------------------------------------

/// Henderson's equation of state for hard disks, Z = (1 + eta^2 / 8) / (1 - eta)^2
/// (D. Henderson, Mol. Phys. 30, 971 (1975)); within ~0.5% of simulation data for eta <= 0.5.
fn henderson(eta: f64) -> f64 {
    (1.0 + eta * eta / 8.0) / (1.0 - eta).powi(2)
}

#[test]
fn elastic_disks_follow_the_hard_disk_equation_of_state() {
    for &eta in &[0.1, 0.3, 0.5] {
        let n = 1000;
        let sc = periodic_box(n, eta);
        let st = initial_state(&sc, 21, 1.0).unwrap();
        let mut e = build(
            &sc,
            st,
            EngineOptions {
                epoch: 5.0,
                ..EngineOptions::default()
            },
        )
        .unwrap();
        e.advance_to(20.0, &mut NoObserver).unwrap(); // equilibrate
                                                      // Z = PA/(NT) = 1 + sum(sigma |J|) / (2 N T t), in 8 blocks for an error bar.
        let t_block = 25.0;
        let mut z_blocks = vec![];
        for _ in 0..8 {
            let v0 = e.accounts().virial;
            let t0 = e.time();
            e.advance_to(t0 + t_block, &mut NoObserver).unwrap();
            let temp = e.energies().kinetic / n as f64;
            z_blocks.push(1.0 + (e.accounts().virial - v0) / (2.0 * n as f64 * temp * t_block));
        }
        let mean = z_blocks.iter().sum::<f64>() / 8.0;
        let sd = (z_blocks.iter().map(|z| (z - mean).powi(2)).sum::<f64>() / 7.0).sqrt();
        let err = sd / 8f64.sqrt();
        let expected = henderson(eta);
        // Tolerance: 4 standard errors plus Henderson's own accuracy (0.5%) and the finite-N
        // correction (O(1/N) ~ 0.1%).
        let tol = 4.0 * err + 0.006 * expected;
        assert!(
            (mean - expected).abs() < tol,
            "eta {eta}: Z = {mean} +- {err}, Henderson {expected}"
        );
    }
}

#[test]
fn every_event_queue_gives_the_same_bits() {
    use sweep::engine::queue::{LazyHeap, TournamentTree};
    // Events are ordered by time, ties by disk index, whatever the queue: same trajectory.
    let sc = driven_mixture();
    fn run<Q: sweep::engine::queue::EventQueue + 'static>(sc: &Scene) -> Vec<u8> {
        let st = initial_state(sc, 8, 20.0).unwrap();
        let mut e = build_with_queue::<Q>(sc, st, EngineOptions::default()).unwrap();
        e.advance_to(5.0, &mut NoObserver).unwrap();
        e.state().to_bytes()
    }
    let reference = run::<TournamentTree<8>>(&sc);
    assert_eq!(run::<TournamentTree<2>>(&sc), reference);
    assert_eq!(run::<TournamentTree<16>>(&sc), reference);
    assert_eq!(run::<LazyHeap>(&sc), reference);
}

#[test]
fn both_neighbour_scans_with_or_without_prefetching_give_the_same_bits() {
    // The branch-free scan (small N) and the scan with branches (large N) find the same contacts,
    // and prefetching (large N) changes when memory is read, nothing else: the same trajectory,
    // for the driven mixture (walls, floor) and a periodic gas.
    for (sc, t) in [(driven_mixture(), 5.0), (periodic_box(2000, 0.4), 3.0)] {
        let run = |branch_free_below: usize, prefetch_from: usize| {
            let st = initial_state(&sc, 8, 20.0).unwrap();
            let opts = EngineOptions {
                branch_free_below,
                prefetch_from,
                ..EngineOptions::default()
            };
            let mut e = build(&sc, st, opts).unwrap();
            e.advance_to(t, &mut NoObserver).unwrap();
            assert!(e.accounts().pair_collisions > 1000);
            e.state().to_bytes()
        };
        let reference = run(usize::MAX, usize::MAX);
        assert_eq!(run(0, usize::MAX), reference);
        assert_eq!(run(usize::MAX, 0), reference);
        assert_eq!(run(0, 0), reference);
    }
}

#[test]
fn tc_cut_off_makes_a_collision_soon_after_another_elastic() {
    // A hits B at t = 1 (inelastic, r = 0.5: A keeps 0.5, B leaves at 1.5); B then hits C within
    // tc = 10 of its previous collision, elastically (B stops, C leaves at 1.5); A then catches
    // B, again within tc of its last collision: elastic too. All the loss is the first one's.
    let r = 0.5;
    let mut sc = one_species(40.0, 20.0, 0.0, 3, r, Lateral::Fixed, fixed_floor());
    sc.tc = Some(10.0);
    let st = State::from_disks(
        vec![5.0, 8.0, 10.0],
        vec![5.0; 3],
        vec![2.0, 0.0, 0.0],
        vec![0.0; 3],
        vec![0; 3],
        0.0,
        1,
    );
    let mut e = build(&sc, st, checked()).unwrap();
    e.advance_to(5.0, &mut NoObserver).unwrap();
    let a = e.accounts();
    assert_eq!((a.pair_collisions, a.tc_elastic), (3, 2));
    // First collision: V_n = 2, mu = 1/2: loss (1 - r^2) mu V_n^2 / 2.
    assert!(
        (a.dissipated - (1.0 - r * r) * 0.25 * 4.0).abs() < 1e-14,
        "{}",
        a.dissipated
    );
    let s = e.state();
    let expected = [0.0, 0.5, 1.5];
    assert!(
        s.vx.iter()
            .zip(expected)
            .all(|(v, w)| (v - w).abs() < 1e-14),
        "{:?}",
        s.vx
    );
}

#[test]
fn inelastic_collapse_is_detected_and_named() {
    // Three disks in a row at constant r = 0.05 with no TC cut-off: the middle one rattles between
    // the others ever faster. Three disks collapse in finite time for r < 7 - 4 sqrt(3) = 0.072
    // (Bernu & Mazighi, J. Phys. A 23, 5745 (1990)).
    let sc = one_species(40.0, 20.0, 0.0, 3, 0.05, Lateral::Fixed, fixed_floor());
    let st = State::from_disks(
        vec![5.0, 6.5, 8.0],
        vec![5.0; 3],
        vec![1.0, 0.0, -1.0],
        vec![0.0; 3],
        vec![0; 3],
        0.0,
        1,
    );
    // In floating point the sequence ends after ~800 collisions, when the relative velocities
    // round to zero (a clump at rest): no hang, and the guard set tighter than that reports it.
    let mut e = build(&sc, st.clone(), EngineOptions::default()).unwrap();
    e.advance_to(50.0, &mut NoObserver).unwrap();
    assert!(e.accounts().pair_collisions > 500 && e.state().vx.iter().all(|v| v.abs() < 1e-12));
    let opts = EngineOptions {
        collapse_window: 1e-6,
        collapse_count: 50,
        ..EngineOptions::default()
    };
    let mut e = build(&sc, st, opts).unwrap();
    let err = e.advance_to(50.0, &mut NoObserver).unwrap_err();
    match &err {
        EngineError::InelasticCollapse {
            disks, count, time, ..
        } => {
            assert!(disks.contains(&1), "the middle disk is named: {disks:?}");
            assert!(*count > 50 && (*time - 0.5).abs() < 0.1, "{err}");
        }
        other => panic!("expected a collapse, got {other}"),
    }
    assert!(err.to_string().contains("inelastic collapse"), "{err}");
}

#[test]
fn disks_keep_their_state_index_across_the_internal_renumbering() {
    // The engine renumbers its disks cell by cell at every epoch boundary; states and snapshots
    // must still list them in the state's order. Over a short interval every disk of the state
    // moves continuously: a numbering mixed up anywhere shows as a jump of many diameters.
    let sc = driven_mixture();
    let opts = EngineOptions {
        epoch: 0.01,
        ..EngineOptions::default()
    };
    let mut e = build(&sc, initial_state(&sc, 4, 20.0).unwrap(), opts).unwrap();
    let times: Vec<f64> = (1..200).map(|k| k as f64 * 0.0049).collect();
    let mut rec = Recorder::at(&times);
    e.advance_to(1.0, &mut rec).unwrap();
    let species = e.state().species.clone();
    assert_eq!(species, initial_state(&sc, 4, 20.0).unwrap().species);
    for w in rec.seen.windows(2) {
        let dt = w[1].0 - w[0].0;
        for k in 0..sc.n() {
            let (dx, dz) = (w[1].1[k] - w[0].1[k], w[1].2[k] - w[0].2[k]);
            // Speeds stay below ~50 here (T = 20, base speed 25): a disk moves < 0.5 in dt.
            assert!(
                (dx * dx + dz * dz).sqrt() < 100.0 * dt,
                "disk {k} jumped by ({dx}, {dz}) in {dt}"
            );
        }
    }
    // Each snapshot lists the same disks as the state at the end (species per index).
    let end = e.state();
    let last = rec.seen.last().unwrap();
    let dt = 1.0 - last.0;
    for k in 0..sc.n() {
        assert!((end.x[k] - last.1[k]).abs() < 100.0 * dt + 1e-9);
    }
}

#[test]
fn the_event_tally_adds_up_to_the_events_and_agrees_with_the_accounts() {
    // Every event popped is counted once by kind: the tally's total is the engine's event
    // count, and its collisions, crossings and stale events are the accounts' (which travel with
    // the state; the tally does not). A vibrating base, a thermal floor and periodic sides.
    for sc in [
        driven_mixture(),
        driven_mixture_builder().thermal(5.0).build(),
        driven_mixture_builder().periodic_x().build(),
    ] {
        let opts = EngineOptions {
            epoch: 0.5,
            ..EngineOptions::default()
        };
        let mut e = build(&sc, initial_state(&sc, 9, 20.0).unwrap(), opts).unwrap();
        e.advance_to(5.0, &mut NoObserver).unwrap();
        let (t, a) = (*e.tally(), e.accounts().clone());
        assert_eq!(t.events(), e.events(), "{t:?}");
        assert_eq!(
            (t.pair, t.floor, t.wall, t.lid, t.crossing, t.stale),
            (
                a.pair_collisions,
                a.floor_collisions,
                a.wall_collisions,
                a.lid_collisions,
                a.cell_crossings,
                a.stale_events
            )
        );
        assert!(t.pair > 1000 && t.floor > 10 && t.crossing > 1000, "{t:?}");
        // One prediction per disk at the start and at each of the 10 epoch boundaries.
        assert_eq!(t.rebuild_predictions, 11 * sc.n() as u64);
        // Only a vibrating base is searched step by step.
        let vibrating = matches!(
            sc.vertical,
            Vertical::Walled {
                floor: Floor::Vibrating { .. }
            }
        );
        assert_eq!(t.floor_searches > 0, vibrating, "{t:?}");
        assert_eq!(t.floor_steps > 0, vibrating, "{t:?}");
        // A later tally less an earlier one counts what happened in between.
        e.advance_to(6.0, &mut NoObserver).unwrap();
        let d = e.tally().since(&t);
        assert_eq!(d.events(), e.events() - t.events());
        assert_eq!(d.rebuild_predictions, 2 * sc.n() as u64);
    }
}

// ----- pair collisions' energy by rows (EngineOptions::energy_rows) -----------------------------

/// Keeps every hand-over of the pair collisions' energy.
#[derive(Default)]
struct PairLog {
    loss: Vec<f64>,
    transfer: Vec<f64>,
    collisions: u64,
}

impl Observer for PairLog {
    fn next_sample(&self) -> f64 {
        f64::INFINITY
    }
    fn sample(&mut self, _: &Snapshot<'_>) {}
    fn pair_energy(&mut self, p: &PairEnergy) {
        self.loss.resize(p.loss.len(), 0.0);
        self.transfer.resize(p.transfer.len(), 0.0);
        self.loss.iter_mut().zip(&p.loss).for_each(|(a, v)| *a += v);
        self.transfer
            .iter_mut()
            .zip(&p.transfer)
            .for_each(|(a, v)| *a += v);
        self.collisions += p.collisions;
    }
}

/// A vertical head-on collision across a row edge: the recorded loss is the analytic
/// (1 - r^2) mu V_n^2 / 2 (mu = m/2 for equal masses: (1 - r^2) m V_n^2 / 4; the reduced mass
/// for unequal ones), placed in the midpoint's row, and the energy carried up across the edge is
/// what the lower disk gave up (the midpoint lies above the edge).
#[test]
fn pair_collision_loss_is_the_analytic_loss_in_the_midpoints_row() {
    let r = 0.8;
    for (m1, m2) in [(1.0, 1.0), (1.0, 3.0)] {
        let sc = Scene::builder(20.0, 20.0)
            .gravity(0.0)
            .species(1.0, m1, 1)
            .species(1.0, m2, 1)
            .restitution(r)
            .lateral(Lateral::Fixed)
            .vertical(fixed_floor())
            .build();
        // Centres at z = 4 and 7 closing at 2: contact at t = 1 at z = 5 and 6.
        let st = State::from_disks(
            vec![5.0, 5.0],
            vec![4.0, 7.0],
            vec![0.0, 0.0],
            vec![1.0, -1.0],
            vec![0, 1],
            0.0,
            1,
        );
        let rows = EnergyRows {
            z_lo: 0.0,
            dz: 5.25,
            rows: 3,
        };
        let opts = EngineOptions {
            energy_rows: Some(rows),
            ..checked()
        };
        let mut e = build(&sc, st, opts).unwrap();
        let mut log = PairLog::default();
        // Hand-overs at epoch boundaries (1 and 2): the contact at t = 1 falls in the second.
        e.advance_to(2.0, &mut log).unwrap();
        assert_eq!(log.collisions, 1);
        let mu = m1 * m2 / (m1 + m2);
        let loss = 0.5 * (1.0 - r * r) * mu * 4.0;
        assert!(
            (log.loss[1] - loss).abs() < 1e-14,
            "{m1} {m2}: {:?}",
            log.loss
        );
        assert_eq!((log.loss[0], log.loss[2]), (0.0, 0.0));
        assert!((log.loss[1] - e.accounts().dissipated).abs() < 1e-14);
        // The lower disk's velocity 1 -> 1 - (1 + r) mu V_n / m1.
        let v_low = 1.0 - (1.0 + r) * mu * 2.0 / m1;
        let given = 0.5 * m1 * (1.0 - v_low * v_low);
        assert!(
            (log.transfer[1] - given).abs() < 1e-14,
            "{:?}",
            log.transfer
        );
        assert_eq!(
            (log.transfer[0], log.transfer[2], log.transfer[3]),
            (0.0, 0.0, 0.0)
        );
    }
}

/// Recording the pair collisions' energy changes no bit of the trajectory.
#[test]
fn recording_pair_energy_changes_no_trajectory() {
    let sc = Scene::builder(30.0, 30.0)
        .gravity(1.0)
        .disks(200)
        .restitution(0.9)
        .lateral(Lateral::Fixed)
        .vertical(vibrating(0.5, 30.0, 0.0))
        .build();
    let st = initial_state(&sc, 7, 20.0).unwrap();
    let run = |rows: Option<EnergyRows>| {
        let opts = EngineOptions {
            energy_rows: rows,
            ..EngineOptions::default()
        };
        let mut e = build(&sc, st.clone(), opts).unwrap();
        let mut log = PairLog::default();
        e.advance_to(20.0, &mut log).unwrap();
        (e.state(), log)
    };
    let (bare, _) = run(None);
    let (recorded, log) = run(Some(EnergyRows {
        z_lo: -0.5,
        dz: 3.05,
        rows: 10,
    }));
    assert_eq!(bare, recorded);
    // And the record saw the run's collisions and losses.
    assert!(log.collisions > 1000, "{}", log.collisions);
    let lost: f64 = log.loss.iter().sum();
    assert!(lost > 0.0);
}
