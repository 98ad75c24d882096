//! A minimal SVG writer: elements with escaped attributes and text, compact number formatting.

use std::fmt::{self, Display, Write};

/// The font stack every figure's text uses; the PNG rasteriser registers the embedded DejaVu
/// Sans, and a browser viewing the SVG falls back to its own sans-serif.
pub const FONT_FAMILY: &str = "DejaVu Sans, Verdana, sans-serif";

/// Escapes `text` for use in XML character data and attribute values.
///
/// Characters that XML 1.0 forbids (C0 controls other than tab, newline and carriage return)
/// become U+FFFD, so that any caller-supplied label still yields a well-formed document.
pub fn escape_xml(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\t' | '\n' | '\r' => out.push(c),
            c if (c as u32) < 0x20 || c == '\u{FFFE}' || c == '\u{FFFF}' => out.push('\u{FFFD}'),
            c => out.push(c),
        }
    }
    out
}

/// A coordinate or length in SVG user units, printed with at most 2 decimals ("12.5", "3").
#[derive(Debug, Clone, Copy)]
pub struct Num(pub f64);

impl Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = (self.0 * 100.0).round() / 100.0;
        let v = if v == 0.0 { 0.0 } else { v }; // no "-0"
        if v.fract() == 0.0 {
            write!(f, "{}", v as i64)
        } else {
            let s = format!("{v:.2}");
            f.write_str(s.trim_end_matches('0'))
        }
    }
}

/// Builds an SVG document as a string; every attribute value and text node is escaped.
pub struct Svg {
    out: String,
    depth: usize,
}

/// Horizontal anchoring of a text element.
#[derive(Debug, Clone, Copy)]
pub enum Anchor {
    Start,
    Middle,
    End,
}

impl Anchor {
    fn as_str(self) -> &'static str {
        match self {
            Anchor::Start => "start",
            Anchor::Middle => "middle",
            Anchor::End => "end",
        }
    }
}

impl Svg {
    /// Starts a `width` × `height` document (user units = CSS px) with a white background.
    pub fn new(width: f64, height: f64) -> Self {
        let mut svg = Svg {
            out: String::new(),
            depth: 0,
        };
        let (w, h) = (Num(width), Num(height));
        let _ = writeln!(
            svg.out,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="{}">"#,
            escape_xml(FONT_FAMILY)
        );
        svg.depth = 1;
        svg.element(
            "rect",
            &[
                ("class", &"background"),
                ("x", &0),
                ("y", &0),
                ("width", &w),
                ("height", &h),
                ("fill", &"white"),
            ],
        );
        svg
    }

    fn indent(&mut self) {
        for _ in 0..self.depth {
            self.out.push_str("  ");
        }
    }

    fn attributes(&mut self, attrs: &[(&str, &dyn Display)]) {
        for (name, value) in attrs {
            let _ = write!(self.out, r#" {name}="{}""#, escape_xml(&value.to_string()));
        }
    }

    /// A self-closing element `<name a="v" .../>`.
    pub fn element(&mut self, name: &str, attrs: &[(&str, &dyn Display)]) {
        self.indent();
        let _ = write!(self.out, "<{name}");
        self.attributes(attrs);
        self.out.push_str("/>\n");
    }

    /// Opens `<g ...>`; close it with [`Svg::close_group`].
    pub fn open_group(&mut self, attrs: &[(&str, &dyn Display)]) {
        self.indent();
        self.out.push_str("<g");
        self.attributes(attrs);
        self.out.push_str(">\n");
        self.depth += 1;
    }

    pub fn close_group(&mut self) {
        self.depth = self.depth.saturating_sub(1);
        self.indent();
        self.out.push_str("</g>\n");
    }

    /// Text at (x, y) (y is the baseline), `size` px, anchored horizontally by `anchor`.
    pub fn text(&mut self, x: f64, y: f64, size: f64, anchor: Anchor, content: &str) {
        self.text_with(x, y, size, anchor, content, &[]);
    }

    /// Like [`Svg::text`] with extra attributes (class, transform, fill, ...).
    pub fn text_with(
        &mut self,
        x: f64,
        y: f64,
        size: f64,
        anchor: Anchor,
        content: &str,
        extra: &[(&str, &dyn Display)],
    ) {
        self.indent();
        self.out.push_str("<text");
        self.attributes(&[
            ("x", &Num(x)),
            ("y", &Num(y)),
            ("font-size", &Num(size)),
            ("text-anchor", &anchor.as_str()),
        ]);
        self.attributes(extra);
        let _ = writeln!(self.out, ">{}</text>", escape_xml(content));
    }

    /// A straight segment.
    pub fn line(
        &mut self,
        (x1, y1): (f64, f64),
        (x2, y2): (f64, f64),
        extra: &[(&str, &dyn Display)],
    ) {
        self.indent();
        self.out.push_str("<line");
        self.attributes(&[
            ("x1", &Num(x1)),
            ("y1", &Num(y1)),
            ("x2", &Num(x2)),
            ("y2", &Num(y2)),
        ]);
        self.attributes(extra);
        self.out.push_str("/>\n");
    }

    /// An axis-aligned rectangle.
    pub fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, extra: &[(&str, &dyn Display)]) {
        self.indent();
        self.out.push_str("<rect");
        self.attributes(&[
            ("x", &Num(x)),
            ("y", &Num(y)),
            ("width", &Num(w)),
            ("height", &Num(h)),
        ]);
        self.attributes(extra);
        self.out.push_str("/>\n");
    }

    /// Inserts pre-built markup (already escaped), e.g. `<defs>`.
    pub fn raw(&mut self, markup: &str) {
        self.indent();
        self.out.push_str(markup);
        self.out.push('\n');
    }

    /// Closes the document.
    pub fn finish(mut self) -> String {
        while self.depth > 1 {
            self.close_group();
        }
        self.out.push_str("</svg>\n");
        self.out
    }
}

/// Points "x1,y1 x2,y2 ..." for `<polygon>`/`<polyline>`.
pub fn points(pts: &[(f64, f64)]) -> String {
    let mut s = String::new();
    for (i, (x, y)) in pts.iter().enumerate() {
        if i > 0 {
            s.push(' ');
        }
        let _ = write!(s, "{},{}", Num(*x), Num(*y));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_markup_and_control_characters() {
        assert_eq!(
            escape_xml(r#"a<b & "c" 'd'>"#),
            "a&lt;b &amp; &quot;c&quot; &apos;d&apos;&gt;"
        );
        assert_eq!(escape_xml("bell\u{7}"), "bell\u{FFFD}");
        assert_eq!(escape_xml("Φ, σ₁"), "Φ, σ₁");
    }

    #[test]
    fn numbers_are_compact() {
        assert_eq!(Num(3.0).to_string(), "3");
        assert_eq!(Num(12.5).to_string(), "12.5");
        assert_eq!(Num(-0.001).to_string(), "0");
        assert_eq!(Num(1.234567).to_string(), "1.23");
    }
}
