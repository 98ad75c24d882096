//! The hydrodynamic theory (`crate::theory`) beside the measured figures, for `sweep plot
//! --theory`:
//! - on the (F_r, R) phase diagram of a sweep, and on the boundaries a refinement found in R
//!   against F_r: the threshold R_c(F_r) of the jobs' layer for the first [`OVERLAID`] of the
//!   [`MODELS`] (the thermal base T_0 = m (A omega)^2 / 2 with dilute transport, so the theory's
//!   F is the job's F_r; the vibrating plate's flux base with dilute and with Enskog transport), at 4
//!   values of F_r per decade over the plotted span; points whose R_c moves by more than 0.1 % at
//!   3/2 the resolution are drawn apart, as open markers, and never joined into the curve;
//! - for a job without rolls (`rolls = 0`, one species), the base state n(z), T(z) over the
//!   window's row-averaged fields: with T_0 the MD temperature of the lowest row, with the
//!   thermal base, and with the flux base (dilute and Enskog) (`theory-density`,
//!   `theory-temperature`).
//!
//! R_c depends on the layer's F and K only, so a curve is computed once per K; its points are
//! computed in parallel (rayon), each independent of the others.

use rayon::prelude::*;

use super::{num, plot_err, Drawn, FigureError, JobRow, Kind};
use crate::config::SceneFile;
use crate::engine::Scene;
use crate::observe::{Fields, RowAverage};
use crate::plot::colormap::category_color;
use crate::plot::{LegendPosition, LinePlot, LineStyle, Marker, Point, Series};
use crate::theory::compare::floor_temperature;
use crate::theory::{
    threshold, BaseModel, Layer, Lid, Options, Resolution, Threshold, TransportModel,
};

/// Values of F_r per decade at which a threshold curve is computed.
const PER_DECADE: f64 = 4.0;

/// How many of [`MODELS`] `threshold_overlay` draws.
pub const OVERLAID: usize = 1;

/// The models a threshold curve can be drawn for: base, transport, how the label names it, line.
pub const MODELS: [(BaseModel, TransportModel, &str, LineStyle); 3] = [
    (
        BaseModel::Thermal,
        TransportModel::Dilute,
        "thermal base",
        LineStyle::Solid,
    ),
    (
        BaseModel::Flux,
        TransportModel::Dilute,
        "flux base, dilute",
        LineStyle::Dashed,
    ),
    (
        BaseModel::Flux,
        TransportModel::Enskog,
        "flux base, Enskog",
        LineStyle::Dotted,
    ),
];

/// A job's validated scene, from its `config_json`.
fn scene_of(config_json: &str) -> Result<Scene, String> {
    let file: SceneFile = serde_json::from_str(config_json).map_err(|e| e.to_string())?;
    Ok(file.into_run().map_err(|e| e.to_string())?.scene)
}

/// The layer of a scene for the given base model and transport, under the lid.
fn layer_of(scene: &Scene, base: BaseModel, transport: TransportModel) -> Result<Layer, String> {
    Layer::of(scene, base, transport, Lid::Elastic).map_err(|e| e.to_string())
}

/// Log-spaced F_r from `lo` to `hi`, both included, [`PER_DECADE`] per decade (at least two).
pub fn froude_values(lo: f64, hi: f64) -> Vec<f64> {
    let decades = (hi / lo).log10();
    let steps = ((decades * PER_DECADE).ceil() as usize).max(1);
    (0..=steps)
        .map(|i| lo * 10f64.powf(decades * i as f64 / steps as f64))
        .collect()
}

/// The threshold of `layer` at each F_r (the thermal base: F = F_r), with the resolution check.
/// A point the theory cannot compute is left out.
pub fn threshold_curve(layer: &Layer, froudes: &[f64]) -> Vec<Threshold> {
    let opts = Options {
        check: true,
        ..Options::default()
    };
    froudes
        .par_iter()
        .filter_map(|&f| {
            let at = Layer {
                froude: f,
                ..layer.clone()
            };
            match threshold::threshold(&at, opts) {
                Ok(t) => Some(t),
                Err(e) => {
                    tracing::warn!("theory: no threshold at F_r = {}: {e}", num(f));
                    None
                }
            }
        })
        .collect()
}

/// A threshold curve as plot series in `color` and `line`: the converged R_c joined by a line
/// (a break wherever a point is missing or not converged), the others as open markers.
pub fn model_series(
    curve: &[Threshold],
    label: &str,
    color: crate::plot::Rgb,
    line: LineStyle,
) -> Vec<Series> {
    let mut out = Vec::new();
    let mut run: Vec<Point> = Vec::new();
    let mut named = false;
    let mut flush = |run: &mut Vec<Point>, out: &mut Vec<Series>| {
        if !run.is_empty() {
            let name = if named {
                String::new()
            } else {
                label.to_string()
            };
            named = true;
            out.push(
                Series::new(name, std::mem::take(run))
                    .with_line(line)
                    .with_marker(Marker::Plus)
                    .with_color(color),
            );
        }
    };
    let mut unconverged = Vec::new();
    for t in curve {
        match (t.r_c, t.converged) {
            (Some(r), Some(true)) => run.push(Point::new(t.froude, r)),
            (Some(r), _) => {
                flush(&mut run, &mut out);
                unconverged.push(Point::new(t.froude, r));
            }
            (None, _) => flush(&mut run, &mut out),
        }
    }
    flush(&mut run, &mut out);
    if !unconverged.is_empty() {
        out.push(
            Series::new(
                if label.contains("flux") {
                    format!("{label}, not converged in resolution")
                } else {
                    "theory, not converged in resolution".to_string()
                },
                unconverged,
            )
            .with_line(LineStyle::None)
            .with_marker(Marker::OpenCircle)
            .with_color(color),
        );
    }
    out
}

/// The threshold series over F_r in [lo, hi] of every one of [`MODELS`] for the layer of the
/// first of `jobs` (id and `config_json`, all of one K) the theory covers; empty, with a
/// warning, when it covers none. `label` names the thermal-base curve; the flux curves are
/// named after it, their model in place of "thermal base" (or appended).
pub fn threshold_overlay(jobs: &[(i64, &str)], lo: f64, hi: f64, label: &str) -> Vec<Series> {
    if !(lo > 0.0 && hi >= lo && hi.is_finite()) {
        return Vec::new();
    }
    let mut why = String::from("no jobs");
    for &(id, config_json) in jobs {
        let scene = match scene_of(config_json) {
            Ok(s) => s,
            Err(e) => {
                why = format!("job {id}: {e}");
                continue;
            }
        };
        let mut out = Vec::new();
        // Only the first model by default: the flux curves need the floor solved at every R of
        // every neutral search (three models took 7.5 min for the suite's small sweep against
        // seconds); `sweep theory threshold --base ... --transport ...` prints them all.
        for (i, (base, transport, name, line)) in MODELS.iter().enumerate().take(OVERLAID) {
            match layer_of(&scene, *base, *transport) {
                Ok(layer) => {
                    let curve = threshold_curve(&layer, &froude_values(lo, hi));
                    let text = if i == 0 {
                        label.to_string()
                    } else if label.contains(MODELS[0].2) {
                        label.replace(MODELS[0].2, name)
                    } else {
                        format!("{label}, {name}")
                    };
                    let color = if i == 0 {
                        crate::plot::Rgb(0, 0, 0)
                    } else {
                        category_color(6 + i)
                    };
                    out.extend(model_series(&curve, &text, color, *line));
                }
                Err(e) => why = format!("job {id}: {e}"),
            }
        }
        if !out.is_empty() {
            return out;
        }
    }
    tracing::warn!("theory: no threshold curve: {why}");
    Vec::new()
}

/// The base state beside the row-averaged fields of a job without rolls: density and
/// temperature against height.
pub fn base_state_figures(
    job: &JobRow,
    fields: &Fields,
    point: &str,
    params: &str,
    stem: &dyn Fn(Kind) -> String,
) -> Result<Vec<Drawn>, FigureError> {
    if job.rolls != Some(0) || job.n2 > 0 || fields.species.is_empty() {
        return Ok(Vec::new());
    }
    let scene = match scene_of(&job.config_json) {
        Ok(s) => s,
        Err(e) => {
            tracing::warn!("theory: no base state for job {}: {e}", job.id);
            return Ok(Vec::new());
        }
    };
    let rows = fields.row_averages(0);
    let md_t = floor_temperature(&rows);
    let mut models = Vec::new();
    if let Some(t) = md_t {
        models.push((
            BaseModel::Measured(t),
            format!("theory, T₀ = {} (MD, lowest row)", num(t)),
            LineStyle::Solid,
        ));
    }
    models.push((BaseModel::Thermal, String::new(), LineStyle::Dashed));
    models.push((BaseModel::Flux, String::new(), LineStyle::Dotted));
    models.push((BaseModel::Flux, "enskog".to_string(), LineStyle::DashDot));
    let profiles: Vec<(Layer, Vec<crate::theory::ProfileRow>, String, LineStyle)> = models
        .into_iter()
        .filter_map(|(model, name, line)| {
            let transport = if name == "enskog" {
                TransportModel::Enskog
            } else {
                TransportModel::Dilute
            };
            let layer = layer_of(&scene, model, transport)
                .map_err(|e| tracing::warn!("theory: no base state for job {}: {e}", job.id))
                .ok()?;
            let (layer, base) = layer
                .resolved(Resolution::default())
                .map_err(|e| tracing::warn!("theory: no base state for job {}: {e}", job.id))
                .ok()?;
            let name = match (model, transport) {
                (BaseModel::Thermal, _) => {
                    format!("theory, thermal base T₀ = m (A ω)²/2 = {}", num(layer.t0))
                }
                (BaseModel::Flux, TransportModel::Dilute) => {
                    format!("theory, flux base, dilute (T_b = {})", num(layer.t0))
                }
                (BaseModel::Flux, TransportModel::Enskog) => {
                    format!("theory, flux base, Enskog (T_b = {})", num(layer.t0))
                }
                _ => name,
            };
            let profile = layer.profile(&base, 101);
            Some((layer, profile, name, line))
        })
        .collect();
    if profiles.is_empty() {
        return Ok(Vec::new());
    }
    let mut out = Vec::new();
    for (kind, quantity, unit) in [
        (Kind::TheoryDensity, "number density", "n (disks per σ₁²)"),
        (
            Kind::TheoryTemperature,
            "granular temperature",
            "T (m σ₁²/τ²)",
        ),
    ] {
        let density = kind == Kind::TheoryDensity;
        let md: Vec<Point> = rows
            .iter()
            .filter_map(|r: &RowAverage| {
                let (v, e) = if density {
                    (Some(r.density), r.density_err)
                } else {
                    (r.temperature, r.temperature_err)
                };
                Some(match e {
                    Some(e) => Point::with_err(r.z, v?, e),
                    None => Point::new(r.z, v?),
                })
            })
            .collect();
        if md.is_empty() {
            continue;
        }
        let mut series = vec![
            Series::new("MD, row average (±1 s.e., cells independent)", md)
                .with_line(LineStyle::None)
                .with_marker(Marker::Circle)
                .with_color(category_color(0)),
        ];
        let mut notes = Vec::new();
        for (i, (layer, profile, name, line)) in profiles.iter().enumerate() {
            // A temperature profile off by more than a factor 3 at the floor would flatten the
            // measured one to a line: named in the title instead of drawn.
            let floor_ratio = md_t.map(|t| t / layer.t0).unwrap_or(1.0);
            if !density && !(1.0 / 3.0..=3.0).contains(&floor_ratio) {
                notes.push(format!(
                    "not drawn: theory with T₀ = {} (MD floor {} times hotter)",
                    num(layer.t0),
                    num(floor_ratio)
                ));
                continue;
            }
            let pts = profile
                .iter()
                .map(|p| {
                    let v = if density { p.density } else { p.temperature };
                    Point::new(p.z, v)
                })
                .collect();
            series.push(
                Series::new(name.clone(), pts)
                    .with_line(*line)
                    .with_marker(Marker::None)
                    .with_color(category_color(i + 1)),
            );
        }
        let s = stem(kind);
        let mut title = format!(
            "Base state beside MD: {quantity}\n{point}\nMD: mean over each grid row; theory: granular hydrodynamics (docs/THEORY.md)"
        );
        for n in &notes {
            title.push('\n');
            title.push_str(n);
        }
        title.push('\n');
        title.push_str(params);
        let fig = LinePlot::new(series)
            .map_err(plot_err(&s))?
            // The corner a still layer leaves empty: n grows with height, T falls.
            .with_legend(if density {
                LegendPosition::BottomRight
            } else {
                LegendPosition::TopRight
            })
            .with_title(title)
            .with_x_label("z (σ₁)")
            .with_y_label(unit);
        out.push(Drawn {
            kind,
            stem: s,
            job: Some(job.id),
            figure: Box::new(fig),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn froude_values_span_the_range_at_four_per_decade() {
        let v = froude_values(0.1, 100.0);
        assert_eq!(v.len(), 13);
        assert!((v[0] - 0.1).abs() < 1e-15 && (v[12] - 100.0).abs() < 1e-12);
        assert!((v[4] - 1.0).abs() < 1e-12);
        assert_eq!(froude_values(2.0, 2.0).len(), 2);
    }

    fn t(froude: f64, r_c: Option<f64>, converged: Option<bool>) -> Threshold {
        Threshold {
            froude,
            knudsen: 0.07,
            base_model: "thermal",
            transport: "dilute",
            t_floor: 312.5,
            r_c,
            mode: r_c.map(|_| 1),
            rolls: r_c.map(|_| 1),
            frequency: None,
            method: "chebyshev",
            n: 40,
            r_c_check: r_c,
            n_check: Some(60),
            converged,
            modes: Vec::new(),
            r_limit: None,
        }
    }

    /// Converged points are joined, broken at a missing or unconverged one; unconverged points
    /// form one series of open markers; only the first curve piece carries the name.
    #[test]
    fn curve_series_breaks_at_unconverged_points() {
        let curve = [
            t(0.1, Some(3.0), Some(true)),
            t(0.3, Some(2.0), Some(true)),
            t(1.0, Some(5.0), Some(false)),
            t(3.0, Some(5.1), Some(true)),
            t(10.0, None, None),
            t(30.0, Some(6.0), Some(true)),
        ];
        let s = model_series(
            &curve,
            "theory R_c",
            crate::plot::Rgb(0, 0, 0),
            LineStyle::Solid,
        );
        let xs: Vec<Vec<f64>> = s
            .iter()
            .map(|s| s.points.iter().map(|p| p.x).collect())
            .collect();
        assert_eq!(xs, vec![vec![0.1, 0.3], vec![3.0], vec![30.0], vec![1.0]]);
        let names: Vec<&str> = s.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(
            names,
            ["theory R_c", "", "", "theory, not converged in resolution"]
        );
        assert_eq!(s[3].line, Some(LineStyle::None));
    }
}
