//! Ground truth per interrogation area (IA) of an emulated frame pair
//! (docs/piv.md, "Ground truth"), px per pair in image axes:
//! (a) "visible" displacement: the mean displacement A -> B of the beads
//!     visible in the IA, weighted by the pixels they cover (frame A's
//!     visible pixels and frame B's, pooled), px in image axes;
//! (b) "bulk" displacement: the mean displacement of all beads whose
//!     mid-pair projected centre lies in the IA's column (any depth);
//! plus the true depth-averaged eps_3D (chord length through all beads /
//! depth, both frames) and, as a diagnostic, the pixel-weighted RMS
//! spread of the visible beads' displacements about (a) (px): where it is
//! large the IA holds beads moving differently (shear, collisions), its
//! correlation peak is split and no single displacement describes it.
//!
//! The rendered bead images are rotation-invariant blobs, so the image of
//! a bead moves with its centre: (a) is the exact mean image motion of the
//! IA's visible pixels.

use super::camera::CameraDef;
use super::emulate::{Bead, Rendered};
use super::grid::Grid;
use std::collections::HashMap;

/// Per-IA truth, in the grid's row-major order (NaN where no bead).
pub struct IaTruth {
    pub vis: Vec<[f64; 2]>,
    pub bulk: Vec<[f64; 2]>,
    pub eps_true: Vec<f64>,
    /// Pixel-weighted RMS of |d - vis| over the visible pixels, px.
    pub vis_spread: Vec<f64>,
    /// Visible bead pixels / (2 n^2) (both frames).
    pub coverage: Vec<f64>,
    /// Diagnostic variants of (a), weighted per visible pixel by the
    /// rendered (noise-free) intensity I ("iw") and by the image gradient
    /// energy |grad I|^2 (central differences, "gw"): a correlation peak
    /// weights the beads of an IA roughly by their gradient energy, so
    /// where the visible beads move differently PIV follows "gw" rather
    /// than the pixel-weighted (a). px, NaN where no bead.
    pub vis_iw: Vec<[f64; 2]>,
    pub vis_gw: Vec<[f64; 2]>,
}

/// |grad I|^2 per pixel (central differences, one-sided at the border).
fn grad_energy(img: &super::image::Img) -> Vec<f32> {
    let (w, h) = (img.w, img.h);
    let d = &img.data;
    let mut g = vec![0f32; w * h];
    for r in 0..h {
        for c in 0..w {
            let (cl, cr) = (c.saturating_sub(1), (c + 1).min(w - 1));
            let (ru, rd) = (r.saturating_sub(1), (r + 1).min(h - 1));
            let gx = (d[r * w + cr] - d[r * w + cl]) / (cr - cl).max(1) as f32;
            let gy = (d[rd * w + c] - d[ru * w + c]) / (rd - ru).max(1) as f32;
            g[r * w + c] = gx * gx + gy * gy;
        }
    }
    g
}

/// One frame's bead set: beads (SI) and their particle ids.
pub struct Frame<'a> {
    pub beads: &'a [Bead],
    pub ids: &'a [u32],
    pub rendered: &'a Rendered,
}

/// Mean of a per-pixel quantity over the IA (x0, y0, n) (row-major, width w).
pub fn ia_mean(vals: &[f32], w: usize, x0: usize, y0: usize, n: usize) -> f64 {
    let mut s = 0f64;
    for r in y0..y0 + n {
        s += vals[r * w + x0..r * w + x0 + n].iter().map(|v| *v as f64).sum::<f64>();
    }
    s / (n * n) as f64
}

/// Displacement A -> B of each bead of A (px, image axes: x right, y
/// down), None when the bead is not in B.
pub fn displacements(cam: &CameraDef, a: &Frame, b: &Frame) -> Vec<Option<[f64; 2]>> {
    let m = cam.magnification_px_per_m;
    let bidx: HashMap<u32, usize> = b.ids.iter().enumerate().map(|(i, id)| (*id, i)).collect();
    a.beads
        .iter()
        .enumerate()
        .map(|(i, ba)| {
            bidx.get(&a.ids[i]).map(|&j| {
                let bb = &b.beads[j];
                [(bb.x - ba.x) * m, -(bb.z - ba.z) * m]
            })
        })
        .collect()
}

/// Truth of every IA of `g` (the final PIV grid) for the pair (a, b);
/// `depth_m` is the bed depth D (eps_3D = chord / D).
pub fn ia_truth(cam: &CameraDef, g: &Grid, a: &Frame, b: &Frame, depth_m: f64) -> IaTruth {
    let w = cam.width_px;
    let n = g.win;
    let disp_a = displacements(cam, a, b);
    let aidx: HashMap<u32, usize> = a.ids.iter().enumerate().map(|(i, id)| (*id, i)).collect();
    // displacement of the bead visible at each pixel of A and of B
    let pix_disp = |r: &Rendered, from_b: bool| -> Vec<Option<[f64; 2]>> {
        r.visible
            .iter()
            .map(|&vi| {
                if vi == u32::MAX {
                    return None;
                }
                let ai = if from_b { *aidx.get(&b.ids[vi as usize])? } else { vi as usize };
                disp_a[ai]
            })
            .collect()
    };
    let (pa, pb) = (pix_disp(a.rendered, false), pix_disp(b.rendered, true));
    let (ga, gb) = (grad_energy(&a.rendered.img), grad_energy(&b.rendered.img));
    let (ia, ib) = (&a.rendered.img.data, &b.rendered.img.data);
    // bulk: beads by mid-pair projected centre
    let mut cells: HashMap<(usize, usize), Vec<[f64; 2]>> = HashMap::new();
    for (i, ba) in a.beads.iter().enumerate() {
        if let Some(d) = disp_a[i] {
            let (px, py) = cam.project(ba.x, ba.z);
            let (mx, my) = (px + 0.5 * d[0], py + 0.5 * d[1]);
            for j in 0..g.ny {
                let y0 = (g.y0 + j * g.step) as f64 - 0.5;
                if my < y0 || my >= y0 + n as f64 {
                    continue;
                }
                for ii in 0..g.nx {
                    let x0 = (g.x0 + ii * g.step) as f64 - 0.5;
                    if mx >= x0 && mx < x0 + n as f64 {
                        cells.entry((ii, j)).or_default().push(d);
                    }
                }
            }
        }
    }
    let cap = g.nx * g.ny;
    let mut t = IaTruth {
        vis: Vec::with_capacity(cap),
        bulk: Vec::with_capacity(cap),
        eps_true: Vec::with_capacity(cap),
        vis_spread: Vec::with_capacity(cap),
        coverage: Vec::with_capacity(cap),
        vis_iw: Vec::with_capacity(cap),
        vis_gw: Vec::with_capacity(cap),
    };
    for j in 0..g.ny {
        for ii in 0..g.nx {
            let (x0, y0) = (g.x0 + ii * g.step, g.y0 + j * g.step);
            let (mut su, mut sv, mut sw) = (0.0, 0.0, 0.0);
            let (mut suu, mut svv) = (0.0, 0.0);
            let mut si = [0.0f64; 3];
            let mut sg = [0.0f64; 3];
            for r in y0..y0 + n {
                for c in x0..x0 + n {
                    let o = r * w + c;
                    for (d, iv, gv) in [(pa[o], ia[o], ga[o]), (pb[o], ib[o], gb[o])] {
                        if let Some(d) = d {
                            su += d[0];
                            sv += d[1];
                            suu += d[0] * d[0];
                            svv += d[1] * d[1];
                            sw += 1.0;
                            let (iv, gv) = (iv as f64, gv as f64);
                            si = [si[0] + iv * d[0], si[1] + iv * d[1], si[2] + iv];
                            sg = [sg[0] + gv * d[0], sg[1] + gv * d[1], sg[2] + gv];
                        }
                    }
                }
            }
            let wmean = |s: [f64; 3]| if s[2] > 0.0 { [s[0] / s[2], s[1] / s[2]] } else { [f64::NAN, f64::NAN] };
            t.vis_iw.push(wmean(si));
            t.vis_gw.push(wmean(sg));
            if sw > 0.0 {
                let (mu, mv) = (su / sw, sv / sw);
                t.vis.push([mu, mv]);
                t.vis_spread.push(((suu / sw - mu * mu) + (svv / sw - mv * mv)).max(0.0).sqrt());
            } else {
                t.vis.push([f64::NAN, f64::NAN]);
                t.vis_spread.push(f64::NAN);
            }
            t.coverage.push(sw / (2 * n * n) as f64);
            let bl = cells.get(&(ii, j)).map(|v| {
                let s = v.iter().fold([0.0, 0.0], |acc, d| [acc[0] + d[0], acc[1] + d[1]]);
                [s[0] / v.len() as f64, s[1] / v.len() as f64]
            });
            t.bulk.push(bl.unwrap_or([f64::NAN, f64::NAN]));
            t.eps_true.push(0.5 * (ia_mean(&a.rendered.chord_m, w, x0, y0, n) + ia_mean(&b.rendered.chord_m, w, x0, y0, n)) / depth_m);
        }
    }
    t
}

/// The bed the IAs of `g` cover in one frame: the mass of the beads whose
/// projected centres lie in the covered region (kg) and the region's
/// volume (m^3; frame area / M^2 times the depth D, m), the "weighed" bed
/// of the DIA bed-mass check [3.4]-[3.5].
pub fn covered_bed(cam: &CameraDef, g: &Grid, beads: &[Bead], mass: &[f64], depth_m: f64) -> (f64, f64) {
    let m = cam.magnification_px_per_m;
    let n = g.win;
    let (cx0, cy0) = (g.x0 as f64 - 0.5, g.y0 as f64 - 0.5);
    let (cx1, cy1) = (cx0 + ((g.nx - 1) * g.step + n) as f64, cy0 + ((g.ny - 1) * g.step + n) as f64);
    let mut m_real = 0.0;
    for (i, b) in beads.iter().enumerate() {
        let (px, py) = cam.project(b.x, b.z);
        if px >= cx0 && px < cx1 && py >= cy0 && py < cy1 {
            m_real += mass[i];
        }
    }
    (m_real, (cx1 - cx0) / m * (cy1 - cy0) / m * depth_m)
}
