//! Axis ticks and number labels shared by the charts (`plot`) and the colour bars
//! (`raster`): 1-2-5 linear ticks, decade ticks, and labels that trim trailing zeros.

/// Axis ticks: the axis runs from `lo` to `hi`, tick positions are `values`.
#[derive(Clone, Debug, PartialEq)]
pub struct Ticks {
    pub lo: f64,
    pub hi: f64,
    /// Distance between ticks (linear), or decades between ticks (log).
    pub step: f64,
    pub values: Vec<f64>,
}

/// A 1, 2 or 5 x 10^k step that cuts `span` into about `target` intervals
/// (never fewer than `target`'s worth rounded to the next nice step).
pub fn nice_step(span: f64, target: usize) -> f64 {
    let raw = span / target.max(1) as f64;
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let e = raw.log10().floor() as i32;
    let mag = pow10(e);
    let norm = raw / mag;
    let m = if norm <= 1.0 + 1e-9 {
        1.0
    } else if norm <= 2.0 + 1e-9 {
        2.0
    } else if norm <= 5.0 + 1e-9 {
        5.0
    } else {
        10.0
    };
    m * mag
}

/// 10^e, exact for the representable powers.
pub(crate) fn pow10(e: i32) -> f64 {
    if e >= 0 { 10f64.powi(e) } else { 1.0 / 10f64.powi(-e) }
}

/// Linear ticks covering `[min, max]` with about `target` intervals; the axis
/// limits are widened to the enclosing multiples of the step.
pub fn nice_ticks(min: f64, max: f64, target: usize) -> Ticks {
    let (mut min, mut max) = if min.is_finite() && max.is_finite() && (max - min).is_finite() { (min.min(max), min.max(max)) } else { (0.0, 1.0) };
    if max - min <= 1e-12 * max.abs().max(min.abs()) {
        let d = if min == 0.0 { 1.0 } else { 0.1 * min.abs() };
        (min, max) = (min - d, max + d);
    }
    let step = nice_step(max - min, target);
    let snap = |k: f64, f: fn(f64) -> f64| {
        if (k - k.round()).abs() < 1e-9 { k.round() } else { f(k) }
    };
    let k0 = snap(min / step, f64::floor);
    let k1 = snap(max / step, f64::ceil);
    let values: Vec<f64> = (0..=(k1 - k0) as i64).map(|i| (k0 + i as f64) * step + 0.0).collect();
    Ticks { lo: k0 * step, hi: k1 * step, step, values }
}

/// Decade ticks 10^k covering `[min, max]` (both > 0); when there are more than
/// `max_labels` decades the ticks are every `step` decades.
pub fn log_ticks(min: f64, max: f64, max_labels: usize) -> Ticks {
    let ok = |v: f64| v.is_finite() && v > 0.0;
    let (min, max) = match (ok(min), ok(max)) {
        (true, true) => (min.min(max), min.max(max)),
        (true, false) => (min, min),
        (false, true) => (max, max),
        (false, false) => (1.0, 10.0),
    };
    let snap = |k: f64, f: fn(f64) -> f64| {
        if (k - k.round()).abs() < 1e-9 { k.round() } else { f(k) }
    };
    let e0 = (snap(min.log10(), f64::floor) as i32).clamp(-300, 299);
    let mut e1 = (snap(max.log10(), f64::ceil) as i32).clamp(-300, 300);
    if e1 <= e0 {
        e1 = e0 + 1;
    }
    let decades = (e1 - e0) as usize;
    let stride = decades.div_ceil(max_labels.max(1)).max(1) as i32;
    // Keep the ticks on multiples of the stride so they line up across plots.
    let e0 = e0.div_euclid(stride) * stride;
    let e1 = -((-e1).div_euclid(stride)) * stride;
    let values = (0..=(e1 - e0) / stride).map(|i| pow10(e0 + i * stride)).collect();
    Ticks { lo: pow10(e0), hi: pow10(e1), step: stride as f64, values }
}

/// Labels for linear tick `values` spaced `step` apart, in one shared style:
/// decimals just fine enough for the step (`0`, `0.005`, `120`, `2.5`) or, when all
/// ticks are below 1e-3 or some reach 1e5, exponent form (`2.5e-4`, `3e7`).
pub fn format_ticks(values: &[f64], step: f64) -> Vec<String> {
    let m = values.iter().filter(|v| v.is_finite()).fold(0.0f64, |m, v| m.max(v.abs()));
    let exponent = m >= 1e5 || (m > 0.0 && m < 1e-3);
    // Power of ten of the step's last significant digit (2.5e5 -> 4, 0.001 -> -3).
    let step_exp = if step.is_finite() && step > 0.0 {
        let e = (step.log10() + 1e-9).floor() as i32;
        let m = step / pow10(e);
        let extra = (0..4).find(|&d| {
            let v = m * pow10(d);
            (v - v.round()).abs() < 1e-6 * v
        });
        e - extra.unwrap_or(3)
    } else {
        0
    };
    values
        .iter()
        .map(|&v| {
            let v = v + 0.0;
            if !v.is_finite() {
                format!("{v}")
            } else if v.abs() < 1e-9 * step.abs() || v == 0.0 {
                "0".to_string()
            } else if exponent {
                let e = (v.abs().log10() + 1e-9).floor() as i32;
                let d = (e - step_exp).clamp(0, 15) as usize;
                trim_exponent(&format!("{v:.d$e}"))
            } else {
                let d = (-step_exp).clamp(0, 15) as usize;
                trim_decimal(&format!("{v:.d$}"))
            }
        })
        .collect()
}

/// Label of the decade 10^k: `0.01` ... `1000` written out, `1e-3`, `1e4` beyond.
pub fn format_decade(k: i32) -> String {
    if (-2..=3).contains(&k) {
        let d = (-k).max(0) as usize;
        format!("{:.d$}", pow10(k))
    } else {
        format!("1e{k}")
    }
}

/// Removes trailing zeros after a decimal point (and the point itself).
pub(crate) fn trim_decimal(s: &str) -> String {
    let s = if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.') } else { s };
    if s == "-0" { "0".to_string() } else { s.to_string() }
}

/// Removes trailing zeros of the mantissa of `1.500e3`-style numbers.
pub(crate) fn trim_exponent(s: &str) -> String {
    match s.split_once('e') {
        Some((m, e)) => format!("{}e{e}", trim_decimal(m)),
        None => trim_decimal(s),
    }
}
