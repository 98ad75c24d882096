//! `DiskSnapshot`: every disk of a configuration drawn to scale in its box, species by colour
//! and fill (filled, open ring, ...), with the vibrating base's position when given.

use super::axes::{draw_frame, equal_aspect, Labels, Layout, Range};
use super::colormap::category_color;
use super::error::{finite, PlotError};
use super::grid::Extent;
use super::heatmap::MAP_SIDE;
use super::style::{draw_legend, LegendEntry, LegendPosition, LineStyle, Marker};
use super::svg::{Num, Svg};
use super::Figure;

/// One disk: centre, diameter (same units as the box) and species index (0, 1, ...).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disk {
    pub x: f64,
    pub z: f64,
    pub diameter: f64,
    pub species: usize,
}

/// A configuration of disks in a box.
///
/// Invariant (checked by [`DiskSnapshot::new`]): at least one disk, every coordinate finite
/// and every diameter > 0. Disks may stick out of the box (the base moves); the view widens
/// to show the base but never clips a disk away silently.
#[derive(Debug, Clone, PartialEq)]
pub struct DiskSnapshot {
    bounds: Extent,
    disks: Vec<Disk>,
    base: Option<f64>,
    species_names: Vec<String>,
    labels: Labels,
}

impl DiskSnapshot {
    /// Disks in the box `bounds` ([0, Lx] × [0, Lz] for the paper's box).
    pub fn new(bounds: Extent, disks: Vec<Disk>) -> Result<Self, PlotError> {
        bounds.validate("disk snapshot box")?;
        if disks.is_empty() {
            return Err(PlotError::empty("disk snapshot disks"));
        }
        for (i, d) in disks.iter().enumerate() {
            finite(|| format!("disk {i} x"), d.x)?;
            finite(|| format!("disk {i} z"), d.z)?;
            finite(|| format!("disk {i} diameter"), d.diameter)?;
            if d.diameter <= 0.0 {
                return Err(PlotError::OutOfRange {
                    what: format!("disk {i} diameter"),
                    value: d.diameter,
                    allowed: "must be > 0",
                });
            }
        }
        Ok(DiskSnapshot {
            bounds,
            disks,
            base: None,
            species_names: Vec::new(),
            labels: Labels {
                x: "x".into(),
                y: "z".into(),
                ..Labels::default()
            },
        })
    }

    super::label_builders!();

    /// Draws the vibrating base as a thick line at height `z` across the box.
    pub fn with_base(mut self, z: f64) -> Result<Self, PlotError> {
        self.base = Some(finite(|| "base position".into(), z)?);
        Ok(self)
    }

    /// Names species 0, 1, ... in the legend (default "species 1", "species 2", ...).
    pub fn with_species_names(mut self, names: Vec<String>) -> Self {
        self.species_names = names;
        self
    }

    fn species_name(&self, s: usize) -> String {
        self.species_names
            .get(s)
            .cloned()
            .unwrap_or_else(|| format!("species {}", s + 1))
    }
}

impl Figure for DiskSnapshot {
    fn to_svg(&self) -> String {
        let b = self.bounds;
        // The view: the box, every disk's full circle and the base.
        let mut view = Extent::new(b.x0, b.x1, b.z0, b.z1);
        for d in &self.disks {
            let r = d.diameter / 2.0;
            view = Extent::new(
                view.x0.min(d.x - r),
                view.x1.max(d.x + r),
                view.z0.min(d.z - r),
                view.z1.max(d.z + r),
            );
        }
        if let Some(base) = self.base {
            view.z0 = view.z0.min(base);
            view.z1 = view.z1.max(base);
        }
        // A 2% margin keeps the box outline and the base off the axes frame.
        let pad = 0.02 * view.width().max(view.height());
        let view = Extent::new(view.x0 - pad, view.x1 + pad, view.z0 - pad, view.z1 + pad);
        let (pw, ph) = equal_aspect(view.width(), view.height(), MAP_SIDE);
        let (x_range, z_range) = (
            Range::exact(view.x0, view.x1),
            Range::exact(view.z0, view.z1),
        );
        let layout = Layout::around(&self.labels, &z_range, pw, ph, 0.0);
        let (x, z) = (layout.x_axis(x_range), layout.y_axis(z_range));
        let px_per_unit = pw / view.width();
        let mut svg = Svg::new(layout.width, layout.height);

        svg.rect(
            x.px(b.x0),
            z.px(b.z1),
            b.width() * px_per_unit,
            b.height() * px_per_unit,
            &[
                ("class", &"box"),
                ("fill", &"none"),
                ("stroke", &"#444444"),
                ("stroke-width", &1.5),
            ],
        );
        if let Some(base) = self.base {
            let y = z.px(base);
            svg.line(
                (x.px(b.x0), y),
                (x.px(b.x1), y),
                &[
                    ("class", &"base"),
                    ("stroke", &"#333333"),
                    ("stroke-width", &3),
                ],
            );
        }
        let mut species: Vec<usize> = self.disks.iter().map(|d| d.species).collect();
        species.sort_unstable();
        species.dedup();
        svg.open_group(&[("class", &"disks")]);
        for d in &self.disks {
            let colour = category_color(d.species);
            let r = d.diameter / 2.0 * px_per_unit;
            let (cx, cy, rr) = (Num(x.px(d.x)), Num(z.px(d.z)), Num(r));
            // Even species filled, odd species open rings: distinct in grey print too.
            let open = d.species % 2 == 1;
            let stroke_width = Num((0.25 * r).clamp(0.6, 1.5));
            let fill: &dyn std::fmt::Display = if open { &"none" } else { &colour };
            svg.element(
                "circle",
                &[
                    ("class", &"disk"),
                    ("data-species", &d.species),
                    ("cx", &cx),
                    ("cy", &cy),
                    ("r", &rr),
                    ("fill", fill),
                    ("stroke", &colour),
                    ("stroke-width", &stroke_width),
                ],
            );
        }
        svg.close_group();
        draw_frame(&mut svg, &layout, &x, &z, &self.labels);
        if species.len() > 1 {
            let entries: Vec<LegendEntry> = species
                .iter()
                .map(|&s| LegendEntry {
                    label: self.species_name(s),
                    color: category_color(s),
                    line: LineStyle::None,
                    marker: if s % 2 == 1 {
                        Marker::OpenCircle
                    } else {
                        Marker::Circle
                    },
                })
                .collect();
            draw_legend(&mut svg, &layout, LegendPosition::TopRight, None, &entries);
        }
        svg.finish()
    }
}
