//! The analysis pipeline shared by `spoutlab ect reconstruct` and the run
//! emulator: normalise [6.4] -> reconstruct K -> eps_p via the concentration
//! model [6.3] -> residual [6.6]; IMAGE.csv; time-series mean and RMS maps
//! of eps_p (the seed's Figure 6.12) and the central-row profile (6.13);
//! tomogram PNGs.

use super::recon::{normalise, Concentration, Method, Recon, ReconError};
use super::sensor::Sensor;
use crate::io::atomic::write_atomic;
use crate::plot::{chart, heatmap, Axes, Series};
use anyhow::Result;
use faer::Mat;
use std::path::Path;

pub struct Analysis {
    /// Normalised capacitances, n_pairs x F.
    pub lam: Mat<f64>,
    /// Reconstructed K on the active pixels, n_act x F.
    pub k: Mat<f64>,
    /// eps_p images (npix each, 0 outside the circle), one per frame.
    pub eps: Vec<Vec<f64>>,
    /// Residual [6.6] per frame, %.
    pub residual: Vec<f64>,
    /// Wall time of the reconstruction (normalise + method), s.
    pub recon_s: f64,
}

pub fn analyse(
    recon: &Recon,
    sensor: &Sensor,
    frames: &[Vec<f64>],
    empty: &[f64],
    full: &[f64],
    method: Method,
    conc: Concentration,
) -> Result<Analysis, ReconError> {
    let t0 = std::time::Instant::now();
    let lam = normalise_frames(recon, frames, empty, full);
    let k = recon.reconstruct(lam.as_ref(), method, true)?;
    let recon_s = t0.elapsed().as_secs_f64();
    Ok(analysis_from(recon, sensor, lam, k, conc, recon_s))
}

/// Normalised capacitances [6.4] of the frames, n_pairs x F.
pub fn normalise_frames(recon: &Recon, frames: &[Vec<f64>], empty: &[f64], full: &[f64]) -> Mat<f64> {
    let np = recon.n_pairs;
    let mut lam = Mat::<f64>::zeros(np, frames.len());
    for (j, c) in frames.iter().enumerate() {
        let l = normalise(c, empty, full);
        for m in 0..np {
            lam[(m, j)] = l[m];
        }
    }
    lam
}

/// eps_p images and residuals [6.6] of reconstructed K.
pub fn analysis_from(recon: &Recon, sensor: &Sensor, lam: Mat<f64>, k: Mat<f64>, conc: Concentration, recon_s: f64) -> Analysis {
    let f = lam.ncols();
    let residual = recon.residual(lam.as_ref(), k.as_ref());
    let eps = (0..f)
        .map(|j| {
            let mut img = vec![0.0; recon.npix];
            for (a, &p) in recon.active.iter().enumerate() {
                img[p] = conc.eps_p(k[(a, j)], sensor);
            }
            img
        })
        .collect();
    Analysis { lam, k, eps, residual, recon_s }
}

/// IMAGE.csv: label,row,col,eps_p,k_norm for the active pixels.
pub fn write_image_csv(path: &Path, n: usize, recon: &Recon, labels: &[String], an: &Analysis) -> Result<()> {
    let mut s = String::with_capacity(labels.len() * recon.active.len() * 40 + 64);
    s.push_str("label,row,col,eps_p,k_norm\n");
    for (j, l) in labels.iter().enumerate() {
        for (a, &p) in recon.active.iter().enumerate() {
            s.push_str(&format!("{l},{},{},{:.6},{:.6}\n", p / n, p % n, an.eps[j][p], an.k[(a, j)]));
        }
    }
    write_atomic(path, s.as_bytes())
}

/// Pixel-wise time mean and RMS fluctuation (standard deviation) of images.
pub fn mean_rms(images: &[Vec<f64>]) -> (Vec<f64>, Vec<f64>) {
    let n = images.first().map(|v| v.len()).unwrap_or(0);
    let f = images.len().max(1) as f64;
    let mut mean = vec![0.0; n];
    for im in images {
        for (m, v) in mean.iter_mut().zip(im) {
            *m += v / f;
        }
    }
    let mut rms = vec![0.0; n];
    for im in images {
        for ((r, v), m) in rms.iter_mut().zip(im).zip(&mean) {
            *r += (v - m).powi(2) / f;
        }
    }
    for r in rms.iter_mut() {
        *r = r.sqrt();
    }
    (mean, rms)
}

/// Central-row profile through y = 0: mean of the two middle rows (even n)
/// or the middle row; (x in m, value) for active pixels.
pub fn central_profile(img: &[f64], n: usize, r: f64, active: &[bool]) -> Vec<(f64, f64)> {
    let rows: Vec<usize> = if n % 2 == 0 { vec![n / 2 - 1, n / 2] } else { vec![n / 2] };
    (0..n)
        .filter(|&c| rows.iter().all(|&row| active[row * n + c]))
        .map(|c| {
            let x = -r + (c as f64 + 0.5) * 2.0 * r / n as f64;
            (x, rows.iter().map(|&row| img[row * n + c]).sum::<f64>() / rows.len() as f64)
        })
        .collect()
}

/// Colour map of an eps_p image (inactive pixels grey), axes in mm.
pub fn plot_map(path: &Path, title: &str, img: &[f64], n: usize, r: f64, active: &[bool], vmax: f64) -> Result<()> {
    let vals: Vec<f64> = img.iter().zip(active).map(|(v, a)| if *a { *v } else { f64::NAN }).collect();
    let rm = r * 1e3;
    heatmap(path, title, "x (mm)", "y (mm)", &vals, n, n, (-rm, rm), (-rm, rm), 0.0, vmax)
}

/// Write mean/RMS maps (CSV + PNG) and the central-row profiles of a
/// measured and (optionally) a true image series. Returns (mean, rms) of the
/// measured series.
#[allow(clippy::too_many_arguments)]
pub fn write_series(
    dir: &Path,
    plots: &Path,
    tag: &str,
    n: usize,
    r: f64,
    active: &[bool],
    meas: &[Vec<f64>],
    truth: Option<&[Vec<f64>]>,
    vmax: f64,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let (mm, mr) = mean_rms(meas);
    let tr = truth.map(mean_rms);
    let mut csv = String::from("row,col,x_mm,y_mm,eps_p_mean,eps_p_rms");
    if tr.is_some() {
        csv.push_str(",true_eps_p_mean,true_eps_p_rms");
    }
    csv.push('\n');
    for p in 0..n * n {
        if !active[p] {
            continue;
        }
        let (row, col) = (p / n, p % n);
        let x = (-r + (col as f64 + 0.5) * 2.0 * r / n as f64) * 1e3;
        let y = (-r + (row as f64 + 0.5) * 2.0 * r / n as f64) * 1e3;
        csv.push_str(&format!("{row},{col},{x:.3},{y:.3},{:.6},{:.6}", mm[p], mr[p]));
        if let Some((tm, trr)) = &tr {
            csv.push_str(&format!(",{:.6},{:.6}", tm[p], trr[p]));
        }
        csv.push('\n');
    }
    write_atomic(&dir.join(format!("{tag}_maps.csv")), csv.as_bytes())?;
    let rmax = mr.iter().cloned().fold(0.0, f64::max).max(1e-3);
    plot_map(&plots.join(format!("ect_{tag}_mean.png")), &format!("ECT {tag}: time-mean eps_p"), &mm, n, r, active, vmax)?;
    plot_map(&plots.join(format!("ect_{tag}_rms.png")), &format!("ECT {tag}: RMS of eps_p"), &mr, n, r, active, rmax)?;
    let pm = central_profile(&mm, n, r, active);
    let pr = central_profile(&mr, n, r, active);
    let mut prof = String::from("x_mm,eps_p_mean,eps_p_rms");
    if tr.is_some() {
        prof.push_str(",true_eps_p_mean,true_eps_p_rms");
    }
    prof.push('\n');
    let (ptm, ptr) = match &tr {
        Some((tm, trr)) => {
            plot_map(&plots.join(format!("ect_{tag}_true_mean.png")), &format!("ECT {tag}: true time-mean eps_p"), tm, n, r, active, vmax)?;
            plot_map(&plots.join(format!("ect_{tag}_true_rms.png")), &format!("ECT {tag}: true RMS of eps_p"), trr, n, r, active, rmax)?;
            (central_profile(tm, n, r, active), central_profile(trr, n, r, active))
        }
        None => (vec![], vec![]),
    };
    for (k, (x, v)) in pm.iter().enumerate() {
        prof.push_str(&format!("{:.3},{:.6},{:.6}", x * 1e3, v, pr[k].1));
        if !ptm.is_empty() {
            prof.push_str(&format!(",{:.6},{:.6}", ptm[k].1, ptr[k].1));
        }
        prof.push('\n');
    }
    write_atomic(&dir.join(format!("{tag}_profile.csv")), prof.as_bytes())?;
    let mm_pts = |v: &[(f64, f64)]| v.iter().map(|(x, y)| (x * 1e3, *y)).collect::<Vec<_>>();
    let mut series = vec![Series::line("mean (ECT)", mm_pts(&pm)), Series::line("RMS (ECT)", mm_pts(&pr))];
    if !ptm.is_empty() {
        series.push(Series::markers("mean (truth)", mm_pts(&ptm)));
        series.push(Series::markers("RMS (truth)", mm_pts(&ptr)));
    }
    chart(&plots.join(format!("ect_{tag}_profile.png")), &format!("ECT {tag}: central-row profile of eps_p"), "x (mm)", "eps_p", &series, Axes::default())?;
    Ok((mm, mr))
}
