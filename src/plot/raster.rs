//! SVG to PNG with resvg, using only the DejaVu Sans face compiled into the binary (no system fonts).

use std::sync::Arc;

use resvg::tiny_skia::{Pixmap, Transform};
use resvg::usvg::{self, fontdb};

use super::error::PlotError;

/// Family name of the embedded face (the `dejavu` crate's DejaVu Sans Book).
pub const EMBEDDED_FAMILY: &str = "DejaVu Sans";

/// Largest PNG side accepted, in pixels: a guard against `scale` typos allocating gigabytes.
pub const MAX_SIDE: u32 = 16_384;

/// A font database holding only the embedded face, which also answers the generic families.
fn embedded_fonts() -> fontdb::Database {
    let mut db = fontdb::Database::new();
    db.load_font_data(dejavu::sans::regular().to_vec());
    db.set_sans_serif_family(EMBEDDED_FAMILY);
    db.set_serif_family(EMBEDDED_FAMILY);
    db.set_monospace_family(EMBEDDED_FAMILY);
    db
}

/// Rasterises `svg` at `scale` device pixels per SVG unit and encodes it as PNG.
pub fn svg_to_png(svg: &str, scale: f32) -> Result<Vec<u8>, PlotError> {
    if !scale.is_finite() || scale <= 0.0 {
        return Err(PlotError::Scale {
            scale,
            reason: "must be finite and > 0".into(),
        });
    }
    let options = usvg::Options {
        font_family: EMBEDDED_FAMILY.to_owned(),
        fontdb: Arc::new(embedded_fonts()),
        ..usvg::Options::default()
    };
    let tree = usvg::Tree::from_str(svg, &options).map_err(|e| PlotError::Svg(e.to_string()))?;
    let size = tree.size();
    let (w, h) = (
        (size.width() * scale).ceil(),
        (size.height() * scale).ceil(),
    );
    if w < 1.0 || h < 1.0 || w > MAX_SIDE as f32 || h > MAX_SIDE as f32 {
        return Err(PlotError::Scale {
            scale,
            reason: format!("gives a {w} × {h} px image; each side must be 1..={MAX_SIDE}"),
        });
    }
    let mut pixmap = Pixmap::new(w as u32, h as u32)
        .ok_or_else(|| PlotError::Png(format!("cannot allocate a {w} × {h} pixmap")))?;
    resvg::render(
        &tree,
        Transform::from_scale(scale, scale),
        &mut pixmap.as_mut(),
    );
    pixmap
        .encode_png()
        .map_err(|e| PlotError::Png(e.to_string()))
}
