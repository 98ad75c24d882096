//! Line styles, point markers and the legend box that explains them.

use std::fmt::Display;

use super::axes::{text_width, Layout, TICK_SIZE};
use super::colormap::Rgb;
use super::svg::{points, Num, Svg};

/// How a series' points are joined.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LineStyle {
    Solid,
    Dashed,
    Dotted,
    DashDot,
    /// Points only.
    None,
}

impl LineStyle {
    /// The default style of the `i`-th series: solid, dashed, dotted, dash-dot, ...
    pub fn nth(i: usize) -> Self {
        [
            LineStyle::Solid,
            LineStyle::Dashed,
            LineStyle::Dotted,
            LineStyle::DashDot,
        ][i % 4]
    }

    /// The SVG `stroke-dasharray`, or `None` for a solid (or absent) line.
    pub fn dasharray(self) -> Option<&'static str> {
        match self {
            LineStyle::Dashed => Some("7 4"),
            LineStyle::Dotted => Some("2 3"),
            LineStyle::DashDot => Some("8 3 2 3"),
            LineStyle::Solid | LineStyle::None => None,
        }
    }
}

/// The symbol drawn at each point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Marker {
    Circle,
    /// A ring (stroked, not filled).
    OpenCircle,
    Square,
    Triangle,
    Diamond,
    Cross,
    Plus,
    /// Line only.
    None,
}

impl Marker {
    /// The default marker of the `i`-th series or category.
    pub fn nth(i: usize) -> Self {
        const CYCLE: [Marker; 7] = [
            Marker::Circle,
            Marker::Square,
            Marker::Triangle,
            Marker::Diamond,
            Marker::Cross,
            Marker::OpenCircle,
            Marker::Plus,
        ];
        CYCLE[i % CYCLE.len()]
    }
}

/// Draws a polyline through `pts` (pixels) in `line`'s dash pattern, with the given `class`.
pub fn draw_polyline(svg: &mut Svg, pts: &[(f64, f64)], line: LineStyle, color: Rgb, class: &str) {
    let pts = points(pts);
    let dash = line.dasharray().unwrap_or("none");
    svg.element(
        "polyline",
        &[
            ("class", &class),
            ("points", &pts),
            ("fill", &"none"),
            ("stroke", &color),
            ("stroke-width", &1.8),
            ("stroke-dasharray", &dash),
            ("stroke-linejoin", &"round"),
        ],
    );
}

/// Draws `marker` centred at (x, y), `size` px across, with the given `class` attribute.
/// Open shapes (ring, cross, plus) are stroked; the others are filled with a white outline.
pub fn draw_marker(
    svg: &mut Svg,
    marker: Marker,
    (x, y): (f64, f64),
    size: f64,
    color: Rgb,
    class: &str,
) {
    let r = size / 2.0;
    let fill: &[(&str, &dyn Display)] = &[
        ("class", &class),
        ("fill", &color),
        ("stroke", &"white"),
        ("stroke-width", &0.8),
    ];
    match marker {
        Marker::Circle => {
            let (cx, cy, rr) = (Num(x), Num(y), Num(r));
            let mut attrs: Vec<(&str, &dyn Display)> = vec![("cx", &cx), ("cy", &cy), ("r", &rr)];
            attrs.extend_from_slice(fill);
            svg.element("circle", &attrs);
        }
        Marker::OpenCircle => {
            let (cx, cy, rr) = (Num(x), Num(y), Num(r * 0.85));
            svg.element(
                "circle",
                &[
                    ("class", &class),
                    ("cx", &cx),
                    ("cy", &cy),
                    ("r", &rr),
                    ("fill", &"none"),
                    ("stroke", &color),
                    ("stroke-width", &1.6),
                ],
            );
        }
        Marker::Square => {
            let s = size * 0.9;
            svg.rect(x - s / 2.0, y - s / 2.0, s, s, fill);
        }
        Marker::Triangle => {
            let h = size * 1.1;
            let pts = points(&[
                (x, y - h * 0.6),
                (x + h * 0.55, y + h * 0.4),
                (x - h * 0.55, y + h * 0.4),
            ]);
            polygon(svg, &pts, fill);
        }
        Marker::Diamond => {
            let d = size * 0.65;
            let pts = points(&[(x, y - d), (x + d, y), (x, y + d), (x - d, y)]);
            polygon(svg, &pts, fill);
        }
        Marker::Cross | Marker::Plus => {
            let d = if marker == Marker::Cross { r * 0.85 } else { r };
            let path = if marker == Marker::Cross {
                format!(
                    "M{} {}L{} {}M{} {}L{} {}",
                    Num(x - d),
                    Num(y - d),
                    Num(x + d),
                    Num(y + d),
                    Num(x - d),
                    Num(y + d),
                    Num(x + d),
                    Num(y - d)
                )
            } else {
                format!(
                    "M{} {}L{} {}M{} {}L{} {}",
                    Num(x - d),
                    Num(y),
                    Num(x + d),
                    Num(y),
                    Num(x),
                    Num(y - d),
                    Num(x),
                    Num(y + d)
                )
            };
            svg.element(
                "path",
                &[
                    ("class", &class),
                    ("d", &path),
                    ("fill", &"none"),
                    ("stroke", &color),
                    ("stroke-width", &1.8),
                ],
            );
        }
        Marker::None => {}
    }
}

fn polygon(svg: &mut Svg, pts: &str, attrs: &[(&str, &dyn Display)]) {
    let mut all: Vec<(&str, &dyn Display)> = vec![("points", &pts)];
    all.extend_from_slice(attrs);
    svg.element("polygon", &all);
}

/// One row of a legend.
#[derive(Debug, Clone)]
pub struct LegendEntry {
    pub label: String,
    pub color: Rgb,
    pub line: LineStyle,
    pub marker: Marker,
}

/// Where a legend box sits inside the plot area.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LegendPosition {
    TopRight,
    TopLeft,
    BottomRight,
    BottomLeft,
    /// No legend.
    Hidden,
}

const ROW: f64 = 18.0;
const SAMPLE: f64 = 28.0;

/// Draws a legend box with an optional `heading` row in a corner of the plot area.
pub fn draw_legend(
    svg: &mut Svg,
    layout: &Layout,
    position: LegendPosition,
    heading: Option<&str>,
    entries: &[LegendEntry],
) {
    if entries.is_empty() || position == LegendPosition::Hidden {
        return;
    }
    let widest = entries
        .iter()
        .map(|e| SAMPLE + 8.0 + text_width(&e.label, TICK_SIZE))
        .chain(heading.map(|h| text_width(h, TICK_SIZE)))
        .fold(0.0, f64::max);
    let rows = entries.len() + heading.is_some() as usize;
    let (w, h) = (widest + 16.0, rows as f64 * ROW + 8.0);
    let x = match position {
        LegendPosition::TopLeft | LegendPosition::BottomLeft => layout.left + 8.0,
        _ => layout.right() - 8.0 - w,
    };
    let y = match position {
        LegendPosition::BottomLeft | LegendPosition::BottomRight => layout.bottom() - 8.0 - h,
        _ => layout.top + 8.0,
    };
    svg.open_group(&[("class", &"legend")]);
    svg.rect(
        x,
        y,
        w,
        h,
        &[
            ("fill", &"white"),
            ("fill-opacity", &0.85),
            ("stroke", &"#888888"),
            ("stroke-width", &0.8),
        ],
    );
    let mut row_y = y + 4.0 + ROW / 2.0;
    if let Some(heading) = heading {
        svg.text(
            x + 8.0,
            row_y + TICK_SIZE * 0.35,
            TICK_SIZE,
            super::svg::Anchor::Start,
            heading,
        );
        row_y += ROW;
    }
    for e in entries {
        let (x0, x1) = (x + 8.0, x + 8.0 + SAMPLE);
        if e.line != LineStyle::None {
            let dash = e.line.dasharray().unwrap_or("none");
            svg.line(
                (x0, row_y),
                (x1, row_y),
                &[
                    ("stroke", &e.color),
                    ("stroke-width", &1.8),
                    ("stroke-dasharray", &dash),
                ],
            );
        }
        draw_marker(
            svg,
            e.marker,
            ((x0 + x1) / 2.0, row_y),
            8.0,
            e.color,
            "legend-marker",
        );
        svg.text(
            x1 + 8.0,
            row_y + TICK_SIZE * 0.35,
            TICK_SIZE,
            super::svg::Anchor::Start,
            &e.label,
        );
        row_y += ROW;
    }
    svg.close_group();
}
