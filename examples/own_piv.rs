//! Validate your own PIV algorithm against a known truth, twice: offline on
//! a synthetic image pair with a known displacement field, and inside a run,
//! on the frame pairs the emulated camera records of a settling bed, scored
//! like the built-in analysis (`docs/api.md`).
//!
//!     cargo run --release --example own_piv [-- OUT_DIR]
//!
//! The algorithm is a single-pass direct cross-correlation of 32 px windows
//! (16 px apart, shifts up to 8 px) with a three-point Gaussian sub-pixel
//! fit: what a first PIV code looks like, without window deformation or
//! outlier replacement.

use anyhow::Result;
use spoutlab::prelude::*;

const WIN: usize = 32;
const STEP: usize = 16;
const SEARCH: i64 = 8;

/// Zero-mean correlation of the window at (x0, y0) of `a` with `b` shifted by (dx, dy).
fn correlation(a: &Img, b: &Img, (x0, y0): (usize, usize), (dx, dy): (i64, i64), means: (f64, f64)) -> f64 {
    let mut c = 0.0;
    for y in y0..y0 + WIN {
        for x in x0..x0 + WIN {
            let (xb, yb) = (x as i64 + dx, y as i64 + dy);
            if xb < 0 || yb < 0 || xb >= b.w as i64 || yb >= b.h as i64 {
                continue;
            }
            let va = a.data[y * a.w + x] as f64 - means.0;
            let vb = b.data[yb as usize * b.w + xb as usize] as f64 - means.1;
            c += va * vb;
        }
    }
    c
}

fn window_mean(img: &Img, (x0, y0): (usize, usize)) -> f64 {
    (y0..y0 + WIN).flat_map(|y| (x0..x0 + WIN).map(move |x| img.data[y * img.w + x] as f64)).sum::<f64>() / (WIN * WIN) as f64
}

/// Sub-pixel offset of a peak from its two neighbours (Gaussian fit).
fn gauss3(lo: f64, mid: f64, hi: f64) -> f64 {
    let (l, m, h) = (lo.max(1e-12).ln(), mid.max(1e-12).ln(), hi.max(1e-12).ln());
    let den = 2.0 * (l - 2.0 * m + h);
    if den.abs() > 1e-12 {
        (l - h) / den
    } else {
        0.0
    }
}

/// One window's displacement, or None when the peak is at the search edge.
fn window_displacement(a: &Img, b: &Img, origin: (usize, usize)) -> Option<(f64, f64)> {
    let means = (window_mean(a, origin), window_mean(b, origin));
    let n = (2 * SEARCH + 1) as usize;
    let c: Vec<f64> = (-SEARCH..=SEARCH).flat_map(|dy| (-SEARCH..=SEARCH).map(move |dx| (dx, dy))).map(|s| correlation(a, b, origin, s, means)).collect();
    let k = (0..c.len()).max_by(|&i, &j| c[i].total_cmp(&c[j]))?;
    let (i, j) = (k % n, k / n);
    if i == 0 || j == 0 || i == n - 1 || j == n - 1 || c[k] <= 0.0 {
        return None;
    }
    let sx = gauss3(c[k - 1], c[k], c[k + 1]);
    let sy = gauss3(c[k - n], c[k], c[k + n]);
    Some((i as f64 - SEARCH as f64 + sx, j as f64 - SEARCH as f64 + sy))
}

/// The algorithm under test: a pair of frames in, a vector field out.
fn my_piv(a: &Img, b: &Img) -> Result<VectorField> {
    let grid = PivGrid::with_step(a.w, a.h, WIN, STEP);
    let (mut u, mut v, mut valid) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..grid.len() {
        let d = window_displacement(a, b, grid.origin(k));
        u.push(d.map_or(0.0, |d| d.0));
        v.push(d.map_or(0.0, |d| d.1));
        valid.push(d.is_some());
    }
    vectors_on_grid(grid, u, v, valid)
}

fn main() -> Result<()> {
    let out = std::env::args().nth(1).map(std::path::PathBuf::from).unwrap_or_else(|| std::env::temp_dir().join("spoutlab_example_own_piv"));

    // 1. Offline: a Lamb-Oseen vortex of known displacements.
    let p = PivSynthParams { width: 384, height: 256, field: PivField::Lamb { rc: 40.0, vmax: 4.3, dx: 1.37, dy: -0.62 }, seed: 7, ..Default::default() };
    let pair = piv_synth_pair(&p);
    let truth = TruthField { w: p.width, h: p.height, uv: piv_synth_truth(&p) };
    let mine = piv_score_against_field(&my_piv(&pair.a, &pair.b)?, &truth, 8.0);
    let ours = piv_score_against_field(&piv_analyse(&pair.a, &pair.b, &PivSettings::default())?, &truth, 8.0);
    println!("synthetic vortex   RMS error: yours {:.3} px, spoutlab's {:.3} px", mine.rms_total, ours.rms_total);

    // 2. In a run: the camera's frames of a settling bed, the truth from the beads.
    let mut analyses = Analyses::new();
    analyses.add::<Piv>(Named("direct_correlation", |raw: &PivPair| my_piv(raw.a, raw.b)))?;
    let opts = RunOptions {
        case_path: concat!(env!("CARGO_MANIFEST_DIR"), "/cases/piv_settling.toml").into(),
        out: Some(out.join("run")),
        until: Some(0.11),
        force: true,
        quiet: true,
        ..Default::default()
    };
    let result = run_with(&opts, &mut analyses)?;
    let piv = &result.report.instruments["piv"];
    let yours = &piv.analyses["direct_correlation"];
    for key in ["piv_rms_px", "piv_rms_m_s", "piv_valid_fraction"] {
        println!("settling bed {key:20} yours {:.4}, spoutlab's {:.4}", yours[key].as_f64().unwrap_or(f64::NAN), piv.metrics[key].as_f64().unwrap_or(f64::NAN));
    }
    Ok(())
}
