//! Figures from a sweep database: which rows become which plot, drawn as the paper draws them.
//!
//! Reading is all from the database: `jobs` (parameters), `results` (Phi, its error, rolls,
//! wall time), `measurements` (fields and Phi per sub-window, as JSON) and `states` (the final
//! configuration, for the disk snapshot). [`write_figures`] is the only function here that
//! writes files.
//!
//! Which figures a database yields:
//! - per finished job with fields: the velocity field as arrows normalised by v_max
//!   (`velocity`), the number density (`density`), the temperature of species 1
//!   (`temperature`) and, for mixtures, n_1 (`density1`), T_1/T_2 (`temperature-ratio`) and
//!   gamma = n_2/n_1 (`density-ratio`);
//! - per finished job with a final state: the disks by species (`snapshot`);
//! - per finished job with at least two sub-windows: Phi(t) (`phi-time`);
//! - per sweep, outside chains: Phi against the swept number with error bars
//!   (`phi-vs-<axis>`), averaged over seeds; a phase diagram in the (F_r, R) plane with the
//!   roll count as the marker when both vary (`phase-diagram`);
//! - per sweep with chains: Phi against the chained value, each monotone leg of each chain its
//!   own series, decreasing legs solid with filled markers and increasing legs dashed with
//!   open ones (`hysteresis`);
//! - per database with mixtures outside chains: |Phi| against r_eff over the pure gas's
//!   |Phi|(r) at the same N, box and driving (`phi-vs-reff`);
//! - per refinement (`sweep refine`, `boundaries.rs`): Phi against the parameter of each
//!   boundary's probes with its bracket marked (`bracket`), and with `across` the boundaries as
//!   intervals in the (across, parameter) plane (`boundaries`);
//! - with `Options::theory` (`theory.rs`): the hydrodynamic threshold R_c(F_r) over phase
//!   diagrams and over boundaries in R against F_r, and per job without rolls the base state
//!   beside the row-averaged fields (`theory-density`, `theory-temperature`).

mod boundaries;
mod rows;
mod theory;

use std::collections::BTreeMap;
use std::path::PathBuf;

use crate::db::{Db, DbError};
use crate::engine::State;
use crate::observe::{ConvergenceRow, Fields, SubWindow};
use crate::plot::{
    Disk, DiskSnapshot, Extent, Figure, LegendPosition, LinePlot, LineStyle, Marker, PhaseDiagram,
    PhasePoint, PlotError, Point, ScalarMap, Series, VectorMap,
};

pub use rows::{load_jobs, num_sig, sweep_names, wrap, JobRow};

/// Why figures could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    #[error(transparent)]
    Db(#[from] DbError),
    #[error("database query failed: {0}")]
    Sql(#[from] rusqlite::Error),
    #[error("job {job}: cannot decode its `{what}` JSON: {source}")]
    Json {
        job: i64,
        what: &'static str,
        source: serde_json::Error,
    },
    #[error("job {job}: cannot decode its final state: {why}")]
    State { job: i64, why: String },
    #[error("figure `{name}`: {source}")]
    Plot { name: String, source: PlotError },
    #[error("cannot create the directory `{path}`: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("no sweep named `{0}` in the database")]
    NoSweep(String),
}

/// What a figure shows; its file name starts with [`Kind::name`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Kind {
    Velocity,
    Density,
    Density1,
    Temperature,
    TemperatureRatio,
    DensityRatio,
    Snapshot,
    PhiTime,
    PhiParameter,
    Hysteresis,
    PhaseDiagram,
    PhiReff,
    /// `sweep refine`: Phi against the parameter, the bracket marked.
    Bracket,
    /// `sweep refine`: the boundaries as intervals in the (across, parameter) plane.
    Boundaries,
    /// The base state's density beside the row-averaged MD density (`--theory`).
    TheoryDensity,
    /// The base state's temperature beside the row-averaged MD temperature (`--theory`).
    TheoryTemperature,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::Velocity => "velocity",
            Kind::Density => "density",
            Kind::Density1 => "density1",
            Kind::Temperature => "temperature",
            Kind::TemperatureRatio => "temperature-ratio",
            Kind::DensityRatio => "density-ratio",
            Kind::Snapshot => "snapshot",
            Kind::PhiTime => "phi-time",
            Kind::PhiParameter => "phi-vs",
            Kind::Hysteresis => "hysteresis",
            Kind::PhaseDiagram => "phase-diagram",
            Kind::PhiReff => "phi-vs-reff",
            Kind::Bracket => "bracket",
            Kind::Boundaries => "boundaries",
            Kind::TheoryDensity => "theory-density",
            Kind::TheoryTemperature => "theory-temperature",
        }
    }
}

/// One figure ready to render: its kind, file stem (relative to the output directory, without
/// extension), the job it belongs to (per-job figures) and the figure itself.
pub struct Drawn {
    pub kind: Kind,
    pub stem: String,
    pub job: Option<i64>,
    pub figure: Box<dyn Figure>,
}

/// Output formats.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Formats {
    pub svg: bool,
    pub png: bool,
}

/// What [`write_figures`] draws.
#[derive(Clone, Debug)]
pub struct Options {
    pub out: PathBuf,
    /// Only these sweeps (all when empty).
    pub sweeps: Vec<String>,
    pub formats: Formats,
    /// Draw the per-job figures (maps, snapshot, Phi(t)) too.
    pub per_job: bool,
    /// Add the hydrodynamic theory: R_c(F_r) curves, and base states for jobs without rolls.
    pub theory: bool,
}

/// A written file.
#[derive(Clone, Debug)]
pub struct Written {
    pub kind: Kind,
    pub path: PathBuf,
    pub job: Option<i64>,
}

/// Draws every figure the database holds for the selected sweeps and writes them under
/// `options.out/<sweep>/`.
pub fn write_figures(db: &Db, options: &Options) -> Result<Vec<Written>, FigureError> {
    let all = sweep_names(db)?;
    for s in &options.sweeps {
        if !all.contains(s) {
            return Err(FigureError::NoSweep(s.clone()));
        }
    }
    let selected: Vec<&String> = all
        .iter()
        .filter(|s| options.sweeps.is_empty() || options.sweeps.contains(s))
        .collect();
    let mut drawn = Vec::new();
    let mut seen_jobs = std::collections::BTreeSet::new();
    for sweep in &selected {
        let jobs = load_jobs(db, Some(sweep))?;
        let dir = file_safe(sweep);
        if options.per_job {
            for job in jobs.iter().filter(|j| seen_jobs.insert(j.id)) {
                drawn.extend(job_figures(db, job, &dir, options.theory)?);
            }
        }
        drawn.extend(sweep_figures(&jobs, sweep, &dir, options.theory)?);
    }
    if options.sweeps.is_empty() {
        drawn.extend(boundaries::boundary_figures(db, options.theory)?);
        let jobs = load_jobs(db, None)?;
        drawn.extend(reff_figure(&jobs)?);
        // Chains of one parameter planned by different sweep files (a loop's two legs run
        // as two chains in parallel) are drawn together as well.
        let mut by_parameter: BTreeMap<String, Vec<JobRow>> = BTreeMap::new();
        for j in jobs.iter().filter(|j| j.chain_id.is_some()) {
            let p = j.chain_parameter.clone().unwrap_or_default();
            by_parameter.entry(p).or_default().push(j.clone());
        }
        for (p, chain_jobs) in &by_parameter {
            let chains: std::collections::BTreeSet<i64> =
                chain_jobs.iter().filter_map(|j| j.chain_id).collect();
            if chains.len() >= 2 {
                drawn.extend(hysteresis_figure(
                    chain_jobs,
                    "all sweeps",
                    &format!("{}-{}", Kind::Hysteresis.name(), file_safe(p)),
                )?);
            }
        }
    }
    let mut written = Vec::new();
    for d in drawn {
        let base = options.out.join(&d.stem);
        if let Some(parent) = base.parent() {
            std::fs::create_dir_all(parent).map_err(|source| FigureError::Io {
                path: parent.to_path_buf(),
                source,
            })?;
        }
        let mut exts = Vec::new();
        if options.formats.svg {
            exts.push("svg");
        }
        if options.formats.png {
            exts.push("png");
        }
        for ext in exts {
            let path = base.with_extension(ext);
            d.figure.save(&path).map_err(|source| FigureError::Plot {
                name: d.stem.clone(),
                source,
            })?;
            written.push(Written {
                kind: d.kind,
                path,
                job: d.job,
            });
        }
    }
    Ok(written)
}

fn file_safe(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

fn plot_err(stem: &str) -> impl Fn(PlotError) -> FigureError + '_ {
    move |source| FigureError::Plot {
        name: stem.to_string(),
        source,
    }
}

/// A number in a title: up to 4 significant digits, no trailing zeros.
pub fn num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let digits = (4 - 1 - v.abs().log10().floor() as i32).max(0) as usize;
    let s = format!("{v:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// The convergence table of `job` as two series against the time at which each row ends: Phi
/// with its error, and the rows whose error is only a lower bound (open markers, no bar).
fn convergence_series(db: &Db, job: &JobRow, t_first: f64) -> Result<Vec<Series>, FigureError> {
    let Some(text) = rows::convergence(db, job.id)? else {
        return Ok(Vec::new());
    };
    let rows: Vec<ConvergenceRow> =
        serde_json::from_str(&text).map_err(|source| FigureError::Json {
            job: job.id,
            what: "convergence_json",
            source,
        })?;
    let (mut sure, mut bound) = (Vec::new(), Vec::new());
    for r in &rows {
        let (Some(phi), Some(err)) = (r.phi, r.phi_err) else {
            continue;
        };
        let t = t_first + r.t_avg;
        if r.phi_err_lower_bound {
            bound.push(Point::new(t, phi));
        } else {
            sure.push(Point::with_err(t, phi, err));
        }
    }
    let mut out = Vec::new();
    if !sure.is_empty() {
        out.push(Series::new("Φ so far ± error", sure).with_marker(Marker::Square));
    }
    if !bound.is_empty() {
        out.push(
            Series::new("Φ so far, error only a lower bound", bound)
                .with_marker(Marker::OpenCircle),
        );
    }
    Ok(out)
}

/// The per-job figures: maps from the fields, the snapshot from the final state, Phi(t); with
/// `theory`, the base state beside the fields of a job without rolls.
pub fn job_figures(
    db: &Db,
    job: &JobRow,
    dir: &str,
    theory: bool,
) -> Result<Vec<Drawn>, FigureError> {
    let mut out = Vec::new();
    let (fields_json, phi_series_json) = rows::measurement(db, job.id)?;
    let stem = |kind: Kind| format!("{dir}/{}-job{}", kind.name(), job.id);
    let params = job.params_line();
    let point = job.point_label();
    let result = job.result_label();
    if let Some(text) = fields_json {
        let fields: Fields = serde_json::from_str(&text).map_err(|source| FigureError::Json {
            job: job.id,
            what: "fields_json",
            source,
        })?;
        let head = format!("{point}\n{result}");
        out.extend(field_figures(&fields, job, &head, &params, &stem)?);
        if theory {
            out.extend(theory::base_state_figures(
                job, &fields, &head, &params, &stem,
            )?);
        }
    }
    if let Some(text) = phi_series_json {
        let series: Vec<SubWindow> =
            serde_json::from_str(&text).map_err(|source| FigureError::Json {
                job: job.id,
                what: "phi_series_json",
                source,
            })?;
        if series.len() >= 2 {
            let s = stem(Kind::PhiTime);
            let pts: Vec<Point> = series
                .iter()
                .map(|w| Point::new(0.5 * (w.t_start + w.t_end), w.phi))
                .collect();
            let mut lines = vec![Series::new("sub-window", pts).with_marker(Marker::Circle)];
            lines.extend(convergence_series(db, job, series[0].t_start)?);
            let fig = LinePlot::new(lines)
                .map_err(plot_err(&s))?
                .with_reference_line(0.0, "Φ = 0")
                .map_err(plot_err(&s))?
                .with_title(format!(
                    "Circulation Φ(t), {point}\n{result} (over the window);\none point per sub-window of {} time units, and Φ over the window so far\n{params}",
                    num(series[0].t_end - series[0].t_start)
                ))
                .with_x_label("t (simulation time units)")
                .with_y_label("Φ (σ²/τ, eq. 1)");
            out.push(Drawn {
                kind: Kind::PhiTime,
                stem: s,
                job: Some(job.id),
                figure: Box::new(fig),
            });
        }
    }
    if let Some(state_id) = db.final_state_id(job.id)? {
        let bytes = db.get_state(state_id)?;
        let state = State::from_bytes(&bytes).map_err(|e| FigureError::State {
            job: job.id,
            why: e.to_string(),
        })?;
        let s = stem(Kind::Snapshot);
        let sigma2 = job.sigma2.unwrap_or(job.sigma1);
        let disks: Vec<Disk> = (0..state.n())
            .map(|i| Disk {
                x: state.x[i],
                z: state.z[i],
                diameter: if state.species[i] == 1 {
                    sigma2
                } else {
                    job.sigma1
                },
                species: state.species[i] as usize,
            })
            .collect();
        let mut fig = DiskSnapshot::new(Extent::new(0.0, job.lx, 0.0, job.lz), disks)
            .map_err(plot_err(&s))?
            .with_title(format!(
                "Disk positions at t = {} (final state),\n{point}\n{result}\n{params}",
                num(state.time)
            ))
            .with_x_label("x (σ₁)")
            .with_y_label("z (σ₁)");
        if job.n2 > 0 {
            fig = fig.with_species_names(vec![
                format!("species 1 (r₁₁ = {})", num(job.r11)),
                format!("species 2 (r₂₂ = {})", num(job.r22.unwrap_or(job.r11))),
            ]);
        }
        if job.amplitude > 0.0 {
            fig = fig
                .with_base(job.amplitude * state.phase.sin())
                .map_err(plot_err(&s))?;
        }
        out.push(Drawn {
            kind: Kind::Snapshot,
            stem: s,
            job: Some(job.id),
            figure: Box::new(fig),
        });
    }
    Ok(out)
}

fn field_figures(
    fields: &Fields,
    job: &JobRow,
    point: &str,
    params: &str,
    stem: &dyn Fn(Kind) -> String,
) -> Result<Vec<Drawn>, FigureError> {
    let g = &fields.grid;
    let extent = Extent::new(0.0, g.nx as f64 * g.dx, g.z_lo, g.z_lo + g.nz as f64 * g.dz);
    let window = match job.window {
        Some((a, b)) => format!(", t ∈ [{}, {}]", num(a), num(b)),
        None => String::new(),
    };
    let mut out = Vec::new();
    let s = stem(Kind::Velocity);
    let v = VectorMap::new(g.nx, g.nz, extent, fields.velocity.clone())
        .map_err(plot_err(&s))?
        .with_velocity_unit("σ₁/τ")
        .with_title(format!("Velocity field, {point}{window}\n{params}"))
        .with_x_label("x (σ₁)")
        .with_y_label("z (σ₁)");
    out.push(Drawn {
        kind: Kind::Velocity,
        stem: s,
        job: Some(job.id),
        figure: Box::new(v),
    });
    let cells = g.nx * g.nz;
    let n_total: Vec<Option<f64>> = (0..cells)
        .map(|c| Some(fields.species.iter().map(|sp| sp.number_density[c]).sum()))
        .collect();
    let mut maps: Vec<(Kind, Vec<Option<f64>>, String, &str)> = vec![(
        Kind::Density,
        n_total,
        format!("Number density, {point}{window}"),
        "n (disks per σ₁²)",
    )];
    let mixture = fields.species.len() == 2 && job.n2 > 0;
    if let Some(sp) = fields.species.first() {
        maps.push((
            Kind::Temperature,
            sp.temperature.clone(),
            format!(
                "Granular temperature{}, {point}{window}",
                if mixture { " of species 1" } else { "" }
            ),
            if mixture {
                "T₁ (m σ₁²/τ²)"
            } else {
                "T (m σ₁²/τ²)"
            },
        ));
        if mixture {
            maps.push((
                Kind::Density1,
                sp.number_density.iter().map(|&v| Some(v)).collect(),
                format!("Number density of species 1, {point}{window}"),
                "n₁ (disks per σ₁²)",
            ));
        }
    }
    if mixture {
        if let Some(tr) = &fields.temperature_ratio {
            maps.push((
                Kind::TemperatureRatio,
                tr.clone(),
                format!("Temperature ratio, {point}{window}"),
                "T₁/T₂",
            ));
        }
        if let Some(dr) = &fields.density_ratio {
            maps.push((
                Kind::DensityRatio,
                dr.clone(),
                format!("Density ratio γ = n₂/n₁, {point}{window}"),
                "γ = n₂/n₁",
            ));
        }
    }
    for (kind, values, title, bar) in maps {
        if values.iter().all(Option::is_none) {
            continue;
        }
        let s = stem(kind);
        let m = ScalarMap::new(g.nx, g.nz, extent, values)
            .map_err(plot_err(&s))?
            .with_colorbar_label(bar)
            .with_title(format!("{title}\n{params}"))
            .with_x_label("x (σ₁)")
            .with_y_label("z (σ₁)");
        out.push(Drawn {
            kind,
            stem: s,
            job: Some(job.id),
            figure: Box::new(m),
        });
    }
    Ok(out)
}

/// A dimensionless number a sweep can vary, as a column of [`JobRow`].
#[derive(Clone, Copy)]
struct Axis {
    key: &'static str,
    label: &'static str,
    get: fn(&JobRow) -> f64,
}

const AXES: [Axis; 5] = [
    Axis {
        key: "R",
        label: "R = π (1 − r) N_layers²",
        get: |j| j.r_big,
    },
    Axis {
        key: "F_r",
        label: "F_r = 2 g L_z / (A ω)²",
        get: |j| j.f_r,
    },
    Axis {
        key: "chi",
        label: "χ = N₂ / N",
        get: |j| j.chi,
    },
    Axis {
        key: "K",
        label: "K = 2 / (√π N_layers)",
        get: |j| j.k,
    },
    Axis {
        key: "r22",
        label: "r₂₂",
        get: |j| j.r22.unwrap_or(f64::NAN),
    },
];

/// Rounded key for grouping equal parameter values.
fn key(v: f64) -> i64 {
    (v * 1e6).round() as i64
}

fn distinct(jobs: &[&JobRow], get: fn(&JobRow) -> f64) -> usize {
    let mut v: Vec<i64> = jobs
        .iter()
        .map(|j| get(j))
        .filter(|v| v.is_finite())
        .map(key)
        .collect();
    v.sort_unstable();
    v.dedup();
    v.len()
}

/// Mean Phi over seeds with the error of the mean (as the `phase_diagram` view).
fn seed_mean(group: &[&JobRow], abs: bool) -> Option<(f64, f64)> {
    let done: Vec<(f64, f64)> = group
        .iter()
        .filter_map(|j| Some((j.phi?, j.phi_err.unwrap_or(0.0))))
        .collect();
    if done.is_empty() {
        return None;
    }
    let n = done.len() as f64;
    let mean = if abs {
        done.iter().map(|p| p.0.abs()).sum::<f64>() / n
    } else {
        done.iter().map(|p| p.0).sum::<f64>() / n
    };
    let err = done.iter().map(|p| p.1 * p.1).sum::<f64>().sqrt() / n;
    Some((mean, err))
}

/// The per-sweep figures: Phi against the swept number, the phase diagram (with `theory`, the
/// threshold R_c(F_r) over it), the hysteresis loop.
pub fn sweep_figures(
    jobs: &[JobRow],
    sweep: &str,
    dir: &str,
    theory: bool,
) -> Result<Vec<Drawn>, FigureError> {
    let mut out = Vec::new();
    let free: Vec<&JobRow> = jobs
        .iter()
        .filter(|j| j.chain_id.is_none() && j.phi.is_some())
        .collect();
    let varying: Vec<Axis> = AXES
        .iter()
        .copied()
        .filter(|a| distinct(&free, a.get) > 1)
        .collect();
    let lateral_varies = {
        let mut l: Vec<&str> = free.iter().map(|j| j.lateral.as_str()).collect();
        l.sort_unstable();
        l.dedup();
        l.len() > 1
    };
    if let Some(&x_axis) = varying.first() {
        let others: Vec<Axis> = varying[1..].to_vec();
        let mut groups: BTreeMap<String, BTreeMap<i64, Vec<&JobRow>>> = BTreeMap::new();
        for j in &free {
            let mut name: Vec<String> = others
                .iter()
                .map(|a| format!("{} = {}", a.key, num((a.get)(j))))
                .collect();
            if lateral_varies {
                name.push(format!("{} walls", j.lateral));
            }
            groups
                .entry(name.join(", "))
                .or_default()
                .entry(key((x_axis.get)(j)))
                .or_default()
                .push(j);
        }
        let mut series = Vec::new();
        for (name, pts) in &groups {
            let points: Vec<Point> = pts
                .values()
                .filter_map(|g| {
                    let (m, e) = seed_mean(g, false)?;
                    Some(Point::with_err((x_axis.get)(g[0]), m, e))
                })
                .collect();
            series.push(Series::new(name.clone(), points));
        }
        let s = format!("{dir}/{}-{}", Kind::PhiParameter.name(), x_axis.key);
        let seeds = free
            .iter()
            .map(|j| j.seed)
            .collect::<std::collections::BTreeSet<_>>();
        let xs: Vec<f64> = free.iter().map(|j| (x_axis.get)(j)).collect();
        let (lo, hi) = xs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, &v| {
            (a.0.min(v), a.1.max(v))
        });
        let mut fig = LinePlot::new(series)
            .map_err(plot_err(&s))?
            .with_reference_line(0.0, "")
            .map_err(plot_err(&s))?
            .with_title(format!(
                "Φ against {}, sweep {sweep}\nmean over {} seed{}, error bars ±1 s.e.\n{}",
                x_axis.key,
                seeds.len(),
                if seeds.len() == 1 { "" } else { "s" },
                common_line(&free, x_axis.key)
            ))
            .with_x_label(x_axis.label)
            .with_y_label("Φ, window average (σ²/τ)");
        if groups.len() == 1 {
            fig = fig.with_legend(LegendPosition::Hidden);
        }
        if lo > 0.0 && hi / lo > 20.0 {
            fig = fig.with_log_x().map_err(plot_err(&s))?;
        }
        out.push(Drawn {
            kind: Kind::PhiParameter,
            stem: s,
            job: None,
            figure: Box::new(fig),
        });
    }
    if distinct(&free, AXES[0].get) > 1 && distinct(&free, AXES[1].get) > 1 {
        let mut cells: BTreeMap<(i64, i64, i64), Vec<&JobRow>> = BTreeMap::new();
        for j in &free {
            cells
                .entry((key(j.f_r), key(j.r_big), key(j.k)))
                .or_default()
                .push(j);
        }
        let points: Vec<PhasePoint> = cells
            .values()
            .filter_map(|g| {
                let rolls: Vec<i64> = g.iter().filter_map(|j| j.rolls).collect();
                if rolls.is_empty() {
                    return None;
                }
                let mean = rolls.iter().sum::<i64>() as f64 / rolls.len() as f64;
                Some(PhasePoint {
                    x: g[0].f_r,
                    y: g[0].r_big,
                    category: mean.round() as u32,
                })
            })
            .collect();
        let s = format!("{dir}/{}", Kind::PhaseDiagram.name());
        let mut fig = PhaseDiagram::new(points.clone())
            .map_err(plot_err(&s))?
            .with_legend_title("rolls")
            .with_title(format!(
                "Phase diagram in the (F_r, R) plane, sweep {sweep}\nmarker = roll count (mean over seeds, rounded)\n{}",
                common_line(&free, "R")
            ))
            .with_x_label("F_r = 2 g L_z / (A ω)²")
            .with_y_label("R = π (1 − r) N_layers²");
        let span = |get: fn(&JobRow) -> f64| {
            let v: Vec<f64> = free.iter().map(|j| get(j)).collect();
            let lo = v.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            lo > 0.0 && hi / lo > 20.0
        };
        let (log_x, log_y) = (span(|j| j.f_r), span(|j| j.r_big));
        if log_x {
            fig = fig.with_log_x().map_err(plot_err(&s))?;
        }
        if log_y {
            fig = fig.with_log_y().map_err(plot_err(&s))?;
        }
        // The legend avoids the curves' points as it does the runs'.
        let mut occupied: Vec<(f64, f64)> = points.iter().map(|p| (p.x, p.y)).collect();
        if theory {
            for series in phase_theory(&free) {
                occupied.extend(series.points.iter().map(|p| (p.x, p.y)));
                fig = fig.with_curve(series).map_err(plot_err(&s))?;
            }
        }
        fig = fig.with_legend(emptiest_corner(&occupied, log_x, log_y));
        out.push(Drawn {
            kind: Kind::PhaseDiagram,
            stem: s,
            job: None,
            figure: Box::new(fig),
        });
    }
    out.extend(hysteresis_figure(
        jobs,
        &format!("sweep {sweep}"),
        &format!("{dir}/{}", Kind::Hysteresis.name()),
    )?);
    Ok(out)
}

/// The threshold curves over a phase diagram's jobs: one per K, over their span of F_r.
fn phase_theory(free: &[&JobRow]) -> Vec<Series> {
    let mut by_k: BTreeMap<i64, Vec<&JobRow>> = BTreeMap::new();
    for j in free.iter().filter(|j| j.f_r.is_finite() && j.f_r > 0.0) {
        by_k.entry(key(j.k)).or_default().push(j);
    }
    let several = by_k.len() > 1;
    by_k.values()
        .flat_map(|group| {
            let lo = group.iter().map(|j| j.f_r).fold(f64::INFINITY, f64::min);
            let hi = group
                .iter()
                .map(|j| j.f_r)
                .fold(f64::NEG_INFINITY, f64::max);
            let label = if several {
                format!("theory R_c (K = {})", num(group[0].k))
            } else {
                "theory R_c, thermal base".to_string()
            };
            let jobs: Vec<(i64, &str)> = group
                .iter()
                .map(|j| (j.id, j.config_json.as_str()))
                .collect();
            theory::threshold_overlay(&jobs, lo, hi, &label)
        })
        .collect()
}

/// The legend corner with the fewest of the points `(x, y)` within 35 % of the axis spans of it
/// (the legend box's typical size), ties broken by the fewest points in its quadrant.
fn emptiest_corner(points: &[(f64, f64)], log_x: bool, log_y: bool) -> LegendPosition {
    let t = |v: f64, log: bool| if log { v.log10() } else { v };
    let range = |get: fn(&(f64, f64)) -> f64, log: bool| {
        let v: Vec<f64> = points.iter().map(|p| t(get(p), log)).collect();
        let lo = v.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        (lo, (hi - lo).max(1e-12))
    };
    let ((x0, wx), (y0, wy)) = (range(|p| p.0, log_x), range(|p| p.1, log_y));
    // Coordinates scaled to [0, 1], measured from the chosen corner.
    let count = |right: bool, top: bool, reach: f64| {
        points
            .iter()
            .filter(|p| {
                let u = (t(p.0, log_x) - x0) / wx;
                let v = (t(p.1, log_y) - y0) / wy;
                let du = if right { 1.0 - u } else { u };
                let dv = if top { 1.0 - v } else { v };
                du <= reach && dv <= reach
            })
            .count()
    };
    [
        (LegendPosition::TopRight, true, true),
        (LegendPosition::TopLeft, false, true),
        (LegendPosition::BottomRight, true, false),
        (LegendPosition::BottomLeft, false, false),
    ]
    .into_iter()
    .min_by_key(|&(_, right, top)| (count(right, top, 0.35), count(right, top, 0.5)))
    .map_or(LegendPosition::TopRight, |(p, _, _)| p)
}

/// The x value plotted for a job of a chain along `parameter`: the paper's numbers (R for a
/// chain in r, F_r for one in g).
fn chain_x(parameter: &str) -> (&'static str, &'static str, fn(&JobRow) -> f64) {
    match parameter {
        "r" | "R" => ("R", AXES[0].label, |j| j.r_big),
        "g" | "F_r" => ("F_r", AXES[1].label, |j| j.f_r),
        _ => ("χ", AXES[2].label, |j| j.chi),
    }
}

/// From this many chains of one parameter on, the hysteresis figure draws their ensemble.
pub const ENSEMBLE_CHAINS: usize = 3;

fn hysteresis_figure(jobs: &[JobRow], origin: &str, s: &str) -> Result<Vec<Drawn>, FigureError> {
    let mut chains: BTreeMap<i64, Vec<&JobRow>> = BTreeMap::new();
    for j in jobs.iter().filter(|j| j.chain_id.is_some()) {
        chains.entry(j.chain_id.unwrap()).or_default().push(j);
    }
    if chains.is_empty() {
        return Ok(Vec::new());
    }
    let parameter = chains
        .values()
        .next()
        .and_then(|c| c[0].chain_parameter.clone())
        .unwrap_or_default();
    let (x_key, x_label, get) = chain_x(&parameter);
    // A chain that never moves its parameter (a refinement's continuations of one probe) holds
    // no hysteresis.
    chains.retain(|_, c| c.iter().any(|j| get(j) != get(c[0])));
    let style = |increasing: bool| {
        if increasing {
            (LineStyle::Dashed, Marker::OpenCircle, "increasing")
        } else {
            (LineStyle::Solid, Marker::Circle, "decreasing")
        }
    };
    // Several chains: each leg's mean |Phi| over the chains at each value (a roll turns either
    // way, so the signed Phi of different chains would cancel), +-1 s.e. of that mean.
    let ensemble = chains.len() >= ENSEMBLE_CHAINS;
    let mut by_leg: BTreeMap<(bool, u64), (f64, Vec<f64>)> = BTreeMap::new();
    let mut series = Vec::new();
    for (id, chain) in &mut chains {
        chain.sort_by_key(|j| j.chain_pos);
        let done: Vec<&JobRow> = chain.iter().copied().filter(|j| j.phi.is_some()).collect();
        for leg in monotone_legs(&done, get) {
            let increasing = leg.len() >= 2 && get(leg[leg.len() - 1]) > get(leg[0]);
            if ensemble {
                for j in &leg {
                    let e = by_leg.entry((increasing, get(j).to_bits())).or_default();
                    e.0 = get(j);
                    e.1.push(j.phi.unwrap().abs());
                }
                continue;
            }
            let (line, marker, arrow) = style(increasing);
            let pts = leg
                .iter()
                .map(|j| Point::with_err(get(j), j.phi.unwrap(), j.phi_err.unwrap_or(0.0)))
                .collect();
            let name = format!("chain {id}: {x_key} {arrow}, from {}", num(get(leg[0])));
            series.push(Series::new(name, pts).with_line(line).with_marker(marker));
        }
    }
    for increasing in [true, false] {
        let mut pts: Vec<Point> = by_leg
            .iter()
            .filter(|((inc, _), _)| *inc == increasing)
            .map(|(_, (x, v))| {
                let n = v.len() as f64;
                let mean = v.iter().sum::<f64>() / n;
                let var = v.iter().map(|y| (y - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
                Point::with_err(*x, mean, (var / n).sqrt())
            })
            .collect();
        if pts.is_empty() {
            continue;
        }
        pts.sort_by(|a, b| a.x.total_cmp(&b.x));
        let (line, marker, arrow) = style(increasing);
        let name = format!("{x_key} {arrow}: mean |Φ| over {} chains", chains.len());
        series.push(Series::new(name, pts).with_line(line).with_marker(marker));
    }
    let (what, y_label) = if ensemble {
        ("|Φ|", "|Φ|, window average, mean over chains (σ²/τ)")
    } else {
        ("Φ", "Φ, window average (σ²/τ)")
    };
    if series.iter().all(|s| s.points.is_empty()) {
        return Ok(Vec::new());
    }
    let s = s.to_string();
    let all: Vec<&JobRow> = chains.values().flatten().copied().collect();
    let fig = LinePlot::new(series)
        .map_err(plot_err(&s))?
        .with_reference_line(0.0, "")
        .map_err(plot_err(&s))?
        .with_title(format!(
            "Hysteresis: {what} along chains in {parameter}, {origin}\neach run starts from the previous final state; ±1 s.e.\n{}",
            common_line(&all, x_key)
        ))
        .with_x_label(x_label)
        .with_y_label(y_label);
    Ok(vec![Drawn {
        kind: Kind::Hysteresis,
        stem: s,
        job: None,
        figure: Box::new(fig),
    }])
}

/// Splits a chain into maximal monotone legs; the turning point belongs to both legs.
pub fn monotone_legs<'a>(chain: &[&'a JobRow], get: fn(&JobRow) -> f64) -> Vec<Vec<&'a JobRow>> {
    let mut legs: Vec<Vec<&JobRow>> = Vec::new();
    let mut current: Vec<&JobRow> = Vec::new();
    let mut dir = 0i8;
    for &j in chain {
        if let Some(&last) = current.last() {
            let d = (get(j) - get(last)).signum() as i8;
            if dir != 0 && d != 0 && d != dir {
                legs.push(std::mem::take(&mut current));
                current.push(last);
                dir = d;
            } else if dir == 0 {
                dir = d;
            }
        }
        current.push(j);
    }
    if !current.is_empty() {
        legs.push(current);
    }
    legs
}

/// |Phi| against r_eff for the mixtures outside chains, over the pure gas's |Phi|(r) at the
/// same N, box and driving: the paper's closing hypothesis (section V).
pub fn reff_figure(jobs: &[JobRow]) -> Result<Vec<Drawn>, FigureError> {
    let mixtures: Vec<&JobRow> = jobs
        .iter()
        .filter(|j| j.chain_id.is_none() && j.n2 > 0 && j.n1 > 0 && j.phi.is_some())
        .collect();
    if distinct(&mixtures, |j| j.r_eff) < 2 {
        return Ok(Vec::new());
    }
    let same = |a: &JobRow, b: &JobRow| {
        a.n == b.n
            && key(a.lx) == key(b.lx)
            && key(a.lz) == key(b.lz)
            && key(a.gravity) == key(b.gravity)
            && key(a.amplitude) == key(b.amplitude)
            && key(a.omega) == key(b.omega)
    };
    let reference = mixtures[0];
    let mut pure: BTreeMap<i64, Vec<&JobRow>> = BTreeMap::new();
    for j in jobs
        .iter()
        .filter(|j| j.chain_id.is_none() && j.n2 == 0 && j.phi.is_some() && same(j, reference))
    {
        pure.entry(key(j.r11)).or_default().push(j);
    }
    let mut series = Vec::new();
    if !pure.is_empty() {
        let pts = pure
            .values()
            .filter_map(|g| {
                let (m, e) = seed_mean(g, true)?;
                Some(Point::with_err(g[0].r11, m, e))
            })
            .collect();
        series.push(
            Series::new("pure gas, against r", pts)
                .with_line(LineStyle::Solid)
                .with_marker(Marker::Circle),
        );
    }
    let mut by_chi: BTreeMap<i64, BTreeMap<(i64, i64), Vec<&JobRow>>> = BTreeMap::new();
    for j in mixtures.iter().filter(|j| same(j, reference)) {
        by_chi
            .entry(key(j.chi))
            .or_default()
            .entry((key(j.r11), key(j.r22.unwrap_or(j.r11))))
            .or_default()
            .push(j);
    }
    for (i, (chi, groups)) in by_chi.iter().enumerate() {
        let mut pts: Vec<Point> = groups
            .values()
            .filter_map(|g| {
                let (m, e) = seed_mean(g, true)?;
                Some(Point::with_err(g[0].r_eff, m, e))
            })
            .collect();
        pts.sort_by(|a, b| a.x.total_cmp(&b.x));
        series.push(
            Series::new(
                format!("mixtures χ = {}, against r_eff", num(*chi as f64 / 1e6)),
                pts,
            )
            .with_line(LineStyle::None)
            .with_marker(
                [
                    Marker::Square,
                    Marker::Triangle,
                    Marker::Diamond,
                    Marker::Cross,
                ][i % 4],
            ),
        );
    }
    let s = "phi-vs-reff".to_string();
    let all: Vec<&JobRow> = mixtures
        .iter()
        .copied()
        .filter(|j| same(j, reference))
        .collect();
    let fig = LinePlot::new(series)
        .map_err(plot_err(&s))?
        .with_legend(LegendPosition::TopLeft)
        .with_title(format!(
            "|Φ| of mixtures against r_eff, of the pure gas against r\nr_eff = (1−χ)² r₁₁ + 2χ(1−χ) r₁₂ + χ² r₂₂; ±1 s.e.\n{}",
            common_line(&all, "r_eff")
        ))
        .with_x_label("r (pure gas) or r_eff (mixture)")
        .with_y_label("|Φ|, window average (σ²/τ)");
    Ok(vec![Drawn {
        kind: Kind::PhiReff,
        stem: s,
        job: None,
        figure: Box::new(fig),
    }])
}

/// The parameters shared by all `jobs` (those that vary, and `except`, are left out).
fn common_line(jobs: &[&JobRow], except: &str) -> String {
    let Some(first) = jobs.first() else {
        return String::new();
    };
    let mut parts = Vec::new();
    let same = |get: &dyn Fn(&JobRow) -> f64| jobs.iter().all(|j| key(get(j)) == key(get(first)));
    let mut push = |name: &str, get: &dyn Fn(&JobRow) -> f64| {
        if name != except && same(get) {
            parts.push(format!("{name} = {}", num(get(first))));
        }
    };
    push("N", &|j| j.n as f64);
    push("L_x", &|j| j.lx);
    push("L_z", &|j| j.lz);
    push("g", &|j| j.gravity);
    push("A", &|j| j.amplitude);
    push("ω", &|j| j.omega);
    push("F_r", &|j| j.f_r);
    push("K", &|j| j.k);
    if except != "R" && except != "chi" && except != "χ" {
        push("r₁₁", &|j| j.r11);
    }
    if jobs.iter().any(|j| j.n2 > 0) {
        push("r₂₂", &|j| j.r22.unwrap_or(f64::NAN));
        push("χ", &|j| j.chi);
    }
    if let Some((a, b)) = first.window {
        if jobs.iter().all(|j| j.window == first.window) {
            parts.push(format!("Φ averaged over t ∈ [{}, {}]", num(a), num(b)));
        }
    }
    wrap(&parts, 72)
}
