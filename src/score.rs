//! One metrics library for every instrument, so the numbers mean the same
//! everywhere (`docs/instruments.md`, Scoring). Pairs (measured, true) with a
//! non-finite member are skipped and counted as invalid.

/// Summary of the error of `measured` against `truth`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ErrorStats {
    /// Number of valid (finite) pairs used.
    pub n: usize,
    /// Mean of (measured - true).
    pub bias: f64,
    /// Root mean square of (measured - true).
    pub rms: f64,
    /// Largest |measured - true|.
    pub max_abs: f64,
    /// Fraction of pairs that were valid.
    pub valid_fraction: f64,
}

pub fn error_stats(measured: &[f64], truth: &[f64]) -> ErrorStats {
    assert_eq!(measured.len(), truth.len(), "error_stats: length mismatch");
    let (mut n, mut s, mut s2, mut mx) = (0usize, 0.0, 0.0, 0.0f64);
    for (m, t) in measured.iter().zip(truth) {
        if m.is_finite() && t.is_finite() {
            let e = m - t;
            n += 1;
            s += e;
            s2 += e * e;
            mx = mx.max(e.abs());
        }
    }
    let total = measured.len().max(1);
    if n == 0 {
        return ErrorStats { n: 0, bias: f64::NAN, rms: f64::NAN, max_abs: f64::NAN, valid_fraction: 0.0 };
    }
    ErrorStats { n, bias: s / n as f64, rms: (s2 / n as f64).sqrt(), max_abs: mx, valid_fraction: n as f64 / total as f64 }
}

/// Root mean square of the values.
pub fn rms(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}

/// Relative error |g_hat - g| / |g| (Euclidean norms).
pub fn relative_error(measured: &[f64], truth: &[f64]) -> f64 {
    assert_eq!(measured.len(), truth.len());
    let num: f64 = measured.iter().zip(truth).map(|(a, b)| (a - b) * (a - b)).sum();
    let den: f64 = truth.iter().map(|b| b * b).sum();
    (num / den).sqrt()
}

/// Pearson correlation coefficient.
pub fn correlation(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let n = a.len() as f64;
    let ma = a.iter().sum::<f64>() / n;
    let mb = b.iter().sum::<f64>() / n;
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    sab / (saa * sbb).sqrt()
}

/// Fraction of entries flagged valid.
pub fn valid_fraction(flags: &[bool]) -> f64 {
    if flags.is_empty() {
        return 0.0;
    }
    flags.iter().filter(|f| **f).count() as f64 / flags.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_of_known_errors() {
        let s = error_stats(&[1.0, 2.0, f64::NAN, 4.0], &[0.0, 2.0, 1.0, 5.0]);
        assert_eq!(s.n, 3);
        assert!((s.bias - 0.0).abs() < 1e-15);
        assert!((s.rms - (2.0f64 / 3.0).sqrt()).abs() < 1e-15);
        assert_eq!(s.valid_fraction, 0.75);
        assert!((correlation(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.0]) - 1.0).abs() < 1e-15);
        assert!((relative_error(&[1.0, 1.0], &[1.0, 0.0]) - 1.0).abs() < 1e-15);
    }
}
