//! The PIV analysis [3.1] (docs/piv.md, "Analysis"): any grey frame pair ->
//! displacement vectors on a grid of interrogation windows, px per frame
//! pair (velocity v = s / (M dt), M the magnification in px/m, dt the
//! frame separation in s).
//!
//! Multi-pass scheme: FFT cross-correlation of the first pass (on 2 x 2
//! binned frames, refined at full resolution by default), then passes with
//! symmetric window deformation from the previous pass's validated,
//! smoothed field (frame A sampled at x - d/2, frame B at x + d/2, so the
//! estimate belongs to the window centre at mid-time); each later pass
//! measures the residual by direct correlation around lag 0 and adds it to
//! the predictor. Three-point Gaussian sub-pixel fit, low-signal window
//! flag, normalised median test with median replacement.
//!
//! Results do not depend on the thread count or on SIMD (every kernel has
//! a fixed operation order).

use super::correlate::{Fit, Peak};
use super::deform::deform_pair;
use super::grid::Grid;
use super::image::{read_grey, read_npy_field, Img, TruthField};
use super::interp::{prefilter_into, GridField, Interp};
use super::pass::{bin, correlate_grid, correlate_pass, Offset};
use super::score::score_against_field;
use super::settings::{Settings, SettingsError};
use super::signal::low_signal;
use super::validate::{median_test, replace_flagged};
pub use super::vectors::VectorField;
use crate::error::InputError;
use anyhow::Result;
use std::path::PathBuf;
use thiserror::Error;

/// Why an analysis did not run.
#[derive(Debug, Clone, Error)]
pub enum AnalysisError {
    #[error("frames differ in size: {aw} x {ah} vs {bw} x {bh}")]
    FrameSizes { aw: usize, ah: usize, bw: usize, bh: usize },
    #[error(transparent)]
    Settings(#[from] SettingsError),
    #[error("non-finite displacement after validation (internal error)")]
    NonFinite,
}

/// Image buffers of an analysis (B-spline coefficients per kind, deformed
/// frames), kept between pairs so a sequence of pairs allocates them once:
/// pass the same workspace to [`analyse_with`].
#[derive(Default)]
pub struct Workspace {
    coefs: Vec<(Interp, Img, Img)>,
    da: Img,
    db: Img,
}

impl Workspace {
    /// Prefilter both frames for every interpolation kind that needs
    /// B-spline coefficients.
    fn prefilter(&mut self, a: &Img, b: &Img, kinds: &[Interp]) {
        let need: Vec<Interp> = kinds.iter().copied().filter(|k| k.needs_prefilter()).collect();
        self.coefs.retain(|c| need.contains(&c.0));
        for &it in &need {
            if !self.coefs.iter().any(|c| c.0 == it) {
                self.coefs.push((it, Img::default(), Img::default()));
            }
        }
        for (it, ca, cb) in self.coefs.iter_mut() {
            rayon::join(|| prefilter_into(*it, a, ca), || prefilter_into(*it, b, cb));
        }
    }
}

/// Run the multi-pass analysis on a frame pair.
pub fn analyse(a: &Img, b: &Img, set: &Settings) -> Result<VectorField, AnalysisError> {
    analyse_with(&mut Workspace::default(), a, b, set)
}

/// The validated field of one pass.
struct PassResult {
    grid: Grid,
    u: Vec<f64>,
    v: Vec<f64>,
    flags: Vec<bool>,
}

/// [`analyse`] with reusable buffers (identical results).
pub fn analyse_with(ws: &mut Workspace, a: &Img, b: &Img, set: &Settings) -> Result<VectorField, AnalysisError> {
    if a.w != b.w || a.h != b.h {
        return Err(AnalysisError::FrameSizes { aw: a.w, ah: a.h, bw: b.w, bh: b.h });
    }
    set.check(a.w, a.h)?;
    let (w, h) = (a.w, a.h);
    let sched = set.schedule(w, h);
    let np = sched.len();
    let mut kinds: Vec<Interp> = Vec::new();
    for p in (1..np).filter(|&p| set.deforms(p, np)) {
        if !kinds.contains(&set.interp_of(p, np)) {
            kinds.push(set.interp_of(p, np));
        }
    }
    ws.prefilter(a, b, &kinds);
    let mut fft_fallback = 0usize;
    let mut passes = Vec::with_capacity(np);
    let mut last: Option<PassResult> = None;
    for (pass, &win) in sched.iter().enumerate() {
        let grid = Grid::new(w, h, win, set.overlap);
        let (base, peaks) = match &last {
            None => (vec![(0.0, 0.0); grid.len()], first_pass(a, b, &grid, set, &mut fft_fallback)),
            Some(prev) => {
                let pred = predictor(prev, set.smooth_predictor);
                if set.deforms(pass, np) {
                    deformed_pass(ws, a, b, &grid, &pred, set.interp_of(pass, np), set, &mut fft_fallback)
                } else {
                    offset_pass(a, b, &grid, &pred, set, &mut fft_fallback)
                }
            }
        };
        let res = validate_pass(a, b, grid, &base, &peaks, set);
        let nbad = res.flags.iter().filter(|f| **f).count();
        passes.push((win, res.grid.len(), nbad as f64 / res.grid.len() as f64));
        last = Some(res);
    }
    let PassResult { grid, u, v, flags } = last.expect("at least one pass (checked)");
    if u.iter().chain(v.iter()).any(|q| !q.is_finite()) {
        return Err(AnalysisError::NonFinite);
    }
    let (xs, ys) = (grid.xs(), grid.ys());
    let x = ys.iter().flat_map(|_| xs.iter().copied()).collect();
    let y = ys.iter().flat_map(|&yy| xs.iter().map(move |_| yy)).collect();
    Ok(VectorField { grid, x, y, u, v, valid: flags.iter().map(|f| !f).collect(), passes, fft_fallback })
}

/// Base (predictor) plus measured residual per window, the low-signal
/// flag, the normalised median test and median replacement.
fn validate_pass(a: &Img, b: &Img, grid: Grid, base: &[(f64, f64)], peaks: &[Peak], set: &Settings) -> PassResult {
    let low = low_signal(a, b, &grid, set.min_window_std);
    let bad: Vec<bool> = peaks.iter().zip(&low).map(|(p, l)| !p.ok || *l).collect();
    let mut u: Vec<f64> = base.iter().map(|b| b.0).collect();
    let mut v: Vec<f64> = base.iter().map(|b| b.1).collect();
    for (k, p) in peaks.iter().enumerate() {
        if p.ok {
            u[k] += p.dx;
            v[k] += p.dy;
        }
    }
    let flags = median_test(&u, &v, grid.nx, grid.ny, &bad, set.median_eps, set.median_threshold);
    replace_flagged(&mut u, &mut v, grid.nx, grid.ny, &flags);
    PassResult { grid, u, v, flags }
}

/// The predictor of the next pass: the validated field, smoothed by
/// [1 2 1]/4 when `smooth`, bilinear between the window centres.
fn predictor(prev: &PassResult, smooth: bool) -> GridField {
    let (nx, ny) = (prev.grid.nx, prev.grid.ny);
    let (u, v) = if smooth { (smooth121(&prev.u, nx, ny), smooth121(&prev.v, nx, ny)) } else { (prev.u.clone(), prev.v.clone()) };
    GridField { xs: prev.grid.xs(), ys: prev.grid.ys(), u, v }
}

/// The first pass: FFT correlation, on binned frames where `first_bin`
/// divides the window and the step.
fn first_pass(a: &Img, b: &Img, grid: &Grid, set: &Settings, fft_fallback: &mut usize) -> Vec<Peak> {
    let q = set.first_bin;
    if !(q > 1 && grid.win.is_multiple_of(q) && grid.step.is_multiple_of(q)) {
        return correlate_grid(a, b, grid, None, set.unbias);
    }
    // the binned grid: the first pass's, or with `first_refine` every
    // `first_locate_stride`-th window (it only locates the peaks that the
    // refinement measures at every window)
    let st = if set.first_refine { set.first_locate_stride.max(1) } else { 1 };
    let lg = if st == 1 { grid.clone() } else { Grid::with_step(a.w, a.h, grid.win, grid.step * st) };
    let (ox, oy) = (lg.x0 % q, lg.y0 % q);
    let (ba, bb) = rayon::join(|| bin(a, q, ox, oy), || bin(b, q, ox, oy));
    let g = Grid { win: lg.win / q, step: lg.step / q, nx: lg.nx, ny: lg.ny, x0: lg.x0 / q, y0: lg.y0 / q };
    let mut p = correlate_grid(&ba, &bb, &g, None, set.unbias);
    for pk in p.iter_mut() {
        pk.dx *= q as f64;
        pk.dy *= q as f64;
    }
    if set.first_refine {
        refine_first(a, b, grid, &lg, &p, set, fft_fallback)
    } else {
        p
    }
}

/// Integer window offsets (split between the frames) from a field rounded
/// at every window centre of `grid`, and the rounded displacements, px.
fn rounded_offsets(grid: &Grid, field: &GridField) -> (Vec<Offset>, Vec<(f64, f64)>) {
    let mut offs = Vec::with_capacity(grid.len());
    let mut int = Vec::with_capacity(grid.len());
    for j in 0..grid.ny {
        for i in 0..grid.nx {
            let (pu, pv) = field.at(grid.xc(i), grid.yc(j));
            let (ou, ov) = (pu.round() as isize, pv.round() as isize);
            offs.push(Offset::split(ou, ov));
            int.push((ou as f64, ov as f64));
        }
    }
    (offs, int)
}

/// Full-resolution refinement of the binned first pass: the binned field
/// (median-tested, outliers replaced) interpolated bilinearly from the
/// locator grid `lg` to the first pass's window centres and rounded to
/// whole pixels gives each window an integer offset (split symmetrically
/// between the frames); the first-pass windows are then correlated at full
/// resolution around that offset by the direct correlation (FFT where the
/// climb leaves its +-2 px range). The first pass's sub-pixel part comes
/// from full-resolution windows with fewer lost pairs than unshifted
/// windows (window offset, Westerweel et al. 1997).
fn refine_first(a: &Img, b: &Img, grid: &Grid, lg: &Grid, coarse: &[Peak], set: &Settings, fft_fallback: &mut usize) -> Vec<Peak> {
    let mut u: Vec<f64> = coarse.iter().map(|p| if p.ok { p.dx } else { 0.0 }).collect();
    let mut v: Vec<f64> = coarse.iter().map(|p| if p.ok { p.dy } else { 0.0 }).collect();
    let bad: Vec<bool> = coarse.iter().map(|p| !p.ok).collect();
    let flags = median_test(&u, &v, lg.nx, lg.ny, &bad, set.median_eps, set.median_threshold);
    replace_flagged(&mut u, &mut v, lg.nx, lg.ny, &flags);
    let loc = GridField { xs: lg.xs(), ys: lg.ys(), u, v };
    let (offs, int) = rounded_offsets(grid, &loc);
    // always the direct correlation (a local climb around the located peak;
    // `direct` = false concerns the later passes)
    let mut p = correlate_pass(a, b, grid, Some(&offs), true, Fit { plus: true, unbias: set.unbias }, fft_fallback);
    for (pk, (ou, ov)) in p.iter_mut().zip(int) {
        if pk.ok {
            pk.dx += ou;
            pk.dy += ov;
        }
    }
    p
}

/// A pass on frames deformed by -/+ half the predictor: the predictor at
/// each window (its base) and the residual peaks.
#[allow(clippy::too_many_arguments)]
fn deformed_pass(
    ws: &mut Workspace,
    a: &Img,
    b: &Img,
    grid: &Grid,
    pred: &GridField,
    it: Interp,
    set: &Settings,
    fft_fallback: &mut usize,
) -> (Vec<(f64, f64)>, Vec<Peak>) {
    let Workspace { coefs, da, db } = ws;
    let (ca, cb) = match coefs.iter().find(|c| c.0 == it) {
        Some((_, ca, cb)) => (ca, cb),
        None => (a, b), // kinds without a prefilter sample the frames
    };
    deform_pair(ca, cb, it, pred, da, db);
    let (xs, ys) = (grid.xs(), grid.ys());
    let mut base = Vec::with_capacity(grid.len());
    for (j, &y) in ys.iter().enumerate() {
        for (i, &x) in xs.iter().enumerate() {
            base.push(if set.window_mean_predictor { window_mean(pred, grid, i, j) } else { pred.at(x, y) });
        }
    }
    let peaks = correlate_pass(da, db, grid, None, set.direct, Fit { plus: set.direct_plus, unbias: set.unbias }, fft_fallback);
    (base, peaks)
}

/// Mean of the applied pixel field over window (i, j) (8 x 8 samples), px.
fn window_mean(f: &GridField, grid: &Grid, i: usize, j: usize) -> (f64, f64) {
    let (x0, y0) = ((grid.x0 + i * grid.step) as f64, (grid.y0 + j * grid.step) as f64);
    let m = 8usize;
    let st = grid.win as f64 / m as f64;
    let (mut su, mut sv) = (0.0, 0.0);
    for a in 0..m {
        for b in 0..m {
            let (q, r) = f.at(x0 + (a as f64 + 0.5) * st - 0.5, y0 + (b as f64 + 0.5) * st - 0.5);
            su += q;
            sv += r;
        }
    }
    (su / (m * m) as f64, sv / (m * m) as f64)
}

/// A pass with integer window offsets from the rounded predictor.
fn offset_pass(a: &Img, b: &Img, grid: &Grid, pred: &GridField, set: &Settings, fft_fallback: &mut usize) -> (Vec<(f64, f64)>, Vec<Peak>) {
    let (offs, base) = rounded_offsets(grid, pred);
    let peaks = correlate_pass(a, b, grid, Some(&offs), set.direct, Fit { plus: false, unbias: set.unbias }, fft_fallback);
    (base, peaks)
}

/// Separable [1 2 1]/4 smoothing of a grid field (edges replicated).
fn smooth121(a: &[f64], nx: usize, ny: usize) -> Vec<f64> {
    let mut t = vec![0f64; a.len()];
    for j in 0..ny {
        for i in 0..nx {
            let l = a[j * nx + i.saturating_sub(1)];
            let r = a[j * nx + (i + 1).min(nx - 1)];
            t[j * nx + i] = 0.25 * l + 0.5 * a[j * nx + i] + 0.25 * r;
        }
    }
    let mut o = vec![0f64; a.len()];
    for j in 0..ny {
        for i in 0..nx {
            let u = t[j.saturating_sub(1) * nx + i];
            let d = t[(j + 1).min(ny - 1) * nx + i];
            o[j * nx + i] = 0.25 * u + 0.5 * t[j * nx + i] + 0.25 * d;
        }
    }
    o
}

/// `spoutlab piv analyze`: a pair of frame files -> a vector table, with
/// an optional truth to score against and a JSON line of the run.
#[derive(Debug, Clone)]
pub struct FilesJob {
    pub frame_a: PathBuf,
    pub frame_b: PathBuf,
    pub out: PathBuf,
    pub settings: Settings,
    /// The `--interp-intermediate` value as given (recorded in the JSON line).
    pub interp_intermediate: String,
    /// Truth `.npy` (H, W, 2), px.
    pub truth: Option<PathBuf>,
    /// Border excluded from scoring, px (default: the final window).
    pub border: Option<f64>,
    pub threads: Option<usize>,
    /// Append a JSON line with the results here.
    pub json: Option<PathBuf>,
    /// Timed runs after a warm-up (`crate::bench::piv`); 0 = one run.
    pub repeat: usize,
    /// With the frames' scale and interval (`--px-per-m`, `--dt-s`): also
    /// the exchange files beside `out` (m/s CSV, OpenPIV text, JSON sidecar);
    /// `height_px` is taken from the frames.
    pub exchange: Option<super::exchange::PhysicalScale>,
}

/// The frames (and truth) of a [`FilesJob`], read and checked.
pub struct FilesInput {
    pub a: Img,
    pub b: Img,
    pub truth: Option<TruthField>,
}

impl FilesJob {
    /// Read the frames and the truth; check sizes and settings.
    pub fn load(&self) -> Result<FilesInput, InputError> {
        let a = read_grey(&self.frame_a)?;
        let b = read_grey(&self.frame_b)?;
        if a.w != b.w || a.h != b.h {
            return Err(InputError::new(&self.frame_b, "size", format!("{} x {} px differs from FRAME_A's {} x {} px", b.w, b.h, a.w, a.h)));
        }
        self.settings.check(a.w, a.h).map_err(|e| InputError::new(&self.frame_a, "--window/--overlap/--passes", e.to_string()))?;
        let truth = match &self.truth {
            Some(t) => {
                let f = read_npy_field(t)?;
                if f.w != a.w || f.h != a.h {
                    return Err(InputError::new(t, "shape", format!("{} x {} differs from the frames' {} x {}", f.w, f.h, a.w, a.h)));
                }
                Some(f)
            }
            None => None,
        };
        Ok(FilesInput { a, b, truth })
    }

    /// The worker pool of the job.
    pub fn pool(&self) -> Result<rayon::ThreadPool> {
        Ok(rayon::ThreadPoolBuilder::new().num_threads(crate::runtime::threads::thread_count(self.threads)).build()?)
    }

    /// One analysis of the input in `pool`.
    pub fn analyse(&self, pool: &rayon::ThreadPool, ws: &mut Workspace, input: &FilesInput) -> Result<VectorField> {
        pool.install(|| analyse_with(ws, &input.a, &input.b, &self.settings)).map_err(|e| anyhow::anyhow!("PIV analysis failed: {e}"))
    }

    /// Write the vectors, print the summary (then `timing`'s line), score
    /// against the truth and append the JSON line (with `timing`'s fields).
    pub fn report(&self, input: &FilesInput, vf: &VectorField, timing: Option<(String, serde_json::Map<String, serde_json::Value>)>) -> Result<()> {
        vf.write(&self.out)?;
        if let Some(scale) = &self.exchange {
            let dir = self.out.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(std::path::Path::new("."));
            let stem = self.out.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "vectors".into());
            let scale = super::exchange::PhysicalScale { height_px: input.a.h, ..*scale };
            super::exchange::write_pair(dir, &stem, super::exchange::PixelVectors::of(vf), &scale, None)?;
        }
        let set = &self.settings;
        let nvec = vf.x.len();
        println!(
            "{} vectors ({} x {}), {:.2}% replaced, window {} px, {} passes -> {}",
            nvec,
            vf.grid.nx,
            vf.grid.ny,
            100.0 * vf.replaced_fraction(),
            set.window,
            set.passes,
            self.out.display()
        );
        let mut rec = serde_json::json!({
            "frame_a": self.frame_a, "window": set.window, "overlap": set.overlap, "passes": set.passes,
            "interp": format!("{:?}", set.interp), "interp_intermediate": self.interp_intermediate, "direct": set.direct,
            "first_bin": set.first_bin, "fft_fallback": vf.fft_fallback, "vectors": nvec, "replaced_fraction": vf.replaced_fraction(),
        });
        if let Some((line, fields)) = timing {
            println!("{line}");
            for (k, v) in fields {
                rec[k] = v;
            }
        }
        if let Some(t) = &input.truth {
            let bd = self.border.unwrap_or(set.window as f64);
            let s = score_against_field(vf, t, bd);
            println!("{}", s.summary(bd));
            rec["score"] = serde_json::to_value(s)?;
        }
        if let Some(j) = &self.json {
            use std::io::Write;
            let mut f = std::fs::OpenOptions::new().create(true).append(true).open(j)?;
            writeln!(f, "{rec}")?;
        }
        Ok(())
    }
}

/// `spoutlab piv analyze` without `--repeat`: load, analyse once, report.
pub fn analyse_files(job: &FilesJob) -> Result<()> {
    let input = job.load()?;
    let pool = job.pool()?;
    let vf = job.analyse(&pool, &mut Workspace::default(), &input)?;
    job.report(&input, &vf, None)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smoothing_keeps_linear_fields_inside_and_constants_everywhere() {
        let (nx, ny) = (6, 4);
        let lin: Vec<f64> = (0..nx * ny).map(|k| 0.5 * (k % nx) as f64 - 0.25 * (k / nx) as f64).collect();
        let s = smooth121(&lin, nx, ny);
        for j in 1..ny - 1 {
            for i in 1..nx - 1 {
                assert!((s[j * nx + i] - lin[j * nx + i]).abs() < 1e-12);
            }
        }
        assert!(smooth121(&vec![1.5; nx * ny], nx, ny).iter().all(|x| *x == 1.5));
    }
}
