//! `ScalarMap`: a field on a regular grid (density, temperature) as a viridis heat map with a
//! colour bar; masked cells are grey.

use std::fmt::Write;

use super::axes::{
    draw_frame, equal_aspect, text_width, Labels, Layout, Range, LABEL_SIZE, TICK_SIZE,
};
use super::colormap::{viridis, MASKED};
use super::error::{finite, PlotError};
use super::grid::{Extent, Grid};
use super::svg::{Anchor, Num, Svg};
use super::ticks::{format_tick, nice_ticks};
use super::Figure;

/// Longer side of a map's plot area, px.
pub(crate) const MAP_SIDE: f64 = 480.0;
const BAR_GAP: f64 = 16.0;
const BAR_WIDTH: f64 = 16.0;

/// A scalar field on `nx` × `nz` cells over an extent, e.g. a density or temperature map.
///
/// Invariant (checked by [`ScalarMap::new`]): `values.len() == nx * nz`, every present value is
/// finite and at least one cell is present. `None` marks a masked cell (no data), drawn grey.
#[derive(Debug, Clone, PartialEq)]
pub struct ScalarMap {
    grid: Grid,
    values: Vec<Option<f64>>,
    colour_range: (f64, f64),
    labels: Labels,
    colorbar_label: String,
}

impl ScalarMap {
    /// A map of `values`, row-major from the bottom row (entry `iz * nx + ix`), over `extent`.
    /// The colour range defaults to the min and max of the present values.
    pub fn new(
        nx: usize,
        nz: usize,
        extent: Extent,
        values: Vec<Option<f64>>,
    ) -> Result<Self, PlotError> {
        let grid = Grid::new(nx, nz, extent, values.len(), "scalar map")?;
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (i, v) in values.iter().enumerate() {
            if let Some(v) = *v {
                let (ix, iz) = grid.cell(i);
                finite(
                    || format!("scalar map value at cell (ix = {ix}, iz = {iz})"),
                    v,
                )?;
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
        if lo > hi {
            return Err(PlotError::empty("scalar map values (every cell is masked)"));
        }
        Ok(ScalarMap {
            grid,
            values,
            colour_range: (lo, hi),
            labels: Labels {
                x: "x".into(),
                y: "z".into(),
                ..Labels::default()
            },
            colorbar_label: String::new(),
        })
    }

    super::label_builders!();

    /// Label beside the colour bar, with units ("n (a.u.)", "T").
    pub fn with_colorbar_label(mut self, label: impl Into<String>) -> Self {
        self.colorbar_label = label.into();
        self
    }

    /// Fixes the colour range (e.g. to compare panels); values outside are clamped to the ends.
    pub fn with_colour_range(mut self, lo: f64, hi: f64) -> Result<Self, PlotError> {
        finite(|| "colour range lower end".into(), lo)?;
        finite(|| "colour range upper end".into(), hi)?;
        if hi <= lo {
            return Err(PlotError::OutOfRange {
                what: "colour range upper end".into(),
                value: hi,
                allowed: "must exceed the lower end",
            });
        }
        self.colour_range = (lo, hi);
        Ok(self)
    }

    /// The values mapped to the two ends of the colormap.
    pub fn colour_range(&self) -> (f64, f64) {
        self.colour_range
    }

    /// The colour range widened when all values are equal, so that the bar has a span.
    fn bar_range(&self) -> (f64, f64) {
        let (lo, hi) = self.colour_range;
        if lo < hi {
            (lo, hi)
        } else {
            let half = (lo.abs() * 0.1).max(0.5);
            (lo - half, hi + half)
        }
    }

    fn bar_ticks(&self) -> Vec<(f64, String)> {
        let (lo, hi) = self.bar_range();
        nice_ticks(lo, hi, 5)
            .map(|t| {
                t.values
                    .iter()
                    .map(|&v| (v, format_tick(v, t.step)))
                    .collect()
            })
            .unwrap_or_default()
    }
}

impl Figure for ScalarMap {
    fn to_svg(&self) -> String {
        let extent = self.grid.extent;
        let (pw, ph) = equal_aspect(extent.width(), extent.height(), MAP_SIDE);
        let (x_range, z_range) = (
            Range::exact(extent.x0, extent.x1),
            Range::exact(extent.z0, extent.z1),
        );
        let ticks = self.bar_ticks();
        let widest = ticks
            .iter()
            .map(|(_, l)| text_width(l, TICK_SIZE))
            .fold(0.0, f64::max);
        let bar_label_room = if self.colorbar_label.is_empty() {
            0.0
        } else {
            LABEL_SIZE + 10.0
        };
        let layout = Layout::around(
            &self.labels,
            &z_range,
            pw,
            ph,
            BAR_GAP + BAR_WIDTH + 8.0 + widest + bar_label_room,
        );
        let (x, z) = (layout.x_axis(x_range), layout.y_axis(z_range));

        let mut svg = Svg::new(layout.width, layout.height);
        let (lo, hi) = self.bar_range();
        svg.open_group(&[("class", &"cells"), ("shape-rendering", &"crispEdges")]);
        for (i, v) in self.values.iter().enumerate() {
            let (ix, iz) = self.grid.cell(i);
            let (x0, x1) = (
                x.px(extent.x0 + ix as f64 * self.grid.dx()),
                x.px(extent.x0 + (ix + 1) as f64 * self.grid.dx()),
            );
            let (z_top, z_bottom) = (
                z.px(extent.z0 + (iz + 1) as f64 * self.grid.dz()),
                z.px(extent.z0 + iz as f64 * self.grid.dz()),
            );
            let (class, fill) = match v {
                Some(v) => ("cell", viridis((v - lo) / (hi - lo))),
                None => ("masked", MASKED),
            };
            svg.rect(
                x0,
                z_top,
                x1 - x0,
                z_bottom - z_top,
                &[("class", &class), ("fill", &fill)],
            );
        }
        svg.close_group();
        draw_frame(&mut svg, &layout, &x, &z, &self.labels);
        draw_colour_bar(&mut svg, &layout, (lo, hi), &ticks, &self.colorbar_label);
        svg.finish()
    }
}

/// A vertical viridis bar right of the plot area, with ticks at `ticks` and a rotated label.
fn draw_colour_bar(
    svg: &mut Svg,
    layout: &Layout,
    (lo, hi): (f64, f64),
    ticks: &[(f64, String)],
    label: &str,
) {
    let (x0, top, h) = (layout.right() + BAR_GAP, layout.top, layout.plot_h);
    let mut gradient =
        String::from(r#"<defs><linearGradient id="viridis-bar" x1="0" y1="1" x2="0" y2="0">"#);
    for k in 0..=32 {
        let t = k as f64 / 32.0;
        let _ = write!(
            gradient,
            r#"<stop offset="{}" stop-color="{}"/>"#,
            Num(t),
            viridis(t)
        );
    }
    gradient.push_str("</linearGradient></defs>");
    svg.raw(&gradient);
    svg.open_group(&[("class", &"colour-bar")]);
    svg.rect(
        x0,
        top,
        BAR_WIDTH,
        h,
        &[
            ("fill", &"url(#viridis-bar)"),
            ("stroke", &"black"),
            ("stroke-width", &0.8),
        ],
    );
    let mut widest: f64 = 0.0;
    for (v, text) in ticks {
        let y = top + h - (v - lo) / (hi - lo) * h;
        svg.line(
            (x0 + BAR_WIDTH, y),
            (x0 + BAR_WIDTH + 4.0, y),
            &[("stroke", &"black")],
        );
        svg.text_with(
            x0 + BAR_WIDTH + 6.0,
            y + TICK_SIZE * 0.35,
            TICK_SIZE,
            Anchor::Start,
            text,
            &[("class", &"tick-label")],
        );
        widest = widest.max(text_width(text, TICK_SIZE));
    }
    if !label.is_empty() {
        let (cx, cy) = (
            x0 + BAR_WIDTH + 8.0 + widest + LABEL_SIZE * 0.9,
            top + h / 2.0,
        );
        let rotate = format!("rotate(-90 {} {})", Num(cx), Num(cy));
        svg.text_with(
            cx,
            cy,
            LABEL_SIZE,
            Anchor::Middle,
            label,
            &[("class", &"axis-label"), ("transform", &rotate)],
        );
    }
    svg.close_group();
}
