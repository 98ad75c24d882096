//! Tick placement: the 1-2-5 "nice numbers" rule for linear axes, decades for log axes, labels.

use super::error::PlotError;

/// Tick positions chosen for an axis range, with the step that produced them.
#[derive(Debug, Clone, PartialEq)]
pub struct Ticks {
    /// Tick values in increasing order, all inside the requested range.
    pub values: Vec<f64>,
    /// Spacing between consecutive ticks (linear), or the smallest spacing used (log fall-back).
    pub step: f64,
}

/// The step of the form {1, 2, 5} × 10^k that splits `span` into the number of intervals
/// nearest to `target` (ties go to the larger step, i.e. fewer labels).
///
/// With this rule the interval count stays within 4/7 × and 10/7 × `target` (0.57 to 1.43; the
/// worst cases sit where two candidates miss equally, e.g. 2 and 5 at span = 20/7 × target).
fn nice_step(span: f64, target: usize) -> f64 {
    let raw = span / target.max(1) as f64;
    let magnitude = 10f64.powf(raw.log10().floor());
    let target = target.max(1) as f64;
    let mut best = magnitude;
    // Candidates bracketing `raw`: 1, 2, 5 × 10^k and 1 × 10^(k+1).
    for m in [1.0, 2.0, 5.0, 10.0] {
        let step = m * magnitude;
        let miss = (span / step - target).abs();
        // NOTE: the 1e-9 slack makes exact ties (span 3 → 2 or 5 intervals) pick the larger
        // step reproducibly despite rounding in span / step.
        if miss <= (span / best - target).abs() + 1e-9 {
            best = step;
        }
    }
    best
}

/// Ticks at multiples of a 1-2-5 step inside `[lo, hi]`, the step chosen so that the range
/// holds about `target` intervals (see [`nice_step`] for the bounds).
///
/// Values are computed as integer multiples of the step and rounded to the step's decimals, so
/// `0.1 + 0.2` artefacts never reach a label. A degenerate range (`lo == hi`) gives one tick.
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> Result<Ticks, PlotError> {
    if !lo.is_finite() || !hi.is_finite() {
        let value = if lo.is_finite() { hi } else { lo };
        return Err(PlotError::NonFinite {
            what: "tick range".into(),
            value,
        });
    }
    if lo > hi {
        return Err(PlotError::OutOfRange {
            what: "tick range lower end".into(),
            value: lo,
            allowed: "must not exceed the upper end",
        });
    }
    if lo == hi {
        return Ok(Ticks {
            values: vec![lo],
            step: 0.0,
        });
    }
    let step = nice_step(hi - lo, target);
    let tolerance = step * 1e-9;
    let first = ((lo - tolerance) / step).ceil() as i64;
    let last = ((hi + tolerance) / step).floor() as i64;
    let decimals = decimals_for(step);
    let values = (first..=last)
        .map(|k| round_to(k as f64 * step, decimals))
        .collect();
    Ok(Ticks { values, step })
}

/// Ticks for a log10 axis over `[lo, hi]` (both > 0): powers of ten when the range holds at
/// least two, else 1-2-5 × 10^k, else linear 1-2-5 ticks.
pub fn log_ticks(lo: f64, hi: f64) -> Result<Ticks, PlotError> {
    for (what, v) in [
        ("log tick range lower end", lo),
        ("log tick range upper end", hi),
    ] {
        if !v.is_finite() {
            return Err(PlotError::NonFinite {
                what: what.into(),
                value: v,
            });
        }
        if v <= 0.0 {
            return Err(PlotError::OutOfRange {
                what: what.into(),
                value: v,
                allowed: "a log axis needs values > 0",
            });
        }
    }
    if lo > hi {
        return Err(PlotError::OutOfRange {
            what: "log tick range lower end".into(),
            value: lo,
            allowed: "must not exceed the upper end",
        });
    }
    let (klo, khi) = (lo.log10().floor() as i32 - 1, hi.log10().ceil() as i32 + 1);
    let inside = |v: f64| v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9);
    let decades: Vec<f64> = (klo..=khi)
        .map(|k| 10f64.powi(k))
        .filter(|&v| inside(v))
        .collect();
    if decades.len() >= 2 {
        // Thin to at most ~8 labels over very wide ranges: every 2nd, 3rd, ... decade.
        let stride = decades.len().div_ceil(8);
        let values = decades.into_iter().step_by(stride).collect();
        return Ok(Ticks {
            values,
            step: 10f64.powi(stride as i32),
        });
    }
    let one_two_five: Vec<f64> = (klo..=khi)
        .flat_map(|k| [1.0, 2.0, 5.0].map(|m| round_sig(m * 10f64.powi(k))))
        .filter(|&v| inside(v))
        .collect();
    if one_two_five.len() >= 3 {
        return Ok(Ticks {
            values: one_two_five,
            step: 2.0,
        });
    }
    nice_ticks(lo, hi, 5)
}

/// Number of decimals needed to tell ticks `step` apart (0 for steps >= 1).
fn decimals_for(step: f64) -> usize {
    if step <= 0.0 || step >= 1.0 {
        0
    } else {
        (-step.log10() - 1e-9).ceil().max(0.0) as usize
    }
}

fn round_to(v: f64, decimals: usize) -> f64 {
    let factor = 10f64.powi(decimals.min(15) as i32);
    let r = (v * factor).round() / factor;
    if r == 0.0 {
        0.0 // no "-0"
    } else {
        r
    }
}

/// Rounds to 12 significant digits, removing the noise of `m * 10^k` for negative `k`.
fn round_sig(v: f64) -> f64 {
    if v == 0.0 {
        return 0.0;
    }
    let digits = 11 - v.abs().log10().floor() as i32;
    let factor = 10f64.powi(digits);
    (v * factor).round() / factor
}

/// The label of a linear-axis tick `value` on an axis with tick spacing `step`.
///
/// Fixed notation with just enough decimals for the step ("0.2", "15", "0.05"); scientific
/// ("1e-5", "2.5e6") when the magnitude is below 1e-4 or at least 1e6.
pub fn format_tick(value: f64, step: f64) -> String {
    let magnitude = value.abs().max(step.abs());
    if value != 0.0 && !(1e-4..1e6).contains(&magnitude) {
        return format_scientific(value);
    }
    format!("{:.*}", decimals_for(step), value)
}

/// The label of a log-axis tick: plain decimals for 1e-3..1e5 ("0.02", "1.5", "100"),
/// scientific outside.
pub fn format_log_tick(value: f64) -> String {
    if (1e-3..1e5).contains(&value.abs()) {
        // Shortest round-trip form of the value cleaned to 12 significant digits: "0.02", "100".
        format!("{}", round_sig(value))
    } else {
        format_scientific(value)
    }
}

/// `1.5e-5`, `2e6`: Rust's `{:e}` with the mantissa trimmed to 3 significant digits.
fn format_scientific(value: f64) -> String {
    let s = format!("{:.2e}", value);
    match s.split_once('e') {
        Some((mantissa, exponent)) => {
            let mantissa = mantissa.trim_end_matches('0').trim_end_matches('.');
            format!("{mantissa}e{exponent}")
        }
        None => s,
    }
}

/// `value` with `sig` significant digits, for numbers quoted in titles (v_max = 7.31).
pub fn format_significant(value: f64, sig: usize) -> String {
    if value == 0.0 || !value.is_finite() {
        return format!("{value}");
    }
    let magnitude = value.abs().log10().floor() as i32;
    if !(-4..6).contains(&magnitude) {
        return format_scientific(value);
    }
    let decimals = (sig as i32 - 1 - magnitude).max(0) as usize;
    format!("{:.*}", decimals, value)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_gives_the_interval_count_nearest_the_target() {
        assert_eq!(nice_step(1.0, 5), 0.2); // 5 intervals exactly
        assert_eq!(nice_step(10.0, 5), 2.0);
        assert_eq!(nice_step(7.0, 5), 2.0); // 3.5 intervals beat 7
        assert_eq!(nice_step(11.0, 5), 2.0); // 5.5 beats 2.2
        assert_eq!(nice_step(1.22, 5), 0.2); // 6.1 beats 2.44
        assert_eq!(nice_step(0.003, 3), 0.001);
        assert_eq!(nice_step(3.0, 2), 2.0); // 3, 1.5 or 0.6 intervals: 1.5 is nearest 2
    }

    #[test]
    fn decimals_follow_the_step() {
        assert_eq!(decimals_for(0.2), 1);
        assert_eq!(decimals_for(0.05), 2);
        assert_eq!(decimals_for(0.1), 1);
        assert_eq!(decimals_for(5.0), 0);
    }
}
