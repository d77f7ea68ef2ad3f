//! A new instrument plugged into a run without forking spoutlab: a bed-
//! height gauge that reads the height of the bed surface (here: the top
//! of the particles, the 95th percentile of their upper edges) at a fixed
//! rate with Gaussian noise, writes what it read, and scores it against the
//! simulated truth (`docs/api.md`).
//!
//!     cargo run --release --example custom_instrument [-- OUT_DIR]
//!
//! Its case table is `[instruments.bed_gauge]` with `rate_hz` and
//! `noise_mm`; the example appends one to the falling column case. The
//! gauge's samples go into the run's checkpoints (`Checkpoint`), so a
//! stopped run resumes with them.

use anyhow::Result;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::Deserialize;
use spoutlab::prelude::*;
use std::path::Path;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct GaugeConfig {
    /// Readings per second, Hz.
    rate_hz: f64,
    /// Standard deviation of the reading noise, mm.
    noise_mm: f64,
}

struct BedGauge {
    cfg: GaugeConfig,
    /// The noise of reading k comes from a generator seeded with seed + k,
    /// so a resumed run draws the same noise without saving a generator.
    seed: u64,
    /// (time s, true height m, reading m)
    samples: Vec<(f64, f64, f64)>,
}

/// The 95th percentile of the particles' upper edges, m.
fn surface_height(ctx: &SampleContext) -> f64 {
    let p = ctx.particles;
    let mut tops: Vec<f64> = (0..p.len()).map(|i| p.pos[i].z + p.radius[i]).collect();
    tops.sort_by(f64::total_cmp);
    tops[(0.95 * (tops.len() - 1) as f64).round() as usize]
}

impl Observer for BedGauge {
    fn name(&self) -> &str {
        "bed_gauge"
    }
    fn sample_interval_s(&self) -> f64 {
        1.0 / self.cfg.rate_hz
    }
    fn sample(&mut self, ctx: &SampleContext) -> Result<()> {
        let truth = surface_height(ctx);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(self.seed.wrapping_add(self.samples.len() as u64));
        let noise = Normal::new(0.0, self.cfg.noise_mm * 1e-3)?.sample(&mut rng);
        self.samples.push((ctx.time_s, truth, truth + noise));
        Ok(())
    }
}

impl Checkpoint for BedGauge {
    fn section(&self) -> String {
        "instrument.bed_gauge".into()
    }
    fn save(&self, out: &mut Encoder) {
        out.u64(self.samples.len() as u64);
        for &(t, h, r) in &self.samples {
            out.f64s(&[t, h, r]);
        }
    }
    fn restore(&mut self, data: &mut Decoder) -> Result<(), String> {
        let n = data.u64()? as usize;
        self.samples = (0..n).map(|_| data.f64s().map(|v| (v[0], v[1], v[2]))).collect::<Result<_, _>>()?;
        Ok(())
    }
}

impl Instrument for BedGauge {
    fn finish(&mut self, dir: &Path, _plots: &Path) -> Result<Metrics> {
        std::fs::create_dir_all(dir)?;
        let mut csv = String::from("t_s,reading_m,true_m\n");
        for &(t, h, r) in &self.samples {
            csv += &format!("{t:.6},{r:.6},{h:.6}\n");
        }
        std::fs::write(dir.join("heights.csv"), csv)?;
        let n = self.samples.len().max(1) as f64;
        let rms = (self.samples.iter().map(|&(_, h, r)| (r - h).powi(2)).sum::<f64>() / n).sqrt();
        let mut m = Metrics::new();
        m.insert("readings".into(), self.samples.len().into());
        m.insert("height_rms_error_mm".into(), (rms * 1e3).into());
        Ok(m)
    }
}

fn main() -> Result<()> {
    let dir = std::env::args().nth(1).map(std::path::PathBuf::from).unwrap_or_else(|| std::env::temp_dir().join("spoutlab_example_custom_instrument"));
    std::fs::create_dir_all(&dir)?;
    let base = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/cases/examples/falling_column.toml"))?;
    let case_path = dir.join("falling_column_gauge.toml");
    std::fs::write(&case_path, base + "\n[instruments.bed_gauge]\nrate_hz = 200.0\nnoise_mm = 0.5\n")?;

    let mut extra = Analyses::new();
    extra.instrument(
        "bed_gauge",
        Box::new(|path: &Path, case: &Case, table: &toml::Value, field: &str| {
            let cfg: GaugeConfig = table.clone().try_into().map_err(|e: toml::de::Error| InputError::new(path, field, e.message().to_string()))?;
            if !(cfg.rate_hz > 0.0 && cfg.noise_mm >= 0.0) {
                return Err(InputError::new(path, field, "rate_hz must be > 0 and noise_mm >= 0"));
            }
            Ok(Box::new(BedGauge { cfg, seed: case.seed ^ 0xbed, samples: Vec::new() }) as Box<dyn Instrument>)
        }),
    )?;
    let opts = RunOptions { case_path, out: Some(dir.join("run")), force: true, quiet: true, ..Default::default() };
    let result = run_with(&opts, &mut extra)?;
    let gauge = &result.report.instruments["bed_gauge"].metrics;
    println!("bed_gauge: {} readings, RMS error {:.3} mm (noise 0.5 mm)", gauge["readings"], gauge["height_rms_error_mm"].as_f64().unwrap_or(f64::NAN));
    println!("readings: {}", result.out_dir.join("bed_gauge/heights.csv").display());
    Ok(())
}
