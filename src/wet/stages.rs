//! Bed height and pressure drop per stage of wetting (`docs/wet.md`,
//! Stages of wetting): the analysis window [`WetParams::average_from_s`],
//! `end_s`] split into `stages` equal time windows; per window the mean
//! moisture and restitution, and the mean and RMS fluctuation of the bed
//! height [4.19] (wet series) and of the bed pressure drop (the gas
//! stage's series between `gas.pressure_drop_heights_m`).
//!
//! [`WetParams::average_from_s`]: super::WetParams

use super::Wet;
use serde::Serialize;

/// One stage of wetting. RMS: root mean square of the samples' deviation
/// from the stage's mean (0 with fewer than two samples).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct WetStage {
    /// Window [from_s, to_s), the last one closed, s.
    pub from_s: f64,
    pub to_s: f64,
    /// Wet series samples in the window, and their mean X_w and e_n.
    pub samples: usize,
    pub mean_x_w: f64,
    pub mean_e_n: f64,
    /// Mean particle height, m.
    pub bed_height_mean_m: f64,
    pub bed_height_rms_m: f64,
    /// Pressure-drop samples in the window and their mean and RMS, Pa
    /// (0 samples without gas).
    pub pressure_samples: usize,
    pub pressure_drop_mean_pa: f64,
    pub pressure_drop_rms_pa: f64,
}

/// Mean and RMS deviation of the values `v[k]` whose times `t[k]` lie in the window.
fn mean_rms(t: &[f64], v: &[f64], inside: impl Fn(f64) -> bool) -> (usize, f64, f64) {
    let sel: Vec<f64> = t.iter().zip(v).filter(|(t, _)| inside(**t)).map(|(_, x)| *x).collect();
    let n = sel.len();
    if n == 0 {
        return (0, 0.0, 0.0);
    }
    let mean = sel.iter().sum::<f64>() / n as f64;
    let var = if n > 1 { sel.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n as f64 } else { 0.0 };
    (n, mean, var.sqrt())
}

/// The stage windows of [from, to] split into `n` equal parts.
pub fn windows(from: f64, to: f64, n: usize) -> Vec<(f64, f64)> {
    let h = (to - from).max(0.0) / n.max(1) as f64;
    (0..n.max(1)).map(|k| (from + h * k as f64, if k + 1 == n.max(1) { to } else { from + h * (k + 1) as f64 })).collect()
}

impl Wet {
    /// The stages of wetting; `dp` the pressure-drop series (times s, Pa) when there is gas.
    pub fn stages(&self, dp: Option<(&[f64], &[f64])>) -> Vec<WetStage> {
        let s = &self.series;
        let ws = windows(self.par.average_from_s, self.par.end_s, self.par.stages);
        let last = ws.len() - 1;
        ws.iter()
            .enumerate()
            .map(|(k, &(a, b))| {
                let inside = |t: f64| t + 1e-12 >= a && (t + 1e-12 < b || (k == last && t <= b + 1e-12));
                let (samples, mean_x_w, _) = mean_rms(&s.t_s, &s.mean_x_w, inside);
                let (_, mean_e_n, _) = mean_rms(&s.t_s, &s.mean_e_n, inside);
                let (_, h, h_rms) = mean_rms(&s.t_s, &s.bed_height_m, inside);
                let (np, p, p_rms) = dp.map_or((0, 0.0, 0.0), |(t, v)| mean_rms(t, v, inside));
                WetStage {
                    from_s: a,
                    to_s: b,
                    samples,
                    mean_x_w,
                    mean_e_n,
                    bed_height_mean_m: h,
                    bed_height_rms_m: h_rms,
                    pressure_samples: np,
                    pressure_drop_mean_pa: p,
                    pressure_drop_rms_pa: p_rms,
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windows_cover_the_interval_and_samples_fall_in_one_stage() {
        let w = windows(0.1, 0.4, 3);
        assert_eq!(w.len(), 3);
        assert_eq!((w[0].0, w[2].1), (0.1, 0.4));
        assert!((w[1].0 - 0.2).abs() < 1e-15 && w[0].1 == w[1].0 && w[1].1 == w[2].0);
        // A sine of period 0.01 s sampled 1000 times per period-aligned
        // window: mean about the offset, RMS amplitude / sqrt 2.
        let t: Vec<f64> = (0..3000).map(|k| 0.1 + 1e-4 * k as f64).collect();
        let v: Vec<f64> = t.iter().map(|t| 7.0 + 2.0 * (2.0 * std::f64::consts::PI * t / 0.01).sin()).collect();
        let (n, m, r) = mean_rms(&t, &v, |x| x + 1e-12 >= 0.2 && x + 1e-12 < 0.3);
        assert_eq!(n, 1000);
        assert!((m - 7.0).abs() < 1e-9 && (r - 2.0 / 2f64.sqrt()).abs() < 1e-9, "{m} {r}");
    }
}
