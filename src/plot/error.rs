//! Errors a figure reports: input that cannot be drawn, or a PNG that cannot be produced.

use std::path::PathBuf;

use thiserror::Error;

/// Why a figure could not be built, rendered or saved.
///
/// Every variant names the offending input (`what`) so that a caller mapping its own data into
/// a figure can tell which field was wrong.
#[derive(Debug, Error)]
pub enum PlotError {
    #[error("`{what}` is empty: nothing to plot")]
    Empty { what: String },
    #[error("`{what}` is {value}: every value must be finite")]
    NonFinite { what: String, value: f64 },
    #[error("`{what}` = {value} is out of range: {allowed}")]
    OutOfRange {
        what: String,
        value: f64,
        allowed: &'static str,
    },
    #[error("`{what}` has {got} entries, expected {expected}")]
    LengthMismatch {
        what: String,
        expected: usize,
        got: usize,
    },
    #[error("PNG scale {scale} is invalid: {reason}")]
    Scale { scale: f32, reason: String },
    #[error("the rasteriser rejected the generated SVG: {0}")]
    Svg(String),
    #[error("PNG encoding failed: {0}")]
    Png(String),
    #[error("cannot choose a format for `{path}`: use a `.svg` or `.png` extension")]
    Extension { path: PathBuf },
    #[error("cannot write `{path}`: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

impl PlotError {
    pub(crate) fn empty(what: impl Into<String>) -> Self {
        PlotError::Empty { what: what.into() }
    }
}

/// Checks that `value` is finite; `what` names it in the error (e.g. "series `r decreasing` y[3]").
pub(crate) fn finite(what: impl FnOnce() -> String, value: f64) -> Result<f64, PlotError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(PlotError::NonFinite {
            what: what(),
            value,
        })
    }
}
