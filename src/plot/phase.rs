//! `PhaseDiagram`: runs as points in a parameter plane such as (F_r, R), one marker and colour
//! per category (the number of convection rolls), with a legend and optional log axes.

use std::collections::BTreeMap;

use super::axes::{draw_frame, Labels, Layout, Range};
use super::colormap::category_color;
use super::error::{finite, PlotError};
use super::style::{draw_legend, draw_marker, LegendEntry, LegendPosition, LineStyle, Marker};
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
/// Invariant (checked by [`PhaseDiagram::new`] and the log builders): at least one point,
/// every coordinate finite, and > 0 on a log axis. Categories are drawn in increasing order,
/// the k-th smallest with the k-th marker and colour.
#[derive(Debug, Clone, PartialEq)]
pub struct PhaseDiagram {
    points: Vec<PhasePoint>,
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
            names: BTreeMap::new(),
            legend_title: String::new(),
            legend: LegendPosition::TopRight,
            labels: Labels::default(),
            log_x: false,
            log_y: false,
        })
    }

    super::label_builders!();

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
        self.check_positive("x", |p| p.x)?;
        self.log_x = true;
        Ok(self)
    }

    /// Draws y on a log10 scale; every y must be > 0.
    pub fn with_log_y(mut self) -> Result<Self, PlotError> {
        self.check_positive("y", |p| p.y)?;
        self.log_y = true;
        Ok(self)
    }

    fn check_positive(
        &self,
        axis: &str,
        get: impl Fn(&PhasePoint) -> f64,
    ) -> Result<(), PlotError> {
        match self.points.iter().enumerate().find(|(_, p)| get(p) <= 0.0) {
            Some((i, p)) => Err(PlotError::OutOfRange {
                what: format!("phase point {i} {axis}"),
                value: get(p),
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

impl Figure for PhaseDiagram {
    fn to_svg(&self) -> String {
        let x_range = Range::covering(self.points.iter().map(|p| p.x), self.log_x, 0.06);
        let y_range = Range::covering(self.points.iter().map(|p| p.y), self.log_y, 0.08);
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
        draw_frame(&mut svg, &layout, &x, &y, &self.labels);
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
            .collect();
        let heading = (!self.legend_title.is_empty()).then_some(self.legend_title.as_str());
        draw_legend(&mut svg, &layout, self.legend, heading, &entries);
        svg.finish()
    }
}
