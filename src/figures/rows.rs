//! The database rows a figure needs: one [`JobRow`] per job (parameters and result), and a
//! job's measurement JSON.

use rusqlite::OptionalExtension;

use super::{num, FigureError};
use crate::db::Db;

/// A job's parameters and, when it is done, its result.
#[derive(Clone, Debug)]
pub struct JobRow {
    pub id: i64,
    pub seed: i64,
    pub chain_id: Option<i64>,
    pub chain_pos: Option<i64>,
    /// The chains table's parameter: r, g, chi, R or F_r.
    pub chain_parameter: Option<String>,
    pub n: i64,
    pub n1: i64,
    pub n2: i64,
    pub lx: f64,
    pub lz: f64,
    pub lateral: String,
    pub gravity: f64,
    pub amplitude: f64,
    pub omega: f64,
    pub sigma1: f64,
    pub sigma2: Option<f64>,
    pub r11: f64,
    pub r22: Option<f64>,
    pub t_end: f64,
    pub window: Option<(f64, f64)>,
    /// Realised R, F_r, K, chi, r_eff, R_eff.
    pub r_big: f64,
    pub f_r: f64,
    pub k: f64,
    pub chi: f64,
    pub r_eff: f64,
    pub r_eff_big: f64,
    pub phi: Option<f64>,
    pub phi_err: Option<f64>,
    /// Whether `phi_err` is only a lower bound.
    pub phi_err_lower_bound: bool,
    pub rolls: Option<i64>,
    pub wall_s: Option<f64>,
    /// The job's complete scene file, as JSON (the theory overlays rebuild its scene).
    pub config_json: String,
}

impl JobRow {
    /// The job's physical parameters, for a title's smaller lines (already wrapped).
    pub fn params_line(&self) -> String {
        let mut p = vec![if self.n2 > 0 {
            format!("N₁ = {}, N₂ = {}", self.n1, self.n2)
        } else {
            format!("N = {}", self.n)
        }];
        if self.lx == self.lz {
            p.push(format!("L_x = L_z = {}", num(self.lx)));
        } else {
            p.push(format!("L_x = {}, L_z = {}", num(self.lx), num(self.lz)));
        }
        p.push(format!("{} walls", self.lateral));
        if let Some(s2) = self.sigma2.filter(|&s| self.n2 > 0 && s != self.sigma1) {
            p.push(format!("σ₂/σ₁ = {}", num(s2 / self.sigma1)));
        }
        p.push(format!("seed {}", self.seed));
        p.push(format!("g = {}", num(self.gravity)));
        p.push(format!("A = {}", num(self.amplitude)));
        p.push(format!("ω = {}", num(self.omega)));
        p.push(format!("F_r = {}", num(self.f_r)));
        p.push(format!("K = {}", num(self.k)));
        wrap(&p, 64)
    }

    /// The point, for a title's first line.
    pub fn point_label(&self) -> String {
        if self.n2 > 0 {
            format!(
                "r₁₁ = {}, r₂₂ = {}, χ = {}",
                num(self.r11),
                num(self.r22.unwrap_or(self.r11)),
                num(self.chi)
            )
        } else {
            format!("r = {} (R = {})", num(self.r11), num(self.r_big))
        }
    }

    /// The result (Phi with its error, rolls) and r_eff for mixtures, for a title's second line.
    pub fn result_label(&self) -> String {
        let mut p = Vec::new();
        if self.n2 > 0 {
            p.push(format!("r_eff = {}", num(self.r_eff)));
        }
        if let (Some(phi), Some(err)) = (self.phi, self.phi_err) {
            let bound = if self.phi_err_lower_bound { "≥" } else { "" };
            p.push(format!("Φ = {} ± {bound}{}", num(phi), num_sig(err, 2)));
        }
        if let Some(rolls) = self.rolls {
            p.push(format!("{rolls} roll{}", if rolls == 1 { "" } else { "s" }));
        }
        p.join(", ")
    }
}

/// `v` with `sig` significant digits.
pub fn num_sig(v: f64, sig: i32) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let digits = (sig - 1 - v.abs().log10().floor() as i32).max(0) as usize;
    format!("{v:.digits$}")
}

/// Joins `parts` with ", ", starting a new line before a part that would pass `width` chars.
pub fn wrap(parts: &[String], width: usize) -> String {
    let mut out = String::new();
    let mut line = 0;
    for (i, p) in parts.iter().enumerate() {
        let n = p.chars().count();
        if i > 0 {
            if line + 2 + n > width {
                out.push_str(",\n");
                line = 0;
            } else {
                out.push_str(", ");
                line += 2;
            }
        }
        out.push_str(p);
        line += n;
    }
    out
}

/// The names of the sweeps in the database, in planning order, each once.
pub fn sweep_names(db: &Db) -> Result<Vec<String>, FigureError> {
    let mut stmt = db
        .conn()
        .prepare("SELECT name FROM sweeps GROUP BY name ORDER BY MIN(id)")?;
    let names = stmt
        .query_map([], |r| r.get(0))?
        .collect::<Result<Vec<String>, _>>()?;
    Ok(names)
}

/// The jobs of `sweep` (every job when None), in id order.
pub fn load_jobs(db: &Db, sweep: Option<&str>) -> Result<Vec<JobRow>, FigureError> {
    let sql = "SELECT j.id, j.seed, j.chain_id, j.chain_pos, c.parameter, j.n, j.n1, j.n2,
                      j.lx, j.lz, j.lateral, j.gravity, j.amplitude, j.omega, j.sigma1,
                      j.sigma2, j.r11, j.r22, j.t_end, j.window_t1, j.window_t2,
                      j.R, j.F_r, j.K, j.chi, j.restitution_eff, j.R_eff,
                      r.phi, r.phi_err, r.rolls, r.wall_s, j.config_json,
                      r.phi_err_lower_bound
               FROM jobs j LEFT JOIN results r ON r.job_id = j.id
                           LEFT JOIN chains c ON c.id = j.chain_id
               WHERE ?1 IS NULL OR j.id IN (SELECT sj.job_id FROM sweep_jobs sj
                                            JOIN sweeps s ON s.id = sj.sweep_id WHERE s.name = ?1)
               ORDER BY j.id";
    let mut stmt = db.conn().prepare(sql)?;
    let rows = stmt
        .query_map([sweep], |r| {
            let w1: Option<f64> = r.get(19)?;
            let w2: Option<f64> = r.get(20)?;
            Ok(JobRow {
                id: r.get(0)?,
                seed: r.get(1)?,
                chain_id: r.get(2)?,
                chain_pos: r.get(3)?,
                chain_parameter: r.get(4)?,
                n: r.get(5)?,
                n1: r.get(6)?,
                n2: r.get(7)?,
                lx: r.get(8)?,
                lz: r.get(9)?,
                lateral: r.get(10)?,
                gravity: r.get(11)?,
                amplitude: r.get(12)?,
                omega: r.get(13)?,
                sigma1: r.get(14)?,
                sigma2: r.get(15)?,
                r11: r.get(16)?,
                r22: r.get(17)?,
                t_end: r.get(18)?,
                window: w1.zip(w2),
                r_big: r.get(21)?,
                f_r: r.get(22)?,
                k: r.get(23)?,
                chi: r.get(24)?,
                r_eff: r.get(25)?,
                r_eff_big: r.get(26)?,
                phi: r.get(27)?,
                phi_err: r.get(28)?,
                rolls: r.get(29)?,
                wall_s: r.get(30)?,
                config_json: r.get(31)?,
                phi_err_lower_bound: r.get::<_, Option<bool>>(32)?.unwrap_or(false),
            })
        })?
        .collect::<Result<Vec<_>, _>>()?;
    Ok(rows)
}

/// A job's `fields_json` and `phi_series_json` (None when absent or not measured).
pub fn measurement(db: &Db, job: i64) -> Result<(Option<String>, Option<String>), FigureError> {
    let row = db
        .conn()
        .query_row(
            "SELECT fields_json, phi_series_json FROM measurements WHERE job_id = ?1",
            [job],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .optional()?;
    Ok(row.unwrap_or((None, None)))
}

/// A job's `convergence_json` (None when it has no result or measured no Phi).
pub fn convergence(db: &Db, job: i64) -> Result<Option<String>, FigureError> {
    let row: Option<Option<String>> = db
        .conn()
        .query_row(
            "SELECT convergence_json FROM results WHERE job_id = ?1",
            [job],
            |r| r.get(0),
        )
        .optional()?;
    Ok(row.flatten())
}
