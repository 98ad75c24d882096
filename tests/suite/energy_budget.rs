//! The energy budget of `observe.energy_budget` in short MD runs: exact zeros of an elastic gas,
//! and the steady state's balance of the flux through a row's top against the injection minus
//! the loss below.

use sweep::config::SceneFile;
use sweep::observe::EnergyBudgetReport;
use sweep::run::{run, RunControl, RunOutcome, Start};

use crate::SMALL_VIBRATED_SCENE;

/// The budget of the small vibrated scene with `r11`, run to `t_end` and averaged over
/// [`t1`, `t_end`].
fn budget(r11: &str, t1: f64, t_end: f64) -> EnergyBudgetReport {
    let text = SMALL_VIBRATED_SCENE
        .replace("r11 = 0.9", &format!("r11 = {r11}"))
        .replace("t_end = 100.0", &format!("t_end = {t_end}"))
        .replace(
            "window = [30.0, 100.0]",
            &format!("window = [{t1}, {t_end}]\nfields = true\nenergy_budget = true"),
        );
    let config = SceneFile::parse(&text).unwrap().into_run().unwrap();
    let outcome = RunControl::unattended(|c| run(&config, Start::Fresh, c)).unwrap();
    let RunOutcome::Finished(report) = outcome else {
        panic!("interrupted")
    };
    report.measurement.unwrap().energy_budget.unwrap()
}

/// r = 1: no pair collision loses energy, so every row's loss is exactly zero, while the
/// collisions still carry energy across the rows' edges.
#[test]
fn elastic_gas_loses_nothing_in_pair_collisions() {
    let b = budget("1.0", 5.0, 20.0);
    assert!(b.rows.iter().all(|r| r.loss == 0.0), "{:?}", b.rows);
    assert!(b.edges.iter().any(|e| e.collisional_flux > 0.0));
    assert!(b.injection > 0.0);
}

/// In a steady state (r = 0.9, the layer settled by t = 30), the energy carried up through the
/// top of the k lowest rows (kinetic plus collisional flux) equals the injection minus what
/// those rows lose (pair collisions, gravity work, storage), within 3.5 standard errors of the
/// difference; and the flux through the top of the box is zero.
#[test]
fn flux_through_the_bottom_rows_balances_injection_minus_loss() {
    let b = budget("0.9", 30.0, 100.0);
    let dz = b.rows[0].z_hi - b.rows[0].z_lo;
    let (mut below, mut below_var) = (b.injection, b.injection_err.powi(2));
    for k in 1..b.rows.len() {
        let r = &b.rows[k - 1];
        below -= (r.loss - r.gravity_work + r.storage) * dz;
        below_var +=
            (r.loss_err.powi(2) + r.gravity_work_err.powi(2) + r.storage_err.powi(2)) * dz * dz;
        let e = &b.edges[k];
        let up = e.kinetic_flux + e.collisional_flux;
        let err = (below_var + e.kinetic_flux_err.powi(2) + e.collisional_flux_err.powi(2)).sqrt();
        assert!(
            (up - below).abs() < 3.5 * err,
            "edge {k} at z = {}: flux {up} against injection minus loss below {below} +- {err}",
            e.z
        );
        // The balance is not trivially wide: the loss below is resolved.
        if k == 1 {
            assert!(r.loss * dz > 5.0 * r.loss_err * dz, "{r:?}");
        }
    }
    let top = b.edges.last().unwrap();
    assert_eq!((top.kinetic_flux, top.collisional_flux), (0.0, 0.0));
}
