//! Stiff and extreme cases: each runs to its end with no overlap beyond tolerance, no NaN,
//! balanced energy accounts and a sane event rate, or stops early with an error naming the
//! cause. Never a hang (every run is bounded by the engine's event budget), never silent garbage.
//! Bad inputs are refused at scene time: each bad file sits next to its expected message.

use std::f64::consts::{FRAC_PI_2, PI};

use sweep::config::SceneFile;
use sweep::engine::*;

// ----- helpers ---------------------------------------------------------------------------------

/// N unit disks in a box under gravity g, the paper's restitution law; the floor is still to
/// be chosen.
fn layer_of(lx: f64, lz: f64, g: f64, n: usize, r: f64) -> SceneBuilder {
    Scene::builder(lx, lz)
        .gravity(g)
        .disks(n)
        .restitution(r)
        .velocity_law()
}

/// N unit disks in a box with a vibrating base, the paper's restitution law.
fn layer(lx: f64, lz: f64, g: f64, n: usize, r: f64, a: f64, omega: f64) -> Scene {
    layer_of(lx, lz, g, n, r).vibrating(a, omega, 0.0).build()
}

/// What a run did.
#[derive(Debug)]
struct Outcome {
    result: Result<(), EngineError>,
    t: f64,
    events: u64,
    accounts: Accounts,
    max_overlap: f64,
    /// (E_end - E_0 - injected + dissipated) / (|E_0| + injected + dissipated).
    balance: f64,
    n: usize,
}

impl Outcome {
    fn events_per_disk_time(&self) -> f64 {
        self.events as f64 / (self.n as f64 * self.t.max(1e-300))
    }
}

fn run(scene: &Scene, state: State, t_end: f64, opts: EngineOptions) -> Outcome {
    let n = scene.n();
    let mut e = build(scene, state, opts).expect("scene and state are valid");
    let en = e.energies();
    let e0 = en.kinetic + en.potential;
    let a0 = e.accounts().clone();
    let result = e.advance_to(t_end, &mut NoObserver);
    let en = e.energies();
    let a = e.accounts().clone();
    let injected = a.injected - a0.injected;
    let dissipated = a.dissipated - a0.dissipated;
    let scale = e0.abs() + injected.abs() + dissipated;
    Outcome {
        result,
        t: e.time(),
        events: e.events(),
        balance: (en.kinetic + en.potential - e0 - injected + dissipated) / scale,
        accounts: a,
        max_overlap: e.max_overlap(),
        n,
    }
}

fn checked(epoch: f64) -> EngineOptions {
    EngineOptions {
        epoch,
        check: true,
        ..EngineOptions::default()
    }
}

/// The run reached `t_end` cleanly: no error, overlaps within tolerance, every joule accounted for,
/// and fewer than `max_rate` events per disk per unit time.
#[track_caller]
fn assert_clean(o: &Outcome, t_end: f64, max_rate: f64) {
    assert!(
        o.result.is_ok(),
        "stopped: {}",
        o.result.as_ref().unwrap_err()
    );
    assert_eq!(o.t, t_end);
    assert!(o.max_overlap <= 1e-8, "overlap {:e}", o.max_overlap);
    assert!(
        o.balance.is_finite() && o.balance.abs() < 1e-9,
        "energy balance {:e}",
        o.balance
    );
    let rate = o.events_per_disk_time();
    assert!(
        rate < max_rate,
        "{rate:e} events per disk per unit time; {:?}",
        o.accounts
    );
    // The figures docs/VALIDATION.md quotes (`cargo test --release --test extreme -- --nocapture`).
    eprintln!(
        "clean to t = {t_end}: {} events ({rate:.3e} per disk per unit time), max overlap {:.1e}, \
         energy balance {:.1e}, collisions pair/floor/wall/lid {}/{}/{}/{}, tc-elastic {}",
        o.events,
        o.max_overlap,
        o.balance,
        o.accounts.pair_collisions,
        o.accounts.floor_collisions,
        o.accounts.wall_collisions,
        o.accounts.lid_collisions,
        o.accounts.tc_elastic
    );
}

// ----- gravity: very strong, very weak, none ---------------------------------------------------

#[test]
fn very_strong_gravity_g300_runs_clean() {
    // Gamma = A omega^2 / g = 1250 / 300 = 4.2: a dense, strongly driven layer.
    let sc = layer(20.0, 30.0, 300.0, 60, 0.9, 0.5, 50.0);
    let st = initial_state(&sc, 1, 100.0).unwrap();
    let o = run(&sc, st, 5.0, checked(0.5));
    assert_clean(&o, 5.0, 1e5);
    assert!(o.accounts.floor_collisions > 1000 && o.accounts.pair_collisions > 1000);
}

#[test]
fn very_weak_gravity_g1e_6_runs_clean() {
    // The disks hardly fall: they fly between base and lid; v0 = sqrt(g sigma) = 1e-3.
    let sc = layer(20.0, 30.0, 1e-6, 60, 0.9, 0.5, 50.0);
    let st = initial_state(&sc, 2, 1.0).unwrap();
    let o = run(&sc, st, 20.0, checked(1.0));
    assert_clean(&o, 20.0, 1e4);
    assert!(o.accounts.lid_collisions > 0 && o.accounts.floor_collisions > 0);
}

#[test]
fn zero_gravity_with_a_vibrating_base_runs_clean() {
    // With g = 0 the default v0 = sqrt(g sigma) is 0 and the law is the constant r.
    let sc = layer(20.0, 30.0, 0.0, 60, 0.9, 0.5, 50.0);
    let st = initial_state(&sc, 3, 1.0).unwrap();
    let o = run(&sc, st, 20.0, checked(1.0));
    assert_clean(&o, 20.0, 1e4);
    assert!(o.accounts.injected > 0.0 && o.accounts.dissipated > 0.0);
}

// ----- the base: huge acceleration, tiny amplitude ----------------------------------------------

#[test]
fn huge_base_acceleration_gamma_2e4_runs_clean() {
    // omega = 200: Gamma = 0.5 * 200^2 / 1 = 20000, base speed A omega = 100.
    let sc = layer(20.0, 60.0, 1.0, 60, 0.9, 0.5, 200.0);
    let st = initial_state(&sc, 4, 100.0).unwrap();
    let o = run(&sc, st, 5.0, checked(0.5));
    assert_clean(&o, 5.0, 1e5);
}

#[test]
fn paper_gamma_1250_dense_layer_runs_clean() {
    // The paper's base (A = 0.5, omega = 50, g = 1) under a 10-layer bed.
    let sc = layer(20.0, 60.0, 1.0, 200, 0.9, 0.5, 50.0);
    let st = initial_state(&sc, 5, 100.0).unwrap();
    let o = run(&sc, st, 5.0, checked(0.5));
    assert_clean(&o, 5.0, 1e5);
}

#[test]
fn tiny_amplitude_1e_6_runs_clean() {
    // A omega = 5e-5 and Gamma = 2.5e-3: the base is nearly a fixed floor. The gas cools by its
    // inelastic collisions; with the paper's law (alpha -> 1 at low speed) it does not collapse.
    let sc = layer(20.0, 30.0, 1.0, 60, 0.9, 1e-6, 50.0);
    let st = initial_state(&sc, 6, 1.0).unwrap();
    let o = run(&sc, st, 30.0, checked(1.0));
    assert_clean(&o, 30.0, 1e5);
    assert!(o.accounts.injected.abs() < 1e-2 * o.accounts.dissipated);
}

/// One disk dropped from z = 2 onto a base of restitution 0.5 (A, omega).
fn settle(amplitude: f64, omega: f64) -> Outcome {
    let sc = layer_of(10.0, 20.0, 1.0, 1, 1.0)
        .floor(Floor::Vibrating {
            amplitude,
            omega,
            phase: 0.0,
            restitution: 0.5,
        })
        .build();
    let st = State::from_disks(vec![5.0], vec![2.0], vec![0.0], vec![0.0], vec![0], 0.0, 1);
    run(&sc, st, 50.0, EngineOptions::default())
}

#[test]
fn disk_on_a_lossy_strongly_vibrated_base_keeps_bouncing() {
    // Gamma = 1250: the base relaunches the disk every time; nothing settles.
    let o = settle(0.5, 50.0);
    assert_clean(&o, 50.0, 1e3);
}

/// A disk settling on a lossy floor bounces ever lower (v -> 0.5 v per bounce); in exact
/// arithmetic the bounces pile up at the Zeno time 3 sqrt(3) = 5.196 of the sequence. The floor
/// gives every disk at least `VibratingBase::min_rebound` = sqrt(2 g CONTACT_TOL a) of relative
/// speed (1e-5 here), so the sequence ends in hops at the contact tolerance, g / (2 v_min) =
/// 5e4 per unit time, and the run reaches t = 50 with every joule accounted for. (Before that
/// floor the run ended in `Runaway` at t = 5.19615, the Zeno time.) The same on a base that
/// barely moves (A = 1e-6) or accelerates less than g (A = 0.01, omega = 5).
#[test]
fn disk_settling_on_a_lossy_fixed_or_weak_floor_ends_in_hops_at_the_contact_tolerance() {
    for (a, omega) in [(0.0, 0.0), (1e-6, 50.0), (0.01, 5.0)] {
        let o = settle(a, omega);
        assert_clean(&o, 50.0, 1e5);
    }
}

/// A periodic box between 3 and 4 diameters wide has 3 cells per periodic axis; every cell is
/// then adjacent to every other on both sides, no crossing ever brings the other periodic image
/// into view, and collisions through it were missed (disks at x = 0.5 and 2.0 moving at +-1 in a
/// 3.5 box overlapped by 0.5 at t = 2). Such boxes are now refused, naming the size; from 4
/// diameters on every collision is found.
#[test]
fn periodic_boxes_narrower_than_four_diameters_are_refused_and_wider_ones_find_every_collision() {
    let scene = |l: f64| {
        Scene::builder(l, l)
            .disks(2)
            .restitution(1.0)
            .periodic_x()
            .periodic_z()
            .build()
    };
    for (vx, vz) in [(1.0, 0.0), (0.7, 0.3)] {
        let st = State::from_disks(
            vec![0.5, 2.0],
            vec![1.5, 1.5],
            vec![vx, -vx],
            vec![vz, -vz],
            vec![0, 0],
            0.0,
            1,
        );
        for l in [3.0, 3.2, 3.5, 3.9] {
            let err = build(&scene(l), st.clone(), checked(1.0))
                .err()
                .expect("refused");
            assert!(
                err.to_string()
                    .contains("must be more than 4 largest diameters"),
                "{err}"
            );
        }
        for l in [4.1, 4.5, 5.5] {
            let o = run(&scene(l), st.clone(), 100.0, checked(1.0));
            assert_clean(&o, 100.0, 1e4);
            assert!(o.accounts.pair_collisions > 10);
        }
    }
}

// ----- single disks at the crest and on the base -------------------------------------------------

/// The first contact of a parabola with the sinusoidal base, marching by 1e-6 and bisecting.
fn brute_force_contact(z0: f64, vz0: f64, g: f64, amp: f64, omega: f64, phase: f64) -> f64 {
    let gap = |t: f64| z0 + vz0 * t - 0.5 * g * t * t - 0.5 - amp * (omega * t + phase).sin();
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

/// One disk at height z0 moving at vz0 over the base A = 0.5, omega = 50 (phase 0), g = 1.
fn one_disk(z0: f64, vz0: f64) -> (Scene, State) {
    let sc = layer(10.0, 20.0, 1.0, 1, 1.0, 0.5, 50.0);
    let st = State::from_disks(vec![5.0], vec![z0], vec![0.0], vec![vz0], vec![0], 0.0, 1);
    (sc, st)
}

/// Snapshot recorder at given times.
struct At {
    times: Vec<f64>,
    seen: Vec<(f64, f64, u64)>,
}

impl Observer for At {
    fn next_sample(&self) -> f64 {
        self.times
            .get(self.seen.len())
            .copied()
            .unwrap_or(f64::INFINITY)
    }
    fn sample(&mut self, s: &Snapshot<'_>) {
        self.seen
            .push((s.z[0], s.vz[0], s.accounts.floor_collisions));
    }
}

#[test]
fn disk_dropped_exactly_onto_the_crest_bounces_there() {
    // Crest at omega t = pi/2; the disk falls from rest so that its bottom meets the crest then.
    let (g, amp, omega) = (1.0, 0.5, 50.0);
    let tc = FRAC_PI_2 / omega;
    let z0 = amp + 0.5 + 0.5 * g * tc * tc;
    let (sc, st) = one_disk(z0, 0.0);
    let mut e = build(&sc, st, checked(1.0)).unwrap();
    let mut rec = At {
        times: vec![tc - 1e-9, tc + 1e-3],
        seen: vec![],
    };
    e.advance_to(0.1, &mut rec).unwrap();
    assert_eq!(rec.seen[0].2, 0, "no contact before the crest");
    assert_eq!(rec.seen[1].2, 1, "one contact at the crest");
    // The base is at rest at its crest: the disk leaves with +g tc (elastic in the base's frame).
    let v_after = rec.seen[1].1 + g * 1e-3;
    assert!((v_after - g * tc).abs() < 1e-6, "{v_after} vs {}", g * tc);
    assert!(e.max_overlap() <= 1e-8);
}

#[test]
fn disk_whose_apex_grazes_the_crest_from_above_does_not_touch_it() {
    // Apex 1e-10 above the crest at the crest's instant: the first contact is the brute-force one,
    // on a later rise of the base, not at the crest.
    let (g, amp, omega) = (1.0, 0.5, 50.0);
    let tc = FRAC_PI_2 / omega;
    let z_apex = amp + 0.5 + 1e-10;
    let (z0, vz0) = (z_apex - 0.5 * g * tc * tc, g * tc);
    let exact = brute_force_contact(z0, vz0, g, amp, omega, 0.0);
    assert!(exact > tc + 0.01);
    let (sc, st) = one_disk(z0, vz0);
    let mut e = build(&sc, st, checked(1.0)).unwrap();
    let mut rec = At {
        times: vec![exact - 1e-7, exact + 1e-7],
        seen: vec![],
    };
    e.advance_to(exact + 1e-6, &mut rec).unwrap();
    assert_eq!(rec.seen[0].2, 0, "no contact before {exact}");
    assert_eq!(rec.seen[1].2, 1);
    assert!(e.max_overlap() <= 1e-8);
}

#[test]
fn disk_whose_apex_grazes_the_crest_from_below_touches_it_gently() {
    // Apex 1e-10 below the crest: the disk touches the base just before the crest, at a relative
    // speed ~ sqrt(2 (A omega^2 + g) 1e-10); no overlap, and the accounts balance.
    let (g, amp, omega) = (1.0, 0.5, 50.0);
    let tc = FRAC_PI_2 / omega;
    let z_apex = amp + 0.5 - 1e-10;
    let (z0, vz0) = (z_apex - 0.5 * g * tc * tc, g * tc);
    let exact = brute_force_contact(z0, vz0, g, amp, omega, 0.0);
    assert!(exact < tc && exact > tc - 1e-4, "{exact} vs crest {tc}");
    let (sc, st) = one_disk(z0, vz0);
    let o = run(&sc, st.clone(), 1.0, checked(1.0));
    assert_clean(&o, 1.0, 1e4);
    let mut e = build(&sc, st, checked(1.0)).unwrap();
    let mut rec = At {
        times: vec![exact - 1e-7, exact + 1e-7],
        seen: vec![],
    };
    e.advance_to(exact + 1e-6, &mut rec).unwrap();
    assert_eq!((rec.seen[0].2, rec.seen[1].2), (0, 1));
}

#[test]
fn disk_at_rest_on_the_rising_base_at_t0_is_launched() {
    // Phase 0: base at z = 0 moving up at A omega = 25; the disk rests on it.
    let (sc, st) = one_disk(0.5, 0.0);
    let mut e = build(&sc, st, checked(1.0)).unwrap();
    let mut rec = At {
        times: vec![1e-9],
        seen: vec![],
    };
    e.advance_to(1.0, &mut rec).unwrap();
    assert_eq!(rec.seen[0].2, 1, "hit at t = 0");
    assert!((rec.seen[0].1 - 50.0).abs() < 1e-6, "leaves at 2 A omega");
    assert!(e.max_overlap() <= 1e-8);
}

#[test]
fn disk_at_rest_on_the_falling_base_at_t0_is_left_behind() {
    // Phase pi: the base moves down at 25 and the disk resting on it falls freely.
    let sc = layer_of(10.0, 20.0, 1.0, 1, 1.0)
        .vibrating(0.5, 50.0, PI)
        .build();
    let st = State::from_disks(vec![5.0], vec![0.5], vec![0.0], vec![0.0], vec![0], PI, 1);
    let exact = brute_force_contact(0.5 + 1e-13, 0.0, 1.0, 0.5, 50.0, PI);
    assert!(exact > 0.05);
    let o = run(&sc, st, 5.0, checked(1.0));
    assert_clean(&o, 5.0, 1e4);
}

/// A disk at rest on a fixed floor (A = 0) under gravity: the contact at once leaves it with
/// the minimum rebound sqrt(2 g CONTACT_TOL a) = 1e-5, so it hops 1e-10 high, 5e4 times per unit
/// time, and stays where it is. (Before the minimum rebound applied to fixed floors, it looped
/// on zero-time collisions until `Runaway` at t = 0.)
#[test]
fn disk_at_rest_on_a_fixed_floor_hops_in_place() {
    let sc = layer_of(10.0, 20.0, 1.0, 1, 1.0)
        .vibrating(0.0, 0.0, 0.0)
        .build();
    let st = State::from_disks(vec![5.0], vec![0.5], vec![0.0], vec![0.0], vec![0], 0.0, 1);
    let o = run(&sc, st.clone(), 10.0, checked(1.0));
    assert_clean(&o, 10.0, 1e5);
    let mut e = build(&sc, st, checked(1.0)).unwrap();
    e.advance_to(10.0, &mut NoObserver).unwrap();
    let s = e.state();
    assert!(
        (s.z[0] - 0.5).abs() < 1e-9 && s.vz[0].abs() <= 1.0001e-5,
        "{s:?}"
    );
    assert!(
        e.accounts().injected < 1e-9,
        "hopping injects only {:e}",
        e.accounts().injected
    );
}

// ----- strong dissipation: inelastic collapse and its two cures ---------------------------------

fn dense_dissipative_layer(law: RestitutionLaw, tc: Option<f64>) -> Scene {
    // 10 layers of disks with r = 0.5 on the paper's base.
    layer_of(20.0, 60.0, 1.0, 200, 0.5)
        .vibrating(0.5, 50.0, 0.0)
        .law(law)
        .tc(tc)
        .build()
}

#[test]
fn constant_r_0_5_dense_layer_collapses_and_says_so() {
    let sc = dense_dissipative_layer(RestitutionLaw::Constant, None);
    let st = initial_state(&sc, 8, 10.0).unwrap();
    let o = run(&sc, st, 20.0, EngineOptions::default());
    let err = o
        .result
        .expect_err("a constant r = 0.5 dense layer collapses");
    let msg = err.to_string();
    eprintln!("stopped at t = {} after {} events: {msg}", o.t, o.events);
    assert!(
        matches!(
            err,
            EngineError::InelasticCollapse { .. } | EngineError::Runaway { .. }
        ),
        "{msg}"
    );
    assert!(
        msg.contains("inelastic collapse") || msg.contains("runaway"),
        "{msg}"
    );
    assert!(
        o.max_overlap <= 1e-8,
        "no overlap before the stop: {:e}",
        o.max_overlap
    );
}

#[test]
fn constant_r_0_5_homogeneous_cooling_collapses_and_says_so() {
    // The classic collapse (McNamara & Young 1994): dense, strongly inelastic, no gravity.
    let n = 400;
    let sc = Scene::periodic_box(n, 0.4, 0.5);
    let st = initial_state(&sc, 9, 1.0).unwrap();
    let o = run(&sc, st, 1e6, EngineOptions::default());
    let err = o.result.expect_err("collapse");
    eprintln!("stopped at t = {} after {} events: {err}", o.t, o.events);
    assert!(
        matches!(err, EngineError::InelasticCollapse { .. }),
        "{err}"
    );
    assert!(err.to_string().contains("enable the TC cut-off"), "{err}");
}

#[test]
fn velocity_dependent_law_prevents_the_collapse() {
    let sc = dense_dissipative_layer(RestitutionLaw::VelocityDependent { v0: None }, None);
    let st = initial_state(&sc, 8, 10.0).unwrap();
    let o = run(&sc, st, 20.0, checked(1.0));
    assert_clean(&o, 20.0, 1e5);
}

#[test]
fn tc_cut_off_prevents_the_collapse() {
    let sc = dense_dissipative_layer(RestitutionLaw::Constant, Some(1e-4));
    let st = initial_state(&sc, 8, 10.0).unwrap();
    let o = run(&sc, st, 20.0, checked(1.0));
    assert_clean(&o, 20.0, 1e5);
    assert!(
        o.accounts.tc_elastic > 0,
        "the cut-off was used: {:?}",
        o.accounts
    );
}

// ----- geometry: dense packing, size ratio 10, one and two disks, a one-disk-wide box -------------

#[test]
fn near_jamming_area_fraction_0_8_elastic_runs_clean() {
    let n = 400;
    let sc = Scene::periodic_box(n, 0.8, 1.0);
    let st = initial_state(&sc, 10, 1.0).unwrap();
    let o = run(&sc, st, 5.0, checked(0.5));
    // ~40 collisions per disk per unit time at eta = 0.8 and T = 1.
    assert_clean(&o, 5.0, 1e4);
    assert!(o.accounts.pair_collisions > 10 * n as u64);
}

#[test]
fn area_fraction_beyond_close_packing_is_refused() {
    let n = 400;
    let sc = Scene::periodic_box(n, 0.92, 1.0);
    let err = initial_state(&sc, 1, 1.0).unwrap_err();
    assert!(err.to_string().contains("cannot place 400 disks"), "{err}");
}

#[test]
fn diameter_ratio_0_1_mixture_conserves_energy() {
    let sc = Scene::builder(30.0, 30.0)
        .species(1.0, 1.0, 100)
        .species(0.1, 1.0, 1000)
        .restitution(1.0)
        .periodic_x()
        .periodic_z()
        .build();
    let st = initial_state(&sc, 11, 1.0).unwrap();
    let o = run(&sc, st, 10.0, checked(1.0));
    assert_clean(&o, 10.0, 1e4);
    assert!(o.balance.abs() < 1e-12);
}

#[test]
fn diameter_ratio_0_1_driven_mixture_runs_clean() {
    let sc = Scene::builder(20.0, 40.0)
        .gravity(1.0)
        .species(1.0, 1.0, 100)
        .species(0.1, 1.0, 400)
        .restitution(0.9)
        .velocity_law()
        .vibrating(0.5, 50.0, 0.0)
        .build();
    let st = initial_state(&sc, 12, 50.0).unwrap();
    let o = run(&sc, st, 5.0, checked(0.5));
    assert_clean(&o, 5.0, 1e5);
}

#[test]
fn one_disk_on_the_base_runs_clean() {
    let sc = layer(10.0, 20.0, 1.0, 1, 0.9, 0.5, 50.0);
    let st = initial_state(&sc, 13, 1.0).unwrap();
    let o = run(&sc, st, 100.0, checked(1.0));
    assert_clean(&o, 100.0, 1e4);
    assert_eq!(o.accounts.pair_collisions, 0);
}

#[test]
fn two_disks_in_a_periodic_box_collide_forever_elastically() {
    // Two disks bounce head-on around a period of 5 diameters.
    let sc = Scene::builder(5.0, 5.0)
        .disks(2)
        .restitution(1.0)
        .periodic_x()
        .periodic_z()
        .build();
    let st = State::from_disks(
        vec![0.5, 2.0],
        vec![1.5, 1.5],
        vec![1.0, -1.0],
        vec![0.0, 0.0],
        vec![0, 0],
        0.0,
        1,
    );
    let o = run(&sc, st, 100.0, checked(1.0));
    assert_clean(&o, 100.0, 1e4);
    // A gap of 0.5 closes at speed 2 (t = 0.25), then 3 around the period (1.5 each time):
    // 1 + 66 collisions before t = 100.
    let expected = 67;
    assert!(
        o.accounts.pair_collisions.abs_diff(expected) <= 1,
        "{:?}",
        o.accounts
    );
}

#[test]
fn box_one_disk_wide_stacks_a_column() {
    // L_x = 1.5: the disks cannot pass each other; a vibrated column of 10.
    let sc = layer(1.5, 40.0, 1.0, 10, 0.9, 0.5, 50.0);
    let st = initial_state(&sc, 14, 10.0).unwrap();
    let o = run(&sc, st, 20.0, checked(1.0));
    assert_clean(&o, 20.0, 1e5);
    assert!(o.accounts.wall_collisions > 0);
}

#[test]
fn periodic_box_narrower_than_four_disks_is_refused() {
    let sc = layer_of(1.5, 40.0, 1.0, 10, 0.9)
        .vibrating(0.5, 50.0, 0.0)
        .periodic_x()
        .build();
    let st = initial_state(&sc, 14, 10.0).unwrap();
    let err = build(&sc, st, EngineOptions::default())
        .err()
        .expect("refused");
    assert!(
        err.to_string()
            .contains("must be more than 4 largest diameters"),
        "{err}"
    );
}

// ----- long runs (10^7 events here; 10^9 in `sweep validate --long`) -----------------------------

#[test]
fn elastic_gas_under_gravity_drifts_at_round_off_over_1e7_events() {
    let sc = Scene::builder(40.0, 40.0)
        .gravity(1.0)
        .disks(400)
        .restitution(1.0)
        .vibrating(0.0, 0.0, 0.0)
        .build();
    let st = initial_state(&sc, 15, 4.0).unwrap();
    let mut e = build(
        &sc,
        st,
        EngineOptions {
            epoch: 5.0,
            ..EngineOptions::default()
        },
    )
    .unwrap();
    let en = e.energies();
    let e0 = en.kinetic + en.potential;
    let mut drift = vec![];
    while e.events() < 10_000_000 {
        let t = e.time() + 50.0;
        e.advance_to(t, &mut NoObserver).unwrap();
        let en = e.energies();
        drift.push((e.events(), (en.kinetic + en.potential - e0) / e0));
    }
    let &(events, d) = drift.last().unwrap();
    eprintln!(
        "dE/E = {d:e} after {events} events ({:e} per event)",
        d / events as f64
    );
    assert!(d.abs() < f64::EPSILON * events as f64, "drift {d:e}");
    assert!(e.max_overlap() <= 1e-8);
}

// ----- bad inputs, refused at scene time ---------------------------------------------------------

const GOOD: &str = r#"
gravity = 1.0
[box]
lx = 20.0
lz = 20.0
[base]
amplitude = 0.5
omega = 50.0
[[species]]
count = 10
[restitution]
r11 = 0.9
[init]
seed = 1
[run]
t_end = 1.0
"#;

/// Replaces the line starting with `key =` in the section `section` (or adds it there).
fn with(section: &str, key: &str, value: &str) -> String {
    let mut out = vec![];
    let mut current = String::new();
    let mut done = false;
    let lines: Vec<&str> = GOOD.lines().collect();
    for (k, line) in lines.iter().enumerate() {
        let t = line.trim();
        if t.starts_with('[') {
            current = t.trim_matches(|c| c == '[' || c == ']').to_string();
        }
        if current == section && t.starts_with(&format!("{key} =")) {
            out.push(format!("{key} = {value}"));
            done = true;
            continue;
        }
        out.push(line.to_string());
        let next_is_section = lines.get(k + 1).is_none_or(|l| l.trim().starts_with('['));
        if !done && current == section && next_is_section {
            out.push(format!("{key} = {value}"));
            done = true;
        }
    }
    assert!(done, "no section {section}");
    out.join("\n")
}

/// Parses and validates; the error text (parse or validation).
fn refusal(text: &str) -> String {
    match SceneFile::parse(text) {
        Err(e) => e.to_string(),
        Ok(f) => match f.into_run() {
            Err(e) => e.to_string(),
            Ok(run) => panic!("accepted: {run:?}"),
        },
    }
}

#[test]
fn the_good_file_is_accepted() {
    let run = SceneFile::parse(GOOD).unwrap().into_run().unwrap();
    assert_eq!(run.scene.n(), 10);
}

#[test]
fn extreme_inputs_are_refused_with_a_clear_message() {
    let cases: &[(String, &str)] = &[
        (
            with("species", "count", "0"),
            "the scene has no disks (N = 0)",
        ),
        (
            with("species", "count", "-3"),
            "invalid value: integer `-3`",
        ),
        (
            with("species", "diameter", "-1.0"),
            "`species[0].diameter` = -1 is out of range",
        ),
        (
            with("species", "mass", "0.0"),
            "`species[0].mass` = 0 is out of range",
        ),
        (with("box", "lx", "-20.0"), "`lx` = -20 is out of range"),
        (with("box", "lz", "0.0"), "`lz` = 0 is out of range"),
        (
            with("restitution", "r11", "1.2"),
            "`r11` = 1.2 is out of range: allowed 0 < r <= 1",
        ),
        (
            with("restitution", "r11", "0.0"),
            "`r11` = 0 is out of range",
        ),
        (with("box", "lx", "0.5"), "does not fit in the 0.5 x 20 box"),
        (
            with("species", "diameter", "25.0"),
            "does not fit in the 20 x 20 box",
        ),
        (
            with("base", "omega", "0.0"),
            "`omega` = 0 is out of range: allowed > 0 when amplitude > 0",
        ),
        (
            with("base", "amplitude", "-0.5"),
            "`amplitude` = -0.5 is out of range",
        ),
        (with("base", "amplitude", "10.0"), "the base stroke 2A = 20"),
        (
            with("base", "restitution", "1.5"),
            "`base_restitution` = 1.5 is out of range",
        ),
        // NaN and infinities, which TOML can spell.
        (with("box", "lx", "nan"), "`lx` = NaN is out of range"),
        (with("box", "lz", "inf"), "`lz` = inf is out of range"),
        (
            with("", "gravity", "nan"),
            "`gravity` = NaN is out of range",
        ),
        (
            with("", "gravity", "-1.0"),
            "`gravity` = -1 is out of range",
        ),
        (
            with("base", "amplitude", "nan"),
            "`amplitude` = NaN is out of range",
        ),
        (
            with("base", "omega", "nan"),
            "`omega` = NaN is out of range",
        ),
        (
            with("base", "phase", "nan"),
            "`phase` = NaN is out of range",
        ),
        (
            with("species", "mass", "nan"),
            "`species[0].mass` = NaN is out of range",
        ),
        (
            with("restitution", "r11", "nan"),
            "`r11` = NaN is out of range",
        ),
        (
            with("restitution", "tc", "nan"),
            "`tc` = NaN is out of range",
        ),
        (
            with("restitution", "v0", "-1.0"),
            "`v0` = -1 is out of range",
        ),
        (
            with("run", "t_end", "nan"),
            "`run.t_end` = NaN is out of range",
        ),
        (
            with("run", "epoch", "0.0"),
            "`run.epoch` = 0 is out of range",
        ),
        (
            with("init", "temperature", "nan"),
            "`init.temperature` = NaN is out of range",
        ),
        (
            with("box", "lateral", "\"sideways\""),
            "unknown variant `sideways`",
        ),
        (with("box", "lx2", "1.0"), "unknown field `lx2`"),
        (
            with("restitution", "r22", "0.9"),
            "`restitution.r22` and `r12` need a second [[species]]",
        ),
    ];
    for (text, expected) in cases {
        let msg = refusal(text);
        assert!(
            msg.contains(expected),
            "expected `{expected}` in the error, got `{msg}` for\n{text}"
        );
    }
}

#[test]
fn gravity_with_a_periodic_z_is_refused() {
    let text = with("base", "kind", "\"periodic\"");
    assert!(refusal(&text).contains("`gravity` = 1 is out of range: allowed 0 when z is periodic"));
}

#[test]
fn bad_states_are_refused_when_the_engine_is_built() {
    let sc = layer(10.0, 20.0, 1.0, 2, 1.0, 0.5, 50.0);
    let bad = |x: Vec<f64>, z: Vec<f64>| {
        let st = State::from_disks(x, z, vec![0.0; 2], vec![0.0; 2], vec![0, 0], 0.0, 1);
        build(&sc, st, EngineOptions::default())
            .err()
            .expect("refused")
            .to_string()
    };
    assert!(bad(vec![f64::NAN, 3.0], vec![5.0, 5.0]).contains("`x` of disk 0 is NaN"));
    assert!(bad(vec![5.0, 5.5], vec![5.0, 5.0]).contains("overlap"));
    // Below the base's surface at t = 0 (the base is at z = 0 then): overlap with the floor.
    assert!(bad(vec![5.0, 8.0], vec![0.3, 5.0]).contains("disk 0 and the floor"));
    let st = State::from_disks(vec![5.0], vec![5.0], vec![0.0], vec![0.0], vec![0], 0.0, 1);
    let e = build(&sc, st, EngineOptions::default())
        .err()
        .expect("refused");
    assert!(
        e.to_string().contains("the state has 1 disks, the scene 2"),
        "{e}"
    );
    let st = State::from_disks(
        vec![3.0, 6.0],
        vec![5.0, 5.0],
        vec![0.0; 2],
        vec![0.0; 2],
        vec![0, 0],
        0.0,
        1,
    );
    let e = build(
        &sc,
        st,
        EngineOptions {
            epoch: 0.0,
            ..EngineOptions::default()
        },
    )
    .err()
    .expect("refused");
    assert!(e.to_string().contains("`epoch` = 0 is out of range"), "{e}");
}

// ----- a dense bed coming to rest on the floor ---------------------------------------------------

/// 1630 disks at area fraction 0.8 in a 40 x 40 box on a fixed floor, nearly elastic (the
/// velocity-dependent law, r = 0.99), starting at rest from the placement: the bed settles.
fn dense_bed(tc: Option<f64>) -> sweep::config::RunConfig {
    let tc = tc.map(|t| format!("tc = {t:e}")).unwrap_or_default();
    let text = format!(
        r#"
        name = "dense-bed"
        gravity = 1.0
        [box]
        lx = 40.0
        lz = 40.0
        [base]
        amplitude = 0.0
        omega = 50.0
        [[species]]
        count = 1630
        [restitution]
        r11 = 0.99
        law = "velocity"
        {tc}
        [init]
        seed = 1
        temperature = 1e-8
        [run]
        t_end = 5.0
        "#
    );
    SceneFile::parse(&text).unwrap().into_run().unwrap()
}

fn run_config(c: &sweep::config::RunConfig) -> Outcome {
    assert!((c.scene.area_fraction() - 0.8).abs() < 0.01);
    let st = initial_state(&c.scene, c.seed, c.temperature).unwrap();
    let opts = EngineOptions {
        epoch: c.epoch,
        ..EngineOptions::default()
    };
    run(&c.scene, st, c.t_end, opts)
}

#[test]
fn dense_bed_coming_to_rest_stops_with_a_runaway_that_names_tc() {
    // Measured: the lowest disks hop on the floor at the contact tolerance and knock the disks
    // above them ever faster as the bed loses its energy; the event budget stops the run at
    // t = 3.516 after 3.64e7 events (2.63e7 in its last epoch, disks 0-3 and 38 the busiest).
    let o = run_config(&dense_bed(None));
    let err = o
        .result
        .expect_err("the settling bed outruns the event budget");
    let msg = err.to_string();
    eprintln!("stopped at t = {} after {} events: {msg}", o.t, o.events);
    assert!(matches!(err, EngineError::Runaway { .. }), "{msg}");
    assert!(msg.contains("the TC cut-off `tc`"), "{msg}");
    assert!(o.max_overlap <= 1e-8, "overlap {:e}", o.max_overlap);
}

#[test]
fn dense_bed_runs_with_the_tc_cut_off_the_runaway_names() {
    // The setting the runaway's message names: collisions of a disk within tc = 1e-3 of its
    // previous one are elastic, the bed keeps a little agitation and the event rate stays low.
    // Measured: to t = 5 in 9.6e6 events (1.2e3 per disk per unit time), 7.1e6 of the 7.6e6 pair
    // collisions made elastic by the cut-off.
    let o = run_config(&dense_bed(Some(1e-3)));
    assert_clean(&o, 5.0, 1e4);
    assert!(o.accounts.tc_elastic > 0, "{:?}", o.accounts);
}
