//! Colours: the viridis colormap (computed from a polynomial fit), a colour-blind-safe palette for
//! categories, and CIELAB lightness to check perceptual ordering.

use std::fmt;

/// An sRGB colour with components in 0..=255.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    /// CSS hex notation, `#rrggbb`.
    pub fn hex(self) -> String {
        format!("#{:02x}{:02x}{:02x}", self.0, self.1, self.2)
    }

    /// CIELAB lightness L* (0 black ..= 100 white, D65), the quantity a perceptually uniform
    /// sequential colormap makes increase steadily.
    pub fn lightness(self) -> f64 {
        lightness([self.0, self.1, self.2].map(|c| c as f64 / 255.0))
    }
}

/// CIELAB lightness L* of an sRGB colour with components in [0, 1].
pub fn lightness(rgb: [f64; 3]) -> f64 {
    let linear = |c: f64| {
        if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }
    };
    // Relative luminance Y (Rec. 709 primaries), then L* from Y/Yn with Yn = 1.
    let y = 0.2126 * linear(rgb[0]) + 0.7152 * linear(rgb[1]) + 0.0722 * linear(rgb[2]);
    let f = if y > (6.0f64 / 29.0).powi(3) {
        y.cbrt()
    } else {
        y / (3.0 * (6.0f64 / 29.0).powi(2)) + 4.0 / 29.0
    };
    116.0 * f - 16.0
}

impl fmt::Display for Rgb {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.hex())
    }
}

/// Viridis at `t` in [0, 1] (clamped; NaN maps to 0), rounded to 8-bit sRGB.
pub fn viridis(t: f64) -> Rgb {
    let [r, g, b] = viridis_unit(t).map(|c| (c * 255.0).round() as u8);
    Rgb(r, g, b)
}

/// Viridis at `t` in [0, 1] (clamped; NaN maps to 0) as sRGB components in [0, 1], before
/// rounding to 8 bits.
///
/// NOTE: a degree-6 polynomial least-squares fit per channel (Matt Zucker's public-domain fit of
/// matplotlib's viridis) instead of the 256-entry table: seven coefficients per channel,
/// within 4/255 of the table at the ends and the middle (tests check #440154, #21918c,
/// #fde725) and with L* increasing monotonically. After 8-bit rounding, neighbouring
/// samples 1/255 apart can differ by a few hundredths of L* either way, far below a visible
/// step (~1 L*).
pub fn viridis_unit(t: f64) -> [f64; 3] {
    const C: [[f64; 3]; 7] = [
        [
            0.277_727_327_223_417_7,
            0.005_407_344_544_966_578,
            0.334_099_805_335_306_1,
        ],
        [
            0.105_093_043_108_577_4,
            1.404_613_529_898_575,
            1.384_590_162_594_685,
        ],
        [
            -0.330_861_828_725_556_3,
            0.214_847_559_468_213,
            0.095_095_163_028_236_59,
        ],
        [
            -4.634_230_498_983_486,
            -5.799_100_973_351_585,
            -19.332_440_956_279_87,
        ],
        [
            6.228_269_936_347_081,
            14.179_933_366_805_09,
            56.690_552_600_681_05,
        ],
        [
            4.776_384_997_670_288,
            -13.745_145_377_746_01,
            -65.353_032_633_372_34,
        ],
        [
            -5.435_455_855_934_631,
            4.645_852_612_178_535,
            26.312_435_249_583_2,
        ],
    ];
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    // Horner's rule from the highest coefficient down.
    [0, 1, 2].map(|i| {
        C.iter()
            .rev()
            .fold(0.0, |acc, c| acc * t + c[i])
            .clamp(0.0, 1.0)
    })
}

/// The Okabe–Ito palette (colour-blind safe), without its black, for series, species and
/// categories; index `i` wraps around.
pub fn category_color(i: usize) -> Rgb {
    const PALETTE: [Rgb; 7] = [
        Rgb(0, 114, 178),   // blue
        Rgb(213, 94, 0),    // vermillion
        Rgb(0, 158, 115),   // bluish green
        Rgb(204, 121, 167), // reddish purple
        Rgb(230, 159, 0),   // orange
        Rgb(86, 180, 233),  // sky blue
        Rgb(240, 228, 66),  // yellow
    ];
    PALETTE[i % PALETTE.len()]
}

/// Fill of masked (no data) cells: a neutral grey outside viridis' hues.
pub const MASKED: Rgb = Rgb(0xd0, 0xd0, 0xd0);
