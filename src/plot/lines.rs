//! `LinePlot`: named series of (x, y ± error) with line styles and markers, a legend and
//! horizontal reference lines (Φ versus t, Φ versus r on both branches of a hysteresis loop).

use super::axes::{draw_frame, text_width, Labels, Layout, Range, TICK_SIZE};
use super::colormap::{category_color, Rgb};
use super::error::{finite, PlotError};
use super::style::{
    draw_legend, draw_marker, draw_polyline, LegendEntry, LegendPosition, LineStyle, Marker,
};
use super::svg::{Anchor, Num, Svg};
use super::Figure;

const PLOT_W: f64 = 560.0;
const PLOT_H: f64 = 360.0;
const MARKER_SIZE: f64 = 7.0;

/// One measured point; `y_err` is the half-length of its error bar (≥ 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub y_err: Option<f64>,
}

impl Point {
    pub fn new(x: f64, y: f64) -> Self {
        Point { x, y, y_err: None }
    }

    pub fn with_err(x: f64, y: f64, y_err: f64) -> Self {
        Point {
            x,
            y,
            y_err: Some(y_err),
        }
    }
}

/// A named sequence of points, joined in the given order.
///
/// Style defaults (`None`) follow the series' index: colour from the Okabe–Ito palette, line
/// solid, dashed, dotted, ..., marker circle, square, triangle, ...
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub name: String,
    pub points: Vec<Point>,
    pub line: Option<LineStyle>,
    pub marker: Option<Marker>,
    pub color: Option<Rgb>,
}

impl Series {
    pub fn new(name: impl Into<String>, points: Vec<Point>) -> Self {
        Series {
            name: name.into(),
            points,
            line: None,
            marker: None,
            color: None,
        }
    }

    /// A series from parallel x and y slices (no error bars); lengths are checked by `LinePlot`.
    pub fn from_xy(name: impl Into<String>, x: &[f64], y: &[f64]) -> Result<Self, PlotError> {
        let name = name.into();
        if x.len() != y.len() {
            return Err(PlotError::LengthMismatch {
                what: format!("series \"{name}\" y"),
                expected: x.len(),
                got: y.len(),
            });
        }
        Ok(Series::new(
            name,
            x.iter().zip(y).map(|(&x, &y)| Point::new(x, y)).collect(),
        ))
    }

    pub fn with_line(mut self, line: LineStyle) -> Self {
        self.line = Some(line);
        self
    }

    pub fn with_marker(mut self, marker: Marker) -> Self {
        self.marker = Some(marker);
        self
    }

    pub fn with_color(mut self, color: Rgb) -> Self {
        self.color = Some(color);
        self
    }
}

/// A horizontal line across the plot at `y`, with an optional label at its right end.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceLine {
    pub y: f64,
    pub label: String,
}

/// Several series on shared axes.
///
/// Invariant (checked by [`LinePlot::new`] and the fallible builders): at least one series, at
/// least one point overall, every coordinate and error finite, every error ≥ 0, every x > 0
/// on a log x axis. A zero error draws no bar.
#[derive(Debug, Clone, PartialEq)]
pub struct LinePlot {
    series: Vec<Series>,
    references: Vec<ReferenceLine>,
    labels: Labels,
    legend: LegendPosition,
    log_x: bool,
}

impl LinePlot {
    pub fn new(series: Vec<Series>) -> Result<Self, PlotError> {
        if series.is_empty() {
            return Err(PlotError::empty("line plot series"));
        }
        if series.iter().all(|s| s.points.is_empty()) {
            return Err(PlotError::empty("line plot points (every series is empty)"));
        }
        for s in &series {
            for (i, p) in s.points.iter().enumerate() {
                finite(|| format!("series \"{}\" x[{i}]", s.name), p.x)?;
                finite(|| format!("series \"{}\" y[{i}]", s.name), p.y)?;
                if let Some(e) = p.y_err {
                    finite(|| format!("series \"{}\" y_err[{i}]", s.name), e)?;
                    if e < 0.0 {
                        return Err(PlotError::OutOfRange {
                            what: format!("series \"{}\" y_err[{i}]", s.name),
                            value: e,
                            allowed: "must be ≥ 0",
                        });
                    }
                }
            }
        }
        let legend = if series.iter().any(|s| !s.name.is_empty()) {
            LegendPosition::TopRight
        } else {
            LegendPosition::Hidden
        };
        Ok(LinePlot {
            series,
            references: Vec::new(),
            labels: Labels::default(),
            legend,
            log_x: false,
        })
    }

    super::label_builders!();

    /// Moves or hides the legend (shown top right when any series has a name).
    pub fn with_legend(mut self, position: LegendPosition) -> Self {
        self.legend = position;
        self
    }

    /// Adds a horizontal reference line at `y` (e.g. Φ = 0), labelled if `label` is non-empty.
    pub fn with_reference_line(
        mut self,
        y: f64,
        label: impl Into<String>,
    ) -> Result<Self, PlotError> {
        finite(|| format!("reference line {} y", self.references.len()), y)?;
        self.references.push(ReferenceLine {
            y,
            label: label.into(),
        });
        Ok(self)
    }

    /// Draws x on a log10 scale; every x must then be > 0.
    pub fn with_log_x(mut self) -> Result<Self, PlotError> {
        for s in &self.series {
            if let Some((i, p)) = s.points.iter().enumerate().find(|(_, p)| p.x <= 0.0) {
                return Err(PlotError::OutOfRange {
                    what: format!("series \"{}\" x[{i}]", s.name),
                    value: p.x,
                    allowed: "a log x axis needs x > 0",
                });
            }
        }
        self.log_x = true;
        Ok(self)
    }

    fn color(&self, i: usize) -> Rgb {
        self.series[i].color.unwrap_or_else(|| category_color(i))
    }

    fn line(&self, i: usize) -> LineStyle {
        self.series[i].line.unwrap_or_else(|| LineStyle::nth(i))
    }

    fn marker(&self, i: usize) -> Marker {
        self.series[i].marker.unwrap_or_else(|| Marker::nth(i))
    }
}

impl Figure for LinePlot {
    fn to_svg(&self) -> String {
        let all = || self.series.iter().flat_map(|s| s.points.iter());
        let x_range = Range::covering(all().map(|p| p.x), self.log_x, 0.04);
        let ys = all()
            .flat_map(|p| {
                let e = p.y_err.unwrap_or(0.0);
                [p.y - e, p.y + e]
            })
            .chain(self.references.iter().map(|r| r.y));
        let y_range = Range::covering(ys, false, 0.06);
        // Reference-line labels sit in the right margin, where they cannot cover data.
        let label_room = self
            .references
            .iter()
            .filter(|r| !r.label.is_empty())
            .map(|r| text_width(&r.label, TICK_SIZE) + 6.0)
            .fold(0.0, f64::max);
        let layout = Layout::around(&self.labels, &y_range, PLOT_W, PLOT_H, label_room);
        let (x, y) = (layout.x_axis(x_range), layout.y_axis(y_range));
        let mut svg = Svg::new(layout.width, layout.height);
        svg.raw(&layout.clip_defs());

        svg.open_group(&[("clip-path", &"url(#plot-area)")]);
        for r in &self.references {
            let py = y.px(r.y);
            svg.line(
                (layout.left, py),
                (layout.right(), py),
                &[
                    ("class", &"reference-line"),
                    ("stroke", &"#777777"),
                    ("stroke-width", &1),
                    ("stroke-dasharray", &"4 3"),
                ],
            );
        }
        for (i, s) in self.series.iter().enumerate() {
            let (color, line, marker) = (self.color(i), self.line(i), self.marker(i));
            svg.open_group(&[("class", &"series"), ("data-name", &s.name)]);
            for p in &s.points {
                let Some(e) = p.y_err.filter(|&e| e > 0.0) else {
                    continue;
                };
                let (px, lo, hi) = (x.px(p.x), y.px(p.y - e), y.px(p.y + e));
                let cap = 3.0;
                let d = format!(
                    "M{} {}L{} {}M{} {}L{} {}M{} {}L{} {}",
                    Num(px),
                    Num(lo),
                    Num(px),
                    Num(hi),
                    Num(px - cap),
                    Num(lo),
                    Num(px + cap),
                    Num(lo),
                    Num(px - cap),
                    Num(hi),
                    Num(px + cap),
                    Num(hi)
                );
                svg.element(
                    "path",
                    &[
                        ("class", &"errorbar"),
                        ("d", &d),
                        ("fill", &"none"),
                        ("stroke", &color),
                        ("stroke-width", &1),
                    ],
                );
            }
            if line != LineStyle::None && s.points.len() > 1 {
                let pts: Vec<(f64, f64)> =
                    s.points.iter().map(|p| (x.px(p.x), y.px(p.y))).collect();
                draw_polyline(&mut svg, &pts, line, color, "series-line");
            }
            for p in &s.points {
                draw_marker(
                    &mut svg,
                    marker,
                    (x.px(p.x), y.px(p.y)),
                    MARKER_SIZE,
                    color,
                    "marker",
                );
            }
            svg.close_group();
        }
        svg.close_group();
        draw_frame(&mut svg, &layout, &x, &y, &self.labels);
        for r in self.references.iter().filter(|r| !r.label.is_empty()) {
            let py = y.px(r.y) + TICK_SIZE * 0.35;
            let attrs: &[(&str, &dyn std::fmt::Display)] =
                &[("class", &"reference-label"), ("fill", &"#555555")];
            svg.text_with(
                layout.right() + 6.0,
                py,
                TICK_SIZE,
                Anchor::Start,
                &r.label,
                attrs,
            );
        }
        let entries: Vec<LegendEntry> = (0..self.series.len())
            .filter(|&i| !self.series[i].name.is_empty())
            .map(|i| LegendEntry {
                label: self.series[i].name.clone(),
                color: self.color(i),
                line: self.line(i),
                marker: self.marker(i),
            })
            .collect();
        draw_legend(&mut svg, &layout, self.legend, None, &entries);
        svg.finish()
    }
}
