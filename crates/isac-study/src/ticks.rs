//! The ticks of a figure's axes as a reader reads them: a logarithmic axis marked at its decades
//! (and at 2× and 5× where it spans few of them, or at a swept parameter's own values), each
//! labelled in the unit a reader thinks in: a length in µm, mm, cm, m or km, any other quantity
//! as a plain number or a power of ten.

/// What an axis measures, for its tick labels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    /// A length in metres (labelled µm, mm, cm, m, km).
    Metres,
    /// Anything else (labelled as plain numbers).
    Plain,
}

impl Unit {
    /// The unit of an axis labelled `label`: metres when the label ends in "(m)".
    pub fn of_label(label: &str) -> Unit {
        if label.trim_end().ends_with("(m)") { Unit::Metres } else { Unit::Plain }
    }
}

/// The major ticks of a logarithmic axis over [lo, hi] (0 < lo < hi): its decades, with 2× and
/// 5× added when fewer than three decades fall inside, and every 1..9 × 10^k when that is still
/// fewer than three; or, when `values` (a swept parameter's) has 2 to 12 distinct values inside,
/// those values.
pub fn log_ticks(lo: f64, hi: f64, values: &[f64]) -> Vec<f64> {
    if !(lo > 0.0 && hi > lo && hi.is_finite()) {
        return Vec::new();
    }
    let mut own: Vec<f64> = values.iter().copied().filter(|v| (lo..=hi).contains(v)).collect();
    own.sort_by(f64::total_cmp);
    own.dedup();
    if (2..=12).contains(&own.len()) {
        return own;
    }
    for mantissas in [&[1.0][..], &[1.0, 2.0, 5.0], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]] {
        let ticks = multiples(lo, hi, mantissas);
        if ticks.len() >= 3 || mantissas.len() == 9 {
            return ticks;
        }
    }
    Vec::new()
}

/// The minor ticks of a logarithmic axis over [lo, hi]: 2..9 × 10^k (its light grid).
pub fn log_minor_ticks(lo: f64, hi: f64) -> Vec<f64> {
    if !(lo > 0.0 && hi > lo && hi.is_finite()) {
        return Vec::new();
    }
    multiples(lo, hi, &[2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0])
}

/// m × 10^k in [lo, hi] for each mantissa m, ascending (at most 400 decades).
fn multiples(lo: f64, hi: f64, mantissas: &[f64]) -> Vec<f64> {
    let (k0, k1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let mut out = Vec::new();
    for k in k0..=k1.min(k0 + 400) {
        for &m in mantissas {
            // m·10^k from the decimal text, so that 0.1 is the double nearest to 0.1
            let v: f64 = format!("{m}e{k}").parse().unwrap_or(f64::NAN);
            if (lo..=hi).contains(&v) {
                out.push(v);
            }
        }
    }
    out
}

/// The label of a tick at `v` on an axis of `unit`.
pub fn label(v: f64, unit: Unit) -> String {
    if v == 0.0 || !v.is_finite() {
        return number(v);
    }
    match unit {
        Unit::Plain => {
            let a = v.abs();
            if (1e-3..1e5).contains(&a) { number(v) } else { power_of_ten(v) }
        }
        Unit::Metres => {
            let a = v.abs();
            let (scale, unit) = match a {
                a if a >= 1e3 => (1e-3, "km"),
                a if a >= 1.0 => (1.0, "m"),
                a if a >= 1e-2 => (1e2, "cm"),
                a if a >= 1e-3 => (1e3, "mm"),
                _ => (1e6, "µm"),
            };
            format!("{} {unit}", number(v * scale))
        }
    }
}

/// The decade of `v` ≠ 0: k with 10^k ≤ |v| < 10^(k+1) (against the rounding of log10 at
/// exact powers of ten).
fn decade(v: f64) -> i32 {
    let a = v.abs();
    let k = a.log10().floor() as i32;
    if 10f64.powi(k + 1) <= a * (1.0 + 1e-12) {
        k + 1
    } else if 10f64.powi(k) > a * (1.0 + 1e-12) {
        k - 1
    } else {
        k
    }
}

/// `v` with at most 3 significant digits, without trailing zeros.
fn number(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let digits = (2 - decade(v)).max(0) as usize;
    let s = format!("{v:.digits$}");
    if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s }
}

/// `v` as m·10ⁿ with a superscript exponent (10⁻⁵, 2·10⁶).
fn power_of_ten(v: f64) -> String {
    let k = decade(v);
    let m = v / 10f64.powi(k);
    let exponent: String = k
        .to_string()
        .chars()
        .map(|c| match c {
            '-' => '⁻',
            d => ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'][d.to_digit(10).unwrap_or(0) as usize],
        })
        .collect();
    if (m - 1.0).abs() < 1e-9 { format!("10{exponent}") } else { format!("{}·10{exponent}", number(m)) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decades_and_their_labels() {
        // nine decades of errors: one tick a decade, in the units of a length
        let t = log_ticks(7e-6, 200.0, &[]);
        let labels: Vec<String> = t.iter().map(|&v| label(v, Unit::Metres)).collect();
        assert_eq!(labels, ["10 µm", "100 µm", "1 mm", "1 cm", "10 cm", "1 m", "10 m", "100 m"]);
        // a short range gets 2× and 5×, a shorter one every digit
        let t: Vec<String> = log_ticks(0.004, 0.3, &[]).iter().map(|&v| label(v, Unit::Metres)).collect();
        assert_eq!(t, ["5 mm", "1 cm", "2 cm", "5 cm", "10 cm", "20 cm"]);
        assert_eq!(log_ticks(0.15, 0.6, &[]), [0.2, 0.3, 0.4, 0.5, 0.6]);
        // a swept parameter's values are its ticks
        assert_eq!(
            log_ticks(0.8, 80.0, &[1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 64.0]),
            [1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0]
        );
        // plain numbers, and powers of ten far from 1
        assert_eq!((label(0.01, Unit::Plain), label(400.0, Unit::Plain)), ("0.01".into(), "400".into()));
        assert_eq!((label(1e-5, Unit::Plain), label(2e6, Unit::Plain)), ("10⁻⁵".into(), "2·10⁶".into()));
        assert_eq!(Unit::of_label("90th percentile of the error (m)"), Unit::Metres);
        assert_eq!(Unit::of_label("carrier (MHz)"), Unit::Plain);
        assert!(log_ticks(0.0, 1.0, &[]).is_empty() && log_ticks(1.0, f64::INFINITY, &[]).is_empty());
    }
}
