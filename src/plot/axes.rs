//! Axes shared by every figure: data ranges, value-to-pixel mapping (linear or log10), the page
//! layout around the plot area, and the frame with ticks, tick labels, axis labels and title.

use super::svg::{Anchor, Num, Svg};
use super::ticks::{format_log_tick, format_tick, log_ticks, nice_ticks};

pub const TITLE_SIZE: f64 = 15.0;
pub const SUBTITLE_SIZE: f64 = 13.0;
pub const LABEL_SIZE: f64 = 14.0;
pub const TICK_SIZE: f64 = 12.0;
const TICK_LENGTH: f64 = 5.0;
const TITLE_LINE: f64 = 19.0;

/// Width of `text` at `size` px, estimated at 0.6 em per character (DejaVu Sans' lower case
/// averages ~0.58 em, digits 0.64).
pub fn text_width(text: &str, size: f64) -> f64 {
    text.chars().count() as f64 * 0.6 * size
}

/// Title, axis labels (with units): the words every figure carries.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Labels {
    /// Title; `\n` starts a further (smaller) line, e.g. for the run parameters.
    pub title: String,
    pub x: String,
    pub y: String,
}

impl Labels {
    pub fn title_lines(&self) -> Vec<&str> {
        if self.title.is_empty() {
            Vec::new()
        } else {
            self.title.lines().collect()
        }
    }
}

/// The value range of one axis and whether it is drawn in log10; independent of pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    pub lo: f64,
    pub hi: f64,
    pub log: bool,
}

impl Range {
    /// The exact range [lo, hi] (a box, a grid extent), with no padding.
    pub fn exact(lo: f64, hi: f64) -> Self {
        Range { lo, hi, log: false }
    }

    /// The smallest range holding `values`, widened when all are equal and padded by `pad`
    /// (a fraction of the span, in log space for a log axis). `values` must be finite, and > 0
    /// for a log axis; an empty iterator gives [0, 1].
    pub fn covering(values: impl IntoIterator<Item = f64>, log: bool, pad: f64) -> Self {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in values {
            let v = if log { v.log10() } else { v };
            lo = lo.min(v);
            hi = hi.max(v);
        }
        if lo > hi {
            (lo, hi) = (0.0, 1.0);
        }
        if lo == hi {
            let half = if log { 0.5 } else { (lo.abs() * 0.1).max(0.5) };
            (lo, hi) = (lo - half, hi + half);
        }
        let margin = (hi - lo) * pad;
        (lo, hi) = (lo - margin, hi + margin);
        if log {
            (lo, hi) = (10f64.powf(lo), 10f64.powf(hi));
        }
        Range { lo, hi, log }
    }

    /// Tick values and labels inside the range.
    pub fn ticks(&self) -> Vec<(f64, String)> {
        if self.log {
            match log_ticks(self.lo, self.hi) {
                Ok(t) => t
                    .values
                    .into_iter()
                    .map(|v| (v, format_log_tick(v)))
                    .collect(),
                Err(_) => Vec::new(),
            }
        } else {
            match nice_ticks(self.lo, self.hi, 6) {
                Ok(t) => t
                    .values
                    .iter()
                    .map(|&v| (v, format_tick(v, t.step)))
                    .collect(),
                Err(_) => Vec::new(),
            }
        }
    }
}

/// A range mapped onto the pixel interval [px_lo, px_hi] (px_hi < px_lo for a vertical axis).
#[derive(Debug, Clone, Copy)]
pub struct Axis {
    pub range: Range,
    pub px_lo: f64,
    pub px_hi: f64,
}

impl Axis {
    /// Pixel coordinate of the data value `v`.
    pub fn px(&self, v: f64) -> f64 {
        let (a, b, v) = if self.range.log {
            (self.range.lo.log10(), self.range.hi.log10(), v.log10())
        } else {
            (self.range.lo, self.range.hi, v)
        };
        self.px_lo + (v - a) / (b - a) * (self.px_hi - self.px_lo)
    }
}

/// Where the plot area sits on the page.
#[derive(Debug, Clone, Copy)]
pub struct Layout {
    pub width: f64,
    pub height: f64,
    pub left: f64,
    pub top: f64,
    pub plot_w: f64,
    pub plot_h: f64,
}

impl Layout {
    /// A page around a `plot_w` × `plot_h` plot area, with room for the title lines, the y tick
    /// labels of `y` and `right_extra` px beside the plot (colour bar, key).
    pub fn around(labels: &Labels, y: &Range, plot_w: f64, plot_h: f64, right_extra: f64) -> Self {
        let widest_tick = y
            .ticks()
            .iter()
            .map(|(_, label)| text_width(label, TICK_SIZE))
            .fold(0.0, f64::max);
        let y_label_room = if labels.y.is_empty() {
            0.0
        } else {
            LABEL_SIZE + 10.0
        };
        let left = 12.0 + y_label_room + widest_tick + TICK_LENGTH + 6.0;
        let top = 14.0 + TITLE_LINE * labels.title_lines().len() as f64;
        let bottom = 30.0
            + if labels.x.is_empty() {
                0.0
            } else {
                LABEL_SIZE + 12.0
            };
        let right = 24.0 + right_extra;
        Layout {
            width: (left + plot_w + right).ceil(),
            height: (top + plot_h + bottom).ceil(),
            left,
            top,
            plot_w,
            plot_h,
        }
    }

    pub fn right(&self) -> f64 {
        self.left + self.plot_w
    }

    pub fn bottom(&self) -> f64 {
        self.top + self.plot_h
    }

    pub fn x_axis(&self, range: Range) -> Axis {
        Axis {
            range,
            px_lo: self.left,
            px_hi: self.right(),
        }
    }

    pub fn y_axis(&self, range: Range) -> Axis {
        Axis {
            range,
            px_lo: self.bottom(),
            px_hi: self.top,
        }
    }

    /// A `<clipPath id="plot-area">` for content that must stay inside the axes.
    pub fn clip_defs(&self) -> String {
        format!(
            r#"<defs><clipPath id="plot-area"><rect x="{}" y="{}" width="{}" height="{}"/></clipPath></defs>"#,
            Num(self.left),
            Num(self.top),
            Num(self.plot_w),
            Num(self.plot_h)
        )
    }
}

/// The plot-area size that gives a `span_x` × `span_z` box equal aspect, its longer side
/// `longest` px.
pub fn equal_aspect(span_x: f64, span_z: f64, longest: f64) -> (f64, f64) {
    let scale = longest / span_x.max(span_z);
    (span_x * scale, span_z * scale)
}

/// Draws the frame over the content: border, ticks, tick labels, axis labels and title.
pub fn draw_frame(svg: &mut Svg, layout: &Layout, x: &Axis, y: &Axis, labels: &Labels) {
    svg.open_group(&[("class", &"frame"), ("fill", &"black"), ("stroke", &"none")]);
    svg.rect(
        layout.left,
        layout.top,
        layout.plot_w,
        layout.plot_h,
        &[
            ("fill", &"none"),
            ("stroke", &"black"),
            ("stroke-width", &1),
        ],
    );
    let tick_style: &[(&str, &dyn std::fmt::Display)] =
        &[("stroke", &"black"), ("stroke-width", &1)];
    for (v, label) in x.range.ticks() {
        let px = x.px(v);
        svg.line(
            (px, layout.bottom()),
            (px, layout.bottom() + TICK_LENGTH),
            tick_style,
        );
        svg.text_with(
            px,
            layout.bottom() + TICK_LENGTH + TICK_SIZE + 2.0,
            TICK_SIZE,
            Anchor::Middle,
            &label,
            &[("class", &"tick-label")],
        );
    }
    for (v, label) in y.range.ticks() {
        let py = y.px(v);
        svg.line(
            (layout.left - TICK_LENGTH, py),
            (layout.left, py),
            tick_style,
        );
        svg.text_with(
            layout.left - TICK_LENGTH - 3.0,
            py + TICK_SIZE * 0.35,
            TICK_SIZE,
            Anchor::End,
            &label,
            &[("class", &"tick-label")],
        );
    }
    if !labels.x.is_empty() {
        let cy = layout.bottom() + TICK_LENGTH + TICK_SIZE + 8.0 + LABEL_SIZE;
        svg.text_with(
            layout.left + layout.plot_w / 2.0,
            cy,
            LABEL_SIZE,
            Anchor::Middle,
            &labels.x,
            &[("class", &"axis-label")],
        );
    }
    if !labels.y.is_empty() {
        let (cx, cy) = (12.0 + LABEL_SIZE * 0.8, layout.top + layout.plot_h / 2.0);
        let rotate = format!("rotate(-90 {} {})", Num(cx), Num(cy));
        svg.text_with(
            cx,
            cy,
            LABEL_SIZE,
            Anchor::Middle,
            &labels.y,
            &[("class", &"axis-label"), ("transform", &rotate)],
        );
    }
    for (i, line) in labels.title_lines().into_iter().enumerate() {
        let size = if i == 0 { TITLE_SIZE } else { SUBTITLE_SIZE };
        svg.text_with(
            layout.width / 2.0,
            20.0 + TITLE_LINE * i as f64,
            size,
            Anchor::Middle,
            line,
            &[("class", &"title")],
        );
    }
    svg.close_group();
}
