//! Figures for the paper's plots: heat maps, velocity arrows, disk snapshots, line plots and
//! phase diagrams, rendered to SVG (pure string building) and to PNG (rasterised SVG).
//!
//! # Design
//! - Inputs are plain types independent of the engine: the caller maps its fields, series and
//!   runs into [`ScalarMap`], [`VectorMap`], [`DiskSnapshot`], [`LinePlot`] or [`PhaseDiagram`].
//!   Each constructor validates its data (lengths, finiteness, emptiness) and returns a
//!   [`PlotError`] naming the offending input; once built, a figure always renders, so
//!   [`Figure::to_svg`] is infallible.
//! - Rendering is pure: `to_svg` and `to_png` build bytes in memory. [`Figure::save`] is the
//!   only I/O in this module.
//! - Every figure has a title (`\n` starts a smaller line for the run parameters), axis labels
//!   and 1-2-5 ticks ([`ticks`]); maps keep equal aspect so that the box is not distorted and
//!   arrows keep their direction.
//! - Elements carry `class` attributes (`cell`, `masked`, `arrow`, `disk`, `marker`,
//!   `errorbar`, `series-line`, `reference-line`, `legend-marker`, ...) so that tests and
//!   scripts can count and measure them in the SVG.
//!
//! # Dependencies, and why
//! - `resvg` 0.45 (with its `usvg` parser and `tiny-skia` rasteriser, pure Rust, maintained by
//!   the linebender organisation) turns the SVG into pixels, so the PNG shows exactly what the
//!   SVG says and there is one drawing path to test. Built with `default-features = false,
//!   features = ["text"]`: no system-font discovery (fontconfig), no memory-mapping and no
//!   raster-image decoders. 0.45 is the newest release whose MSRV (1.67) fits this crate's
//!   `rust-version = 1.80` (0.46+ need newer compilers).
//! - `dejavu` 2.37 (DejaVu Sans Book via `include_bytes!`, ~740 KB in the binary; the unused
//!   faces of the crate are not linked) is the only font the rasteriser sees, so a machine
//!   with no fonts renders the same text. Chosen over `ttf-noto-sans` (200 KB, but its 2017
//!   Noto Sans lacks subscript digits, ⟨ ⟩ and ∇, which labels such as r₁₁ and ⟨v⟩ need).
//!   Licence: Bitstream Vera licence with public-domain DejaVu changes (permissive, kept in
//!   the crate as `assets/dejavu-fonts-ttf-2.37/LICENSE`); the crate itself is MIT/Apache.
//!   The crate is old (2019) but is pure data, and the font is the last DejaVu release.
//! - Not chosen: `plotters` (a full charting stack: its bitmap backend finds fonts through the
//!   system unless fonts are registered by hand, and its SVG output does not carry the
//!   per-element classes that let tests count arrows and markers); hand-rolled rasterisation
//!   (text without a shaping engine is not worth it).
//!
//! Tests parse the SVG with `roxmltree` and decode the PNG with `png` (dev-dependencies, both
//! already in the tree through `usvg`/`tiny-skia`).

mod axes;
pub mod colormap;
mod disks;
mod error;
mod grid;
mod heatmap;
mod lines;
mod phase;
mod quiver;
mod raster;
mod style;
pub mod svg;
pub mod ticks;

use std::path::Path;

pub use colormap::{viridis, Rgb};
pub use disks::{Disk, DiskSnapshot};
pub use error::PlotError;
pub use grid::Extent;
pub use heatmap::ScalarMap;
pub use lines::{LinePlot, Point, ReferenceLine, Series};
pub use phase::{PhaseDiagram, PhasePoint};
pub use quiver::VectorMap;
pub use raster::MAX_SIDE;
pub use style::{LegendPosition, LineStyle, Marker};

/// Device pixels per SVG unit used by [`Figure::save`] for `.png` files.
pub const SAVE_PNG_SCALE: f32 = 2.0;

/// A validated figure that renders to SVG and PNG.
pub trait Figure {
    /// The figure as a standalone SVG document (UTF-8, user units = CSS px).
    fn to_svg(&self) -> String;

    /// The figure as PNG bytes, `scale` device pixels per SVG unit (2.0 for a sharp figure).
    /// Fails for a non-finite or non-positive `scale`, or one that makes a side exceed
    /// [`MAX_SIDE`] pixels.
    fn to_png(&self, scale: f32) -> Result<Vec<u8>, PlotError> {
        raster::svg_to_png(&self.to_svg(), scale)
    }

    /// Writes the figure to `path` as SVG or PNG (at [`SAVE_PNG_SCALE`]) by its extension.
    fn save(&self, path: &Path) -> Result<(), PlotError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        let bytes = match ext.as_deref() {
            Some("svg") => self.to_svg().into_bytes(),
            Some("png") => self.to_png(SAVE_PNG_SCALE)?,
            _ => {
                return Err(PlotError::Extension {
                    path: path.to_path_buf(),
                })
            }
        };
        std::fs::write(path, bytes).map_err(|source| PlotError::Io {
            path: path.to_path_buf(),
            source,
        })
    }
}

/// The `with_title`, `with_x_label`, `with_y_label` builders of a figure with a `labels` field.
macro_rules! label_builders {
    () => {
        /// Sets the title; `\n` starts a further, smaller line (put the run parameters there).
        pub fn with_title(mut self, title: impl Into<String>) -> Self {
            self.labels.title = title.into();
            self
        }

        /// Sets the horizontal axis label, with units.
        pub fn with_x_label(mut self, label: impl Into<String>) -> Self {
            self.labels.x = label.into();
            self
        }

        /// Sets the vertical axis label, with units.
        pub fn with_y_label(mut self, label: impl Into<String>) -> Self {
            self.labels.y = label.into();
            self
        }
    };
}
pub(crate) use label_builders;
