//! `VectorMap`: a velocity field on a regular grid drawn as arrows, the longest one grid spacing
//! long, with v_max stated in the title (as in the paper's velocity-field figures).

use super::axes::{draw_frame, equal_aspect, Labels, Layout, Range};
use super::colormap::MASKED;
use super::error::{finite, PlotError};
use super::grid::{Extent, Grid};
use super::heatmap::MAP_SIDE;
use super::svg::{points, Svg};
use super::ticks::format_significant;
use super::Figure;

/// A vector field (vx, vz) on `nx` × `nz` cells over an extent.
///
/// Invariant (checked by [`VectorMap::new`]): `values.len() == nx * nz`, every present
/// component is finite and at least one cell is present. Arrows are scaled by one factor so
/// that the fastest cell's arrow is `min(dx, dz)` long; each arrow is centred on its cell.
#[derive(Debug, Clone, PartialEq)]
pub struct VectorMap {
    grid: Grid,
    values: Vec<Option<[f64; 2]>>,
    v_max: f64,
    labels: Labels,
    unit: String,
}

impl VectorMap {
    /// A field of `values` = `[vx, vz]` per cell, row-major from the bottom row, over `extent`;
    /// `None` masks a cell (drawn grey, no arrow).
    pub fn new(
        nx: usize,
        nz: usize,
        extent: Extent,
        values: Vec<Option<[f64; 2]>>,
    ) -> Result<Self, PlotError> {
        let grid = Grid::new(nx, nz, extent, values.len(), "vector map")?;
        let mut v_max: f64 = 0.0;
        let mut present = 0;
        for (i, v) in values.iter().enumerate() {
            if let Some([vx, vz]) = *v {
                let (ix, iz) = grid.cell(i);
                finite(
                    || format!("vector map vx at cell (ix = {ix}, iz = {iz})"),
                    vx,
                )?;
                finite(
                    || format!("vector map vz at cell (ix = {ix}, iz = {iz})"),
                    vz,
                )?;
                v_max = v_max.max(vx.hypot(vz));
                present += 1;
            }
        }
        if present == 0 {
            return Err(PlotError::empty("vector map values (every cell is masked)"));
        }
        Ok(VectorMap {
            grid,
            values,
            v_max,
            labels: Labels {
                x: "x".into(),
                y: "z".into(),
                ..Labels::default()
            },
            unit: String::new(),
        })
    }

    super::label_builders!();

    /// Unit of the velocities, quoted after v_max ("cm/s", "σ√(g/σ)" ...).
    pub fn with_velocity_unit(mut self, unit: impl Into<String>) -> Self {
        self.unit = unit.into();
        self
    }

    /// The largest speed, drawn as an arrow one grid spacing long.
    pub fn v_max(&self) -> f64 {
        self.v_max
    }

    /// The caption line stating the normalisation.
    fn normalisation_note(&self) -> String {
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        format!(
            "arrows normalised: longest = one cell = v_max = {}{unit}",
            format_significant(self.v_max, 3)
        )
    }
}

impl Figure for VectorMap {
    fn to_svg(&self) -> String {
        let extent = self.grid.extent;
        let (pw, ph) = equal_aspect(extent.width(), extent.height(), MAP_SIDE);
        let (x_range, z_range) = (
            Range::exact(extent.x0, extent.x1),
            Range::exact(extent.z0, extent.z1),
        );
        let mut labels = self.labels.clone();
        labels.title = if labels.title.is_empty() {
            self.normalisation_note()
        } else {
            format!("{}\n{}", labels.title, self.normalisation_note())
        };
        let layout = Layout::around(&labels, &z_range, pw, ph, 0.0);
        let (x, z) = (layout.x_axis(x_range), layout.y_axis(z_range));
        let mut svg = Svg::new(layout.width, layout.height);

        // Equal aspect: one px-per-unit for both axes.
        let px_per_unit = pw / extent.width();
        let (dx, dz) = (self.grid.dx(), self.grid.dz());
        let spacing_px = dx.min(dz) * px_per_unit;
        let masked: Vec<usize> = (0..self.values.len())
            .filter(|&i| self.values[i].is_none())
            .collect();
        if !masked.is_empty() {
            svg.open_group(&[
                ("class", &"masked-cells"),
                ("shape-rendering", &"crispEdges"),
            ]);
            for i in masked {
                let (ix, iz) = self.grid.cell(i);
                let (x0, x1) = (
                    x.px(extent.x0 + ix as f64 * dx),
                    x.px(extent.x0 + (ix + 1) as f64 * dx),
                );
                let (zt, zb) = (
                    z.px(extent.z0 + (iz + 1) as f64 * dz),
                    z.px(extent.z0 + iz as f64 * dz),
                );
                svg.rect(
                    x0,
                    zt,
                    x1 - x0,
                    zb - zt,
                    &[("class", &"masked"), ("fill", &MASKED)],
                );
            }
            svg.close_group();
        }
        svg.open_group(&[
            ("class", &"arrows"),
            ("fill", &"black"),
            ("stroke", &"black"),
        ]);
        for (i, v) in self.values.iter().enumerate() {
            let Some([vx, vz]) = *v else { continue };
            let speed = vx.hypot(vz);
            if speed == 0.0 || self.v_max == 0.0 {
                continue; // a resting cell has no direction to draw
            }
            let (cx, cz) = self.grid.centre(i);
            let centre = (x.px(cx), z.px(cz));
            // Screen direction: z grows upwards, SVG y downwards.
            let length = spacing_px * speed / self.v_max;
            let (ux, uy) = (vx / speed, -vz / speed);
            draw_arrow(&mut svg, centre, (ux, uy), length);
        }
        svg.close_group();
        draw_frame(&mut svg, &layout, &x, &z, &labels);
        svg.finish()
    }
}

/// An arrow of `length` px along the unit vector `u`, centred on `c`: a shaft from the tail to
/// the base of the head, and a triangular head whose first point is the tip.
fn draw_arrow(svg: &mut Svg, c: (f64, f64), u: (f64, f64), length: f64) {
    let half = length / 2.0;
    let tail = (c.0 - u.0 * half, c.1 - u.1 * half);
    let tip = (c.0 + u.0 * half, c.1 + u.1 * half);
    // Head scales with the arrow (so that slow cells stay readable), capped at 7 px.
    let head = (0.35 * length).min(7.0);
    let base = (tip.0 - u.0 * head, tip.1 - u.1 * head);
    let (nx, ny) = (-u.1 * head * 0.45, u.0 * head * 0.45);
    let width = (0.06 * length).clamp(0.4, 1.4);
    svg.open_group(&[("class", &"arrow")]);
    svg.line(tail, base, &[("stroke-width", &super::svg::Num(width))]);
    let pts = points(&[tip, (base.0 + nx, base.1 + ny), (base.0 - nx, base.1 - ny)]);
    svg.element("polygon", &[("points", &pts), ("stroke", &"none")]);
    svg.close_group();
}
