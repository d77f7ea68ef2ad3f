//! Statistics of a sampled signal for the bed analysis (`docs/scenes.md`,
//! Analysis): mean, RMS of the fluctuations and the one-sided power spectrum
//! (periodogram on rustfft) with its dominant frequency.

use rustfft::{num_complex::Complex, FftPlanner};
use serde::{Deserialize, Serialize};

/// One-sided power spectral density of a signal.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Spectrum {
    /// Frequencies k fs / N, k = 0 .. N/2, Hz.
    pub frequency_hz: Vec<f64>,
    /// Power spectral density of the fluctuations, (signal unit)^2 / Hz.
    /// Normalised so that sum(psd) * fs / N equals the variance (Parseval).
    pub psd: Vec<f64>,
}

/// Mean and RMS of the fluctuations about it, `sqrt(<(x - <x>)^2>)`; (0, 0)
/// for an empty signal.
pub fn mean_rms(x: &[f64]) -> (f64, f64) {
    if x.is_empty() {
        return (0.0, 0.0);
    }
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / n;
    (m, var.sqrt())
}

/// Periodogram of the fluctuations of `x` sampled at `rate_hz`:
/// `X_k = sum_n (x_n - <x>) exp(-2 pi i k n / N)`, `S_k = |X_k|^2 / (N fs)`,
/// doubled for 0 < k < N/2 (one-sided). Fewer than 2 samples give an empty
/// spectrum.
pub fn power_spectrum(x: &[f64], rate_hz: f64) -> Spectrum {
    let n = x.len();
    if n < 2 || rate_hz <= 0.0 {
        return Spectrum::default();
    }
    let (m, _) = mean_rms(x);
    let mut buf: Vec<Complex<f64>> = x.iter().map(|v| Complex::new(v - m, 0.0)).collect();
    FftPlanner::new().plan_fft_forward(n).process(&mut buf);
    let half = n / 2;
    let norm = 1.0 / (n as f64 * rate_hz);
    let psd = (0..=half)
        .map(|k| {
            let s = buf[k].norm_sqr() * norm;
            if k == 0 || (n.is_multiple_of(2) && k == half) {
                s
            } else {
                2.0 * s
            }
        })
        .collect();
    let frequency_hz = (0..=half).map(|k| k as f64 * rate_hz / n as f64).collect();
    Spectrum { frequency_hz, psd }
}

/// Frequency of the largest spectral peak above zero frequency, Hz (0 when
/// the spectrum has no such bin).
pub fn dominant_frequency(s: &Spectrum) -> f64 {
    let mut best = (0.0, 0.0);
    for (f, p) in s.frequency_hz.iter().zip(&s.psd).skip(1) {
        if *p > best.1 {
            best = (*f, *p);
        }
    }
    best.0
}
