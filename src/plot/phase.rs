//! `PhaseDiagram`: runs as points in a parameter plane such as (F_r, R), one marker and colour
//! per category (the number of convection rolls), with a legend and optional log axes; curves
//! (e.g. a theory's threshold) drawn over the points.

use std::collections::BTreeMap;

use super::axes::{draw_frame, Labels, Layout, Range};
use super::colormap::{category_color, Rgb};
use super::error::{finite, PlotError};
use super::lines::Series;
use super::style::{
    draw_legend, draw_marker, draw_polyline, LegendEntry, LegendPosition, LineStyle, Marker,
};
use super::svg::Svg;
use super::Figure;

const PLOT_W: f64 = 520.0;
const PLOT_H: f64 = 400.0;
const MARKER_SIZE: f64 = 9.0;

/// One run: its position in the plane and its category (e.g. roll count 0, 1, 2, ...).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhasePoint {
    pub x: f64,
    pub y: f64,
    pub category: u32,
}

/// Points coloured and shaped by category.
///
/// Invariant (checked by [`PhaseDiagram::new`], [`PhaseDiagram::with_curve`] and the log
/// builders): at least one point, every coordinate of points and curves finite, and > 0 on a
/// log axis. Categories are drawn in increasing order,
/// the k-th smallest with the k-th marker and colour.
#[derive(Debug, Clone, PartialEq)]
pub struct PhaseDiagram {
    points: Vec<PhasePoint>,
    curves: Vec<Series>,
    names: BTreeMap<u32, String>,
    legend_title: String,
    legend: LegendPosition,
    labels: Labels,
    log_x: bool,
    log_y: bool,
}

impl PhaseDiagram {
    pub fn new(points: Vec<PhasePoint>) -> Result<Self, PlotError> {
        if points.is_empty() {
            return Err(PlotError::empty("phase diagram points"));
        }
        for (i, p) in points.iter().enumerate() {
            finite(|| format!("phase point {i} x"), p.x)?;
            finite(|| format!("phase point {i} y"), p.y)?;
        }
        Ok(PhaseDiagram {
            points,
            curves: Vec::new(),
            names: BTreeMap::new(),
            legend_title: String::new(),
            legend: LegendPosition::TopRight,
            labels: Labels::default(),
            log_x: false,
            log_y: false,
        })
    }

    super::label_builders!();

    /// A curve over the points (its line, marker and colour; default solid, no marker, black),
    /// in the legend under its name unless that is empty. Error bars are not drawn.
    pub fn with_curve(mut self, curve: Series) -> Result<Self, PlotError> {
        for (i, p) in curve.points.iter().enumerate() {
            finite(|| format!("curve \"{}\" point {i} x", curve.name), p.x)?;
            finite(|| format!("curve \"{}\" point {i} y", curve.name), p.y)?;
        }
        self.curves.push(curve);
        if self.log_x {
            self.check_positive("x")?;
        }
        if self.log_y {
            self.check_positive("y")?;
        }
        Ok(self)
    }

    /// Legend label of `category` (default: the number itself).
    pub fn with_category_name(mut self, category: u32, name: impl Into<String>) -> Self {
        self.names.insert(category, name.into());
        self
    }

    /// A heading row above the legend entries, e.g. "rolls".
    pub fn with_legend_title(mut self, title: impl Into<String>) -> Self {
        self.legend_title = title.into();
        self
    }

    pub fn with_legend(mut self, position: LegendPosition) -> Self {
        self.legend = position;
        self
    }

    /// Draws x on a log10 scale (F_r spans decades); every x must be > 0.
    pub fn with_log_x(mut self) -> Result<Self, PlotError> {
        self.check_positive("x")?;
        self.log_x = true;
        Ok(self)
    }

    /// Draws y on a log10 scale; every y must be > 0.
    pub fn with_log_y(mut self) -> Result<Self, PlotError> {
        self.check_positive("y")?;
        self.log_y = true;
        Ok(self)
    }

    /// Every point and curve point > 0 on `axis` ("x" or "y").
    fn check_positive(&self, axis: &str) -> Result<(), PlotError> {
        let get = |x: f64, y: f64| if axis == "x" { x } else { y };
        let points = self.points.iter().map(|p| get(p.x, p.y));
        let bad = points
            .enumerate()
            .map(|(i, v)| (format!("phase point {i} {axis}"), v))
            .chain(self.curves.iter().flat_map(|c| {
                c.points.iter().enumerate().map(move |(i, p)| {
                    (
                        format!("curve \"{}\" point {i} {axis}", c.name),
                        get(p.x, p.y),
                    )
                })
            }))
            .find(|(_, v)| *v <= 0.0);
        match bad {
            Some((what, value)) => Err(PlotError::OutOfRange {
                what,
                value,
                allowed: "a log axis needs values > 0",
            }),
            None => Ok(()),
        }
    }

    /// The categories present, in increasing order.
    pub fn categories(&self) -> Vec<u32> {
        let mut c: Vec<u32> = self.points.iter().map(|p| p.category).collect();
        c.sort_unstable();
        c.dedup();
        c
    }
}

/// A curve's line, marker and colour, with its defaults.
fn curve_style(c: &Series) -> (LineStyle, Marker, Rgb) {
    (
        c.line.unwrap_or(LineStyle::Solid),
        c.marker.unwrap_or(Marker::None),
        c.color.unwrap_or(Rgb(0, 0, 0)),
    )
}

impl Figure for PhaseDiagram {
    fn to_svg(&self) -> String {
        let curve_points = || self.curves.iter().flat_map(|c| c.points.iter());
        let xs = self
            .points
            .iter()
            .map(|p| p.x)
            .chain(curve_points().map(|p| p.x));
        let ys = self
            .points
            .iter()
            .map(|p| p.y)
            .chain(curve_points().map(|p| p.y));
        let x_range = Range::covering(xs, self.log_x, 0.06);
        let y_range = Range::covering(ys, self.log_y, 0.08);
        let layout = Layout::around(&self.labels, &y_range, PLOT_W, PLOT_H, 0.0);
        let (x, y) = (layout.x_axis(x_range), layout.y_axis(y_range));
        let categories = self.categories();
        let style = |c: u32| {
            let k = categories.binary_search(&c).unwrap_or(0);
            (Marker::nth(k), category_color(k))
        };
        let mut svg = Svg::new(layout.width, layout.height);
        svg.open_group(&[("class", &"points")]);
        for p in &self.points {
            let (marker, colour) = style(p.category);
            draw_marker(
                &mut svg,
                marker,
                (x.px(p.x), y.px(p.y)),
                MARKER_SIZE,
                colour,
                "marker",
            );
        }
        svg.close_group();
        for c in &self.curves {
            let (line, marker, color) = curve_style(c);
            svg.open_group(&[("class", &"curve"), ("data-name", &c.name)]);
            if line != LineStyle::None && c.points.len() > 1 {
                let pts: Vec<(f64, f64)> =
                    c.points.iter().map(|p| (x.px(p.x), y.px(p.y))).collect();
                draw_polyline(&mut svg, &pts, line, color, "curve-line");
            }
            for p in &c.points {
                let at = (x.px(p.x), y.px(p.y));
                draw_marker(&mut svg, marker, at, 7.0, color, "curve-marker");
            }
            svg.close_group();
        }
        draw_frame(&mut svg, &layout, &x, &y, &self.labels);
        let curve_entries = self.curves.iter().filter(|c| !c.name.is_empty()).map(|c| {
            let (line, marker, color) = curve_style(c);
            LegendEntry {
                label: c.name.clone(),
                color,
                line,
                marker,
            }
        });
        let entries: Vec<LegendEntry> = categories
            .iter()
            .map(|&c| {
                let (marker, color) = style(c);
                let label = self.names.get(&c).cloned().unwrap_or_else(|| c.to_string());
                LegendEntry {
                    label,
                    color,
                    line: LineStyle::None,
                    marker,
                }
            })
            .chain(curve_entries)
            .collect();
        let heading = (!self.legend_title.is_empty()).then_some(self.legend_title.as_str());
        draw_legend(&mut svg, &layout, self.legend, heading, &entries);
        svg.finish()
    }
}
