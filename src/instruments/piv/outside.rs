//! PIV as an [`InstrumentKind`]: outside analyses get each recorded frame
//! pair and return a vector field on their own window grid; the truth is
//! computed on that grid and scored like the built-in analysis
//! ([`super::score::VectorMetrics`]).

use super::grid::Grid;
use super::image::Img;
use super::score::{RunSamples, VectorMetrics};
use super::truth::IaTruth;
use super::vectors::VectorField;
use crate::instruments::plugin::{run_each, Analyses, AnalysisMetrics, InstrumentKind};
use crate::report::metrics_of;
use crate::runtime::clock::Stopwatch;
use anyhow::Result;
use std::path::Path;

/// The PIV instrument's kind.
pub struct Piv;

/// One frame pair of the PIV camera.
pub struct PivPair<'a> {
    /// Pair number in the run (0-based).
    pub index: usize,
    /// The two exposures as recorded (counts, row-major, y down; the frames
    /// of `frames/pair_NNN_{a,b}.tif`).
    pub a: &'a Img,
    pub b: &'a Img,
    /// Time between the exposures, s.
    pub dt_s: f64,
    /// Magnification, px/m.
    pub px_per_m: f64,
}

impl InstrumentKind for Piv {
    const NAME: &'static str = "piv";
    type Raw<'a> = PivPair<'a>;
    /// Displacements A -> B in px on the analysis's own window grid
    /// ([`vectors_on_grid`]).
    type Measurement = VectorField;
}

/// A vector field on a window grid from its displacements (px, x right,
/// y down, window by window in the grid's row-major order) and validity.
pub fn vectors_on_grid(grid: Grid, u: Vec<f64>, v: Vec<f64>, valid: Vec<bool>) -> Result<VectorField> {
    let n = grid.len();
    anyhow::ensure!(
        u.len() == n && v.len() == n && valid.len() == n,
        "a vector field on a grid of {n} windows needs {n} values of u, v and valid (got {}, {}, {})",
        u.len(),
        v.len(),
        valid.len()
    );
    let x = (0..n).map(|k| grid.xc(k % grid.nx)).collect();
    let y = (0..n).map(|k| grid.yc(k / grid.nx)).collect();
    Ok(VectorField { grid, x, y, u, v, valid, passes: Vec::new(), fft_fallback: 0 })
}

/// The outside analyses' samples over a run's pairs.
#[derive(Default)]
pub struct OutsideSamples {
    names: Vec<String>,
    samples: Vec<RunSamples>,
}

impl OutsideSamples {
    pub fn new(analyses: &mut Analyses) -> Self {
        let names: Vec<String> = analyses.of::<Piv>().iter().map(|a| a.name().to_string()).collect();
        OutsideSamples { samples: vec![RunSamples::default(); names.len()], names }
    }

    /// Analyse one pair with every outside analysis, write its vectors to
    /// `dir/analyses/<name>/pair_NNN.csv`, and add them with the truth on
    /// their grid (`truth_on`) to its samples.
    pub fn add_pair(&mut self, analyses: &mut Analyses, raw: &PivPair<'_>, dir: &Path, truth_on: impl Fn(&Grid) -> IaTruth) -> Result<()> {
        let mut clock = Stopwatch::start();
        run_each::<Piv>(analyses.of::<Piv>(), raw, |i, vf| {
            let spent = clock.elapsed().wall_s;
            vf.write_csv(&dir.join("analyses").join(&self.names[i]).join(format!("pair_{:03}.csv", raw.index)))?;
            self.samples[i].add_pair(&vf, &truth_on(&vf.grid), spent);
            clock = Stopwatch::start();
            Ok(())
        })
    }

    /// Each analysis's vector metrics at mean frame separation `dt` (s) and
    /// magnification `m` (px/m).
    pub fn metrics(&self, dt: f64, m: f64) -> AnalysisMetrics {
        self.names.iter().zip(&self.samples).map(|(n, s)| (n.clone(), metrics_of(&VectorMetrics::new(s, dt, m)))).collect()
    }
}
