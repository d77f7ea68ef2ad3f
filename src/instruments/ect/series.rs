//! Image series outputs (docs/ect.md, "Outputs of a run"): IMAGE.csv and the other
//! per-pixel tables, the pixel-wise time mean and RMS fluctuation (standard
//! deviation) maps of eps_p, the central-row profile through y = 0, and
//! colour maps of single images (tomograms).

use super::analyse::Analysis;
use super::recon::Recon;
use crate::io::bulk::Format;
use crate::io::images::{self, Field, StackGeometry};
use crate::io::table::TableWriter;
use crate::io::text;
use crate::plot::{chart, heatmap, Axes, Series};
use anyhow::Result;
use std::path::Path;

/// Frames per block of [`write_pixel_table`] (about 0.8 MB of text at 812
/// pixels a frame).
const FRAMES_PER_BLOCK: usize = 24;

/// A table with one line per frame and pixel, `label,row,col,NAME...`, the
/// values with 6 decimals (IMAGE.csv layout). `values(frame, a, p, out)`
/// fills the values of active pixel number `a` (pixel index `p` of the
/// n x n grid) of frame `frame`. Blocks of frames are formatted in parallel
/// ([`crate::io::text`]: the bytes of `{:.6}`, the label quoted as the
/// `csv` crate quotes it) and written in order.
pub fn write_pixel_table(
    path: &Path,
    names: &[&str],
    n: usize,
    labels: &[String],
    pixels: &[usize],
    values: impl Fn(usize, usize, usize, &mut [f64]) + Sync,
) -> Result<()> {
    let mut head = Vec::new();
    for (k, name) in ["label", "row", "col"].iter().chain(names).enumerate() {
        if k > 0 {
            head.push(b',');
        }
        head.extend(text::csv_field(name));
    }
    head.push(b'\n');
    let quoted: Vec<Vec<u8>> = labels.iter().map(|l| text::csv_field(l)).collect();
    let rowcol: Vec<Vec<u8>> = pixels
        .iter()
        .map(|&p| {
            let mut b = vec![b','];
            text::push_uint(&mut b, (p / n) as u64);
            b.push(b',');
            text::push_uint(&mut b, (p % n) as u64);
            b
        })
        .collect();
    let blocks = labels.len().div_ceil(FRAMES_PER_BLOCK);
    text::write_blocks(path, &head, blocks, |k, buf| {
        let mut v = vec![0.0; names.len()];
        for j in k * FRAMES_PER_BLOCK..((k + 1) * FRAMES_PER_BLOCK).min(labels.len()) {
            for (a, &p) in pixels.iter().enumerate() {
                values(j, a, p, &mut v);
                buf.extend_from_slice(&quoted[j]);
                buf.extend_from_slice(&rowcol[a]);
                for x in &v {
                    buf.push(b',');
                    text::push_fixed(buf, *x, 6);
                }
                buf.push(b'\n');
            }
        }
    })
}

/// IMAGE.csv: label,row,col,eps_p,k_norm for the active pixels.
pub fn write_image_csv(path: &Path, n: usize, recon: &Recon, labels: &[String], an: &Analysis) -> Result<()> {
    write_pixel_table(path, &["eps_p", "k_norm"], n, labels, &recon.active, |j, a, p, v| {
        v[0] = an.eps[j][p];
        v[1] = an.k[(a, j)];
    })
}

/// The images of a reconstruction in the format `path`'s extension names
/// ([`crate::io::bulk::Format`]): IMAGE.csv, IMAGE.npy (eps_p, with
/// IMAGE_k_norm.npy and IMAGE_labels.csv) or IMAGE.h5 (docs/interface.md,
/// "IMAGE.npy, IMAGE.h5").
pub fn write_image(path: &Path, g: ImageGeometry, recon: &Recon, labels: &[String], an: &Analysis) -> Result<()> {
    let format = Format::of(path);
    if format == Format::Csv {
        return write_image_csv(path, g.n, recon, labels, an);
    }
    // K is stored per active pixel: its row of each pixel index.
    let mut row_of = vec![usize::MAX; g.n * g.n];
    for (a, &p) in recon.active.iter().enumerate() {
        row_of[p] = a;
    }
    let h = 2.0 * g.r / g.n as f64;
    let sg = StackGeometry { n: g.n, pixel_size_m: h, origin_m: [-g.r, -g.r], active: g.active };
    let eps = |j: usize, p: usize| an.eps[j][p];
    let k = |j: usize, p: usize| an.k[(row_of[p], j)];
    let fields = [Field { name: "eps_p", units: "1 (solids volume fraction)", value: &eps }, Field { name: "k_norm", units: "1 (0 empty, 1 full)", value: &k }];
    match format {
        Format::Npy => images::write_npy(path, labels, sg, &fields),
        _ => images::write_h5(
            path,
            labels,
            sg,
            &fields,
            &[("inner_radius_m", g.r)],
            "ECT image series (spoutlab ect reconstruct): eps_p solids volume fraction, k_norm normalised permittivity",
        ),
    }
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
    let rows: Vec<usize> = if n.is_multiple_of(2) { vec![n / 2 - 1, n / 2] } else { vec![n / 2] };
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

/// The image geometry of a series: n x n pixels over [-R, R]^2 (R in m) and
/// the active (in-circle) pixels.
#[derive(Clone, Copy)]
pub struct ImageGeometry<'a> {
    pub n: usize,
    pub r: f64,
    pub active: &'a [bool],
}

impl ImageGeometry<'_> {
    /// Centre of pixel (row, col), mm.
    fn centre_mm(&self, row: usize, col: usize) -> (f64, f64) {
        let (n, r) = (self.n as f64, self.r);
        ((-r + (col as f64 + 0.5) * 2.0 * r / n) * 1e3, (-r + (row as f64 + 0.5) * 2.0 * r / n) * 1e3)
    }
}

/// `{tag}_maps.csv`: row,col,x_mm,y_mm,eps_p_mean,eps_p_rms[,true_...] per
/// active pixel.
fn write_maps_csv(path: &Path, g: ImageGeometry, (mm, mr): (&[f64], &[f64]), truth: Option<(&[f64], &[f64])>) -> Result<()> {
    let mut w = TableWriter::create(path)?;
    let mut header = vec!["row", "col", "x_mm", "y_mm", "eps_p_mean", "eps_p_rms"];
    if truth.is_some() {
        header.extend(["true_eps_p_mean", "true_eps_p_rms"]);
    }
    w.header(&header)?;
    for p in (0..g.n * g.n).filter(|&p| g.active[p]) {
        let (row, col) = (p / g.n, p % g.n);
        let (x, y) = g.centre_mm(row, col);
        let mut f = vec![row.to_string(), col.to_string(), format!("{x:.3}"), format!("{y:.3}"), format!("{:.6}", mm[p]), format!("{:.6}", mr[p])];
        if let Some((tm, tr)) = truth {
            f.extend([format!("{:.6}", tm[p]), format!("{:.6}", tr[p])]);
        }
        w.fields(&f)?;
    }
    w.finish()
}

/// A central-row profile: (x in m, value) per column.
type Profile<'a> = &'a [(f64, f64)];

/// `{tag}_profile.csv`: x_mm,eps_p_mean,eps_p_rms[,true_...] along the
/// central row.
fn write_profile_csv(path: &Path, (pm, pr): (Profile, Profile), truth: Option<(Profile, Profile)>) -> Result<()> {
    let mut w = TableWriter::create(path)?;
    let mut header = vec!["x_mm", "eps_p_mean", "eps_p_rms"];
    if truth.is_some() {
        header.extend(["true_eps_p_mean", "true_eps_p_rms"]);
    }
    w.header(&header)?;
    for (k, (x, v)) in pm.iter().enumerate() {
        let mut f = vec![format!("{:.3}", x * 1e3), format!("{v:.6}"), format!("{:.6}", pr[k].1)];
        if let Some((ptm, ptr)) = truth {
            f.extend([format!("{:.6}", ptm[k].1), format!("{:.6}", ptr[k].1)]);
        }
        w.fields(&f)?;
    }
    w.finish()
}

/// Write mean/RMS maps (CSV + PNG) and the central-row profiles of a
/// measured and (optionally) a true image series: `dir/{tag}_maps.csv`,
/// `dir/{tag}_profile.csv`, `plots/ect_{tag}_{mean,rms,true_mean,true_rms,profile}.png`.
/// `vmax`: top of the eps_p colour scale.
pub fn write_series(dir: &Path, plots: &Path, tag: &str, g: ImageGeometry, meas: &[Vec<f64>], truth: Option<&[Vec<f64>]>, vmax: f64) -> Result<()> {
    let (n, r, active) = (g.n, g.r, g.active);
    let (mm, mr) = mean_rms(meas);
    let tr = truth.map(mean_rms);
    write_maps_csv(&dir.join(format!("{tag}_maps.csv")), g, (&mm, &mr), tr.as_ref().map(|(a, b)| (a.as_slice(), b.as_slice())))?;
    let rmax = mr.iter().cloned().fold(0.0, f64::max).max(1e-3);
    plot_map(&plots.join(format!("ect_{tag}_mean.png")), &format!("ECT {tag}: time-mean eps_p"), &mm, n, r, active, vmax)?;
    plot_map(&plots.join(format!("ect_{tag}_rms.png")), &format!("ECT {tag}: RMS of eps_p"), &mr, n, r, active, rmax)?;
    let pm = central_profile(&mm, n, r, active);
    let pr = central_profile(&mr, n, r, active);
    let (ptm, ptr) = match &tr {
        Some((tm, trr)) => {
            plot_map(&plots.join(format!("ect_{tag}_true_mean.png")), &format!("ECT {tag}: true time-mean eps_p"), tm, n, r, active, vmax)?;
            plot_map(&plots.join(format!("ect_{tag}_true_rms.png")), &format!("ECT {tag}: true RMS of eps_p"), trr, n, r, active, rmax)?;
            (central_profile(tm, n, r, active), central_profile(trr, n, r, active))
        }
        None => (vec![], vec![]),
    };
    let truth_profile = if ptm.is_empty() { None } else { Some((ptm.as_slice(), ptr.as_slice())) };
    write_profile_csv(&dir.join(format!("{tag}_profile.csv")), (&pm, &pr), truth_profile)?;
    let mm_pts = |v: &[(f64, f64)]| v.iter().map(|(x, y)| (x * 1e3, *y)).collect::<Vec<_>>();
    let mut series = vec![Series::line("mean (ECT)", mm_pts(&pm)), Series::line("RMS (ECT)", mm_pts(&pr))];
    if !ptm.is_empty() {
        series.push(Series::markers("mean (truth)", mm_pts(&ptm)));
        series.push(Series::markers("RMS (truth)", mm_pts(&ptr)));
    }
    chart(&plots.join(format!("ect_{tag}_profile.png")), &format!("ECT {tag}: central-row profile of eps_p"), "x (mm)", "eps_p", &series, Axes::default())?;
    Ok(())
}
