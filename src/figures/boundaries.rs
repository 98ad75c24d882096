//! The figures of `sweep refine`, from the `boundary_intervals` view and each boundary's probes:
//! Phi against the parameter for each boundary's probes, marked by their verdicts, with its
//! bracket and the ensemble fit (the curve P(upper) scaled to the plot's height, the estimate
//! and its 95 % interval) (`bracket`),
//! and, for a refinement with `across`, every boundary at its `across` value (`boundaries`): the
//! ensemble estimate with its 95 % interval where there is one (dotted when the interval is
//! open on a side: a bound), else the one-realisation bracket [lo, hi].
//!
//! The x axis is logarithmic when the plotted values are positive and span a factor of 10 or
//! more. With `theory`, a refinement in R against F_r also shows the hydrodynamic R_c(F_r) of
//! its probes' layer (`theory.rs`).

use std::collections::BTreeMap;

use rusqlite::OptionalExtension;

use super::{emptiest_corner, file_safe, num, plot_err, theory, Drawn, FigureError, Kind};
use crate::db::Db;
use crate::observe::{Class, Transition, Verdict};
use crate::plot::colormap::category_color;
use crate::plot::{LinePlot, LineStyle, Marker, Point, Series};
use crate::refine::search::Status;
use crate::refine::store::{self, BoundaryRow as Boundary, StoredFit};
use crate::refine::{Outcome, Rule};

/// The fitted curve P(upper) over [x0, x1], drawn from `y0` (P = 0) to `y1` (P = 1): a logistic
/// through the estimate whose P = 0.9 falls at band_hi (in ln x when `log`).
fn fitted_curve(
    estimate: f64,
    band_hi: f64,
    log: bool,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> Vec<Point> {
    let u = |x: f64| if log { x.ln() } else { x };
    let s = 9f64.ln() / (u(band_hi) - u(estimate));
    (0..=80)
        .map(|i| {
            let t = u(x0) + (u(x1) - u(x0)) * i as f64 / 80.0;
            let x = if log { t.exp() } else { t };
            let p = 1.0 / (1.0 + (-s * (t - u(estimate))).exp());
            Point::new(x, y0 + p * (y1 - y0))
        })
        .collect()
}

fn wide(values: impl Iterator<Item = f64>) -> bool {
    let v: Vec<f64> = values.collect();
    let min = v.iter().copied().fold(f64::INFINITY, f64::min);
    let max = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    min > 0.0 && max >= 10.0 * min
}

/// The id and `config_json` of a job that probed boundary `boundary` (its scene stands for the
/// refinement's layer).
fn probe_config(db: &Db, boundary: i64) -> Result<Option<(i64, String)>, FigureError> {
    Ok(db
        .conn()
        .query_row(
            "SELECT j.id, j.config_json FROM boundary_probes p JOIN jobs j ON j.id = p.job_id
             WHERE p.boundary_id = ?1 ORDER BY j.id LIMIT 1",
            [boundary],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .optional()?)
}

fn fixed_label(f: &BTreeMap<String, f64>) -> String {
    f.iter()
        .map(|(k, v)| format!("{k} = {}", num(*v)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Every refinement figure the database holds, for the latest refinement of each name (an
/// edited refine file's earlier boundaries stay in the database and in `sweep export --what
/// boundaries`, but are not drawn over the current ones).
pub fn boundary_figures(db: &Db, with_theory: bool) -> Result<Vec<Drawn>, FigureError> {
    let boundaries = store::latest_boundaries(db)?;
    let mut drawn = Vec::new();
    for b in &boundaries {
        let Some(transition) = Transition::from_name(&b.transition) else {
            continue;
        };
        // Every finished probe with its verdict, by the rule the search used.
        let rule = Rule::from(transition);
        let probes: Vec<(f64, f64, f64, &'static str)> = store::probes(db, b.id)?
            .into_iter()
            .filter_map(
                |p| match (rule.probe(&p).outcome, p.evidence.phi, p.evidence.phi_err) {
                    (Outcome::Done(v), Some(phi), Some(err)) => Some((
                        p.value,
                        phi,
                        err,
                        match v {
                            Verdict::Class(c) => c.name(),
                            Verdict::Undecided(_) => "undecided",
                        },
                    )),
                    _ => None,
                },
            )
            .collect();
        if probes.is_empty() {
            continue;
        }
        let pts: Vec<(f64, f64, f64)> = probes.iter().map(|p| (p.0, p.1, p.2)).collect();
        let stem = format!(
            "refine-{}/{}-{}",
            file_safe(&b.refine),
            Kind::Bracket.name(),
            b.id
        );
        let name = stem.clone();
        let e = plot_err(&name);
        let y_lo = pts.iter().map(|p| p.1 - p.2).fold(f64::INFINITY, f64::min);
        let y_hi = pts
            .iter()
            .map(|p| p.1 + p.2)
            .fold(f64::NEG_INFINITY, f64::max);
        let (y_lo, y_hi) = if y_hi > y_lo {
            (y_lo, y_hi)
        } else {
            (y_lo - 1.0, y_hi + 1.0)
        };
        // One series per verdict, each with its marker.
        let verdicts = [
            (Class::Still.name(), Marker::OpenCircle, 0),
            (Class::Convecting.name(), Marker::Circle, 0),
            (Class::OneRoll.name(), Marker::Circle, 0),
            (Class::TwoRolls.name(), Marker::Square, 2),
            ("undecided", Marker::Cross, 3),
        ];
        let mut series: Vec<Series> = verdicts
            .iter()
            .filter_map(|&(verdict, marker, color)| {
                let points: Vec<Point> = probes
                    .iter()
                    .filter(|p| p.3 == verdict)
                    .map(|&(x, y, err, _)| Point::with_err(x, y, err))
                    .collect();
                (!points.is_empty()).then(|| {
                    Series::new(verdict, points)
                        .with_line(LineStyle::None)
                        .with_marker(marker)
                        .with_color(category_color(color))
                })
            })
            .collect();
        if let (Some(lo), Some(hi)) = (b.lo, b.hi) {
            for (i, x) in [lo, hi].into_iter().enumerate() {
                series.push(
                    Series::new(
                        if i == 0 { "bracket [lo, hi]" } else { "" },
                        vec![Point::new(x, y_lo), Point::new(x, y_hi)],
                    )
                    .with_line(LineStyle::Dashed)
                    .with_marker(Marker::None)
                    .with_color(category_color(1)),
                );
            }
        }
        if let Some(fit) = &b.fit {
            let xs = pts.iter().map(|p| p.0);
            let x_range = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |a, x| {
                (a.0.min(x), a.1.max(x))
            });
            if let Some([_, band_hi]) = fit.band {
                series.push(
                    Series::new(
                        "fit P(upper): 0 at the bottom, 1 at the top",
                        fitted_curve(fit.estimate, band_hi, b.log, x_range, (y_lo, y_hi)),
                    )
                    .with_line(LineStyle::Solid)
                    .with_marker(Marker::None)
                    .with_color(category_color(4)),
                );
            }
            series.push(
                Series::new(
                    "ensemble estimate",
                    vec![
                        Point::new(fit.estimate, y_lo),
                        Point::new(fit.estimate, y_hi),
                    ],
                )
                .with_line(LineStyle::Solid)
                .with_marker(Marker::None)
                .with_color(category_color(5)),
            );
            for (i, x) in fit.ci.into_iter().enumerate() {
                series.push(
                    Series::new(
                        if i == 0 { "its 95 % interval" } else { "" },
                        vec![Point::new(x, y_lo), Point::new(x, y_hi)],
                    )
                    .with_line(LineStyle::Dotted)
                    .with_marker(Marker::None)
                    .with_color(category_color(5)),
                );
            }
        }
        let mut title = if b.edge == b.transition {
            format!("{}: {}", b.refine, b.transition)
        } else {
            format!("{}: {} ({})", b.refine, b.transition, b.edge)
        };
        if !b.fixed.is_empty() {
            title.push_str(&format!(" at {}", fixed_label(&b.fixed)));
        }
        title.push_str(&format!(
            "\n{} in [{}, {}], {}",
            b.parameter,
            b.lo.map_or("-".into(), num),
            b.hi.map_or("-".into(), num),
            b.status.as_ref().map_or_else(String::as_str, |s| s.name())
        ));
        if let Some(f) = &b.fit {
            title.push_str(&format!(
                "; ensemble {} [{}, {}] (95 %)",
                num(f.estimate),
                num(f.ci[0]),
                num(f.ci[1])
            ));
        }
        let mut plot = LinePlot::new(series)
            .map_err(&e)?
            .with_title(title)
            .with_x_label(b.parameter.clone())
            .with_y_label("Phi (+- 1 s.e.)")
            .with_reference_line(0.0, "")
            .map_err(&e)?;
        let log_x = wide(pts.iter().map(|p| p.0));
        if log_x {
            plot = plot.with_log_x().map_err(&e)?;
        }
        // The legend where no probe or error bar is.
        let extents: Vec<(f64, f64)> = pts
            .iter()
            .flat_map(|&(x, y, err)| [(x, y - err), (x, y), (x, y + err)])
            .collect();
        plot = plot.with_legend(emptiest_corner(&extents, log_x, false));
        drawn.push(Drawn {
            kind: Kind::Bracket,
            stem,
            job: None,
            figure: Box::new(plot),
        });
    }
    // The intervals of refinements with one `across` axis.
    let mut by_refine: BTreeMap<&str, Vec<&Boundary>> = BTreeMap::new();
    for b in &boundaries {
        if b.fixed.len() == 1 && b.lo.is_some() && b.hi.is_some() {
            by_refine.entry(&b.refine).or_default().push(b);
        }
    }
    for (refine, bs) in by_refine {
        if bs.len() < 2 {
            continue;
        }
        let axis = bs[0].fixed.keys().next().cloned().unwrap_or_default();
        let stem = format!("refine-{}/{}", file_safe(refine), Kind::Boundaries.name());
        let name = stem.clone();
        let e = plot_err(&name);
        let mut edges: Vec<&str> = bs.iter().map(|b| b.edge.as_str()).collect();
        edges.dedup();
        // Each boundary's ensemble estimate and interval, or its bracket when it has no fit; a
        // legend entry per edge and kind.
        let mut named = std::collections::BTreeSet::new();
        let mut series = Vec::new();
        for b in &bs {
            let x = b.fixed.values().next().copied().unwrap_or(f64::NAN);
            let color = category_color(edges.iter().position(|e| *e == b.edge).unwrap_or(0));
            let mut label = |what: &str| {
                let name = format!("{}: {what}", b.edge);
                if named.insert(name.clone()) {
                    name
                } else {
                    String::new()
                }
            };
            match b.fit {
                Some(StoredFit {
                    estimate,
                    ci: [ci_lo, ci_hi],
                    ..
                }) => {
                    let (what, line) = if b.ci_open.is_some() {
                        ("95 % interval, open (a bound)", LineStyle::Dotted)
                    } else {
                        ("95 % interval", LineStyle::Solid)
                    };
                    series.push(
                        Series::new(
                            label(what),
                            vec![Point::new(x, ci_lo), Point::new(x, ci_hi)],
                        )
                        .with_line(line)
                        .with_marker(Marker::None)
                        .with_color(color),
                    );
                    series.push(
                        Series::new(label("estimate (P = 1/2)"), vec![Point::new(x, estimate)])
                            .with_line(LineStyle::None)
                            .with_marker(Marker::Circle)
                            .with_color(color),
                    );
                }
                None => {
                    let (Some(lo), Some(hi)) = (b.lo, b.hi) else {
                        continue;
                    };
                    // An unbracketed boundary's ends fell in one class: no threshold between.
                    let (what, line) = if b.status == Ok(Status::Unbracketed) {
                        ("unbracketed: both ends in one class", LineStyle::Dotted)
                    } else {
                        ("bracket [lo, hi], no ensemble fit", LineStyle::Dashed)
                    };
                    series.push(
                        Series::new(label(what), vec![Point::new(x, lo), Point::new(x, hi)])
                            .with_line(line)
                            .with_marker(Marker::Square)
                            .with_color(color),
                    );
                }
            }
        }
        if with_theory && bs[0].parameter == "R" && axis == "F_r" {
            let xs = bs.iter().filter_map(|b| b.fixed.values().next().copied());
            let (lo, hi) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |a, v| {
                (a.0.min(v), a.1.max(v))
            });
            if let Some((id, config)) = probe_config(db, bs[0].id)? {
                series.extend(theory::threshold_overlay(
                    &[(id, config.as_str())],
                    lo,
                    hi,
                    "theory R_c, thermal base",
                ));
            }
        }
        let mut plot = LinePlot::new(series)
            .map_err(&e)?
            .with_title(format!(
                "{refine}: {} boundary in {} against {axis}",
                bs[0].transition, bs[0].parameter
            ))
            .with_x_label(axis.clone())
            .with_y_label(bs[0].parameter.clone());
        if wide(bs.iter().filter_map(|b| b.fixed.values().next().copied())) {
            plot = plot.with_log_x().map_err(&e)?;
        }
        drawn.push(Drawn {
            kind: Kind::Boundaries,
            stem,
            job: None,
            figure: Box::new(plot),
        });
    }
    Ok(drawn)
}
