//! Low-signal interrogation windows (docs/piv.md, "Analysis"): the
//! validation step before the median test.
//!
//! A window whose grey-level standard deviation in frame A or in frame B
//! is below a threshold holds no particle image, only camera noise (the
//! black freeboard, gaps between the beads of a dilute region): its
//! correlation peak is noise, its vector random (|error| ~ 10 px on the
//! emulated quickstart frames), and, left in place, it passes the
//! normalised median test among equally random neighbours and is smoothed
//! into the predictor of the neighbouring bead windows. Flagged windows
//! are treated like empty ones: excluded from the neighbours of the median
//! test and replaced from valid neighbours (`validate.rs`).
//!
//! The threshold is a multiple of the camera's noise standard deviation
//! (the emulator derives it from its camera model; an experimentalist
//! reads it off a dark frame): 0 switches the test off.

use super::grid::Grid;
use super::image::Img;
use rayon::prelude::*;

/// Population standard deviation of the window at (x0, y0), size n.
fn window_std(im: &Img, x0: usize, y0: usize, n: usize) -> f64 {
    let (mut s1, mut s2) = (0f64, 0f64);
    for r in y0..y0 + n {
        for &q in &im.data[r * im.w + x0..r * im.w + x0 + n] {
            let q = q as f64;
            s1 += q;
            s2 += q * q;
        }
    }
    let nn = (n * n) as f64;
    (s2 / nn - (s1 / nn) * (s1 / nn)).max(0.0).sqrt()
}

/// Flags (row-major over `g`) of the windows whose standard deviation in
/// `a` or `b` is below `min_std` (grey levels). Deterministic for any
/// thread count (per-window values, no reduction across windows).
pub fn low_signal(a: &Img, b: &Img, g: &Grid, min_std: f64) -> Vec<bool> {
    if min_std.is_nan() || min_std <= 0.0 {
        return vec![false; g.nx * g.ny];
    }
    (0..g.nx * g.ny)
        .into_par_iter()
        .map(|k| {
            let (x0, y0) = g.origin(k);
            window_std(a, x0, y0, g.win) < min_std || window_std(b, x0, y0, g.win) < min_std
        })
        .collect()
}
