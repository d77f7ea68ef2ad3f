//! The camera emulator (docs/piv.md, "Camera emulator"): particle snapshots
//! of the simulated truth -> the grey frames a camera records. Knows
//! nothing of the analysis.
//!
//! Each bead is a Gaussian blob over its projected disc (e^-2 at the rim,
//! i.e. e^-2 diameter = projected diameter) with peak intensity falling
//! linearly with depth: I0 = FS [f - (f - b f) (y - r) / (D - 2r)], f the
//! front brightness, b the back/front ratio, FS the full scale, D the bed
//! depth (m). Opaque beads: per pixel the bead whose surface is nearest the
//! front wall wins (exact sphere surface depth y - sqrt(r^2 - rho^2)); "max"
//! mode keeps the brightest instead. Black back wall (background level
//! only). Then illumination, shot and read noise, rounding and saturation
//! ([`expose`]).

use super::camera::CameraDef;
use super::image::Img;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;

/// A bead to render (SI units, depth y from the front wall).
#[derive(Debug, Clone, Copy)]
pub struct Bead {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub r: f64,
    pub vel: [f64; 3],
    /// Index into the caller's particle list.
    pub index: u32,
    /// Brightness relative to a dry bead (1; a wet bead is darker, see
    /// [`wet_shade`]).
    pub shade: f64,
}

/// Relative brightness exp(-k X_w) of a bead of moisture content `x_w`
/// (kg/kg) for a camera darkening coefficient `k` (docs/piv.md, "Wet
/// beads"); 1 for a dry bead or k = 0.
pub fn wet_shade(k: f64, x_w: f64) -> f64 {
    if k > 0.0 && x_w > 0.0 {
        (-k * x_w).exp()
    } else {
        1.0
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RenderMode {
    Occlusion,
    Max,
}

/// A rendered frame before noise: intensity (grey levels), index of the
/// visible bead per pixel (u32::MAX: none), and the summed chord length
/// through all beads per pixel (m) for the true eps_3D.
pub struct Rendered {
    pub img: Img,
    pub visible: Vec<u32>,
    pub chord_m: Vec<f32>,
}

/// Render beads (no noise); `depth_m` is the bed depth D. With
/// `blur_samples` > 1 the intensity is averaged over that many positions
/// across the exposure (x + v t, t in [-exposure/2, exposure/2]); the
/// visible index and chords are those of the mid-exposure positions.
pub fn render(cam: &CameraDef, beads: &[Bead], depth_m: f64, mode: RenderMode, blur_samples: usize) -> Rendered {
    let (w, h) = (cam.width_px, cam.height_px);
    let m = cam.magnification_px_per_m;
    let fs = cam.full_scale();
    let band = 32usize;
    let nb = h.div_ceil(band);
    let ns = blur_samples.max(1);
    // per band: beads overlapping it (in index order: deterministic)
    let mut bins: Vec<Vec<u32>> = vec![Vec::new(); nb];
    let reach = |b: &Bead| b.vel.iter().map(|v| v.abs()).fold(0.0, f64::max) * cam.exposure_s * 0.5 * m;
    for (k, b) in beads.iter().enumerate() {
        let (_, py) = cam.project(b.x, b.z);
        let rp = b.r * m + if ns > 1 { reach(b) } else { 0.0 } + 1.0;
        let r0 = ((py - rp).floor().max(0.0)) as usize;
        let r1 = (py + rp).ceil();
        if r1 < 0.0 || r0 >= h {
            continue;
        }
        let r1 = (r1 as usize).min(h - 1);
        for bin in &mut bins[r0 / band..=r1 / band] {
            bin.push(k as u32);
        }
    }
    let illum: Vec<f32> = (0..w * h).map(|i| cam.illumination(i % w, i / w) as f32).collect();
    let peak = |b: &Bead| -> f64 {
        let f = cam.front_brightness;
        let span = (depth_m - 2.0 * b.r).max(1e-12);
        let s = ((b.y - b.r) / span).clamp(0.0, 1.0);
        fs * (f - (f - cam.back_brightness * f) * s) * b.shade
    };
    let results: Vec<(Vec<f32>, Vec<u32>, Vec<f32>)> = (0..nb)
        .into_par_iter()
        .map(|bi| {
            let rr0 = bi * band;
            let rr1 = ((bi + 1) * band).min(h);
            let nrow = rr1 - rr0;
            let mut inten = vec![0f32; nrow * w];
            let mut vis = vec![u32::MAX; nrow * w];
            let mut chord = vec![0f32; nrow * w];
            let mut zbuf = vec![f64::INFINITY; nrow * w];
            let mut acc = vec![0f32; nrow * w];
            for s in 0..ns {
                let tt = if ns > 1 { ((s as f64 + 0.5) / ns as f64 - 0.5) * cam.exposure_s } else { 0.0 };
                let mid = ns == 1 || s == ns / 2;
                zbuf.iter_mut().for_each(|z| *z = f64::INFINITY);
                acc.iter_mut().for_each(|a| *a = 0.0);
                let mut vis_s = vec![u32::MAX; nrow * w];
                for &k in &bins[bi] {
                    let b = &beads[k as usize];
                    let (bx, bz) = (b.x + b.vel[0] * tt, b.z + b.vel[2] * tt);
                    let by = b.y + b.vel[1] * tt;
                    let (px, py) = cam.project(bx, bz);
                    let rp = b.r * m;
                    let i0 = peak(&Bead { y: by, ..*b }) as f32;
                    let c0 = ((px - rp).floor().max(0.0)) as usize;
                    let c1 = (px + rp).ceil().min(w as f64 - 1.0);
                    if c1 < 0.0 {
                        continue;
                    }
                    let c1 = c1 as usize;
                    let y0 = ((py - rp).floor().max(rr0 as f64)) as usize;
                    let y1 = (py + rp).ceil().min(rr1 as f64 - 1.0);
                    if y1 < rr0 as f64 {
                        continue;
                    }
                    let y1 = y1 as usize;
                    let inv_r2 = 1.0 / (rp * rp);
                    for r in y0..=y1 {
                        let dy = r as f64 - py;
                        for c in c0..=c1 {
                            let dx = c as f64 - px;
                            let rho2 = (dx * dx + dy * dy) * inv_r2;
                            if rho2 >= 1.0 {
                                continue;
                            }
                            let o = (r - rr0) * w + c;
                            let depth = by - b.r * (1.0 - rho2).sqrt();
                            let val = i0 * (-2.0 * rho2 as f32).exp();
                            if mid {
                                chord[o] += (2.0 * b.r * (1.0 - rho2).sqrt()) as f32;
                            }
                            match mode {
                                RenderMode::Occlusion => {
                                    if depth < zbuf[o] {
                                        zbuf[o] = depth;
                                        acc[o] = val;
                                        vis_s[o] = b.index;
                                    }
                                }
                                RenderMode::Max => {
                                    if val > acc[o] {
                                        acc[o] = val;
                                        vis_s[o] = b.index;
                                    }
                                }
                            }
                        }
                    }
                }
                for (i, a) in acc.iter().enumerate() {
                    inten[i] += a / ns as f32;
                }
                if mid {
                    vis = vis_s;
                }
            }
            for (i, v) in inten.iter_mut().enumerate() {
                *v *= illum[rr0 * w + i];
            }
            (inten, vis, chord)
        })
        .collect();
    let mut img = Img::new(w, h);
    let mut visible = vec![u32::MAX; w * h];
    let mut chord_m = vec![0f32; w * h];
    for (bi, (i, v, c)) in results.into_iter().enumerate() {
        let o = bi * band * w;
        img.data[o..o + i.len()].copy_from_slice(&i);
        visible[o..o + v.len()].copy_from_slice(&v);
        chord_m[o..o + c.len()].copy_from_slice(&c);
    }
    Rendered { img, visible, chord_m }
}

/// Camera noise and quantisation: background, shot noise (Gaussian
/// approximation of Poisson with `gain_e_per_dn` electrons per grey level),
/// read noise, rounding, saturation at full scale.
pub fn expose(cam: &CameraDef, img: &Img, seed: u64) -> Img {
    let fs = cam.full_scale();
    let bg = cam.background * fs;
    let w = img.w;
    let mut out = img.clone();
    out.data.par_chunks_mut(w).enumerate().for_each(|(r, row)| {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed ^ (r as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        for v in row.iter_mut() {
            let s = *v as f64 + bg;
            let mut var = cam.read_noise_dn * cam.read_noise_dn;
            if cam.gain_e_per_dn > 0.0 {
                var += s.max(0.0) / cam.gain_e_per_dn;
            }
            let n: f64 = StandardNormal.sample(&mut rng);
            *v = (s + var.sqrt() * n).round().clamp(0.0, fs) as f32;
        }
    });
    out
}

/// The flat-field calibration frame (a white target at the front wall
/// imaged like a front bead's peak) and the dark frame, each the mean of
/// `n` exposures.
pub fn calibration_frames(cam: &CameraDef, n: usize, seed: u64) -> (Img, Img) {
    let (w, h) = (cam.width_px, cam.height_px);
    let fs = cam.full_scale();
    let mut white = Img::new(w, h);
    for r in 0..h {
        for c in 0..w {
            white.data[r * w + c] = (cam.front_brightness * fs * cam.illumination(c, r)) as f32;
        }
    }
    let dark0 = Img::new(w, h);
    let mut flat = Img::new(w, h);
    let mut dark = Img::new(w, h);
    for k in 0..n.max(1) {
        let f = expose(cam, &white, seed.wrapping_add(2 * k as u64 + 1));
        let d = expose(cam, &dark0, seed.wrapping_add(2 * k as u64 + 2));
        for i in 0..w * h {
            flat.data[i] += f.data[i] / n.max(1) as f32;
            dark.data[i] += d.data[i] / n.max(1) as f32;
        }
    }
    (flat, dark)
}

/// The beads of one frame: positions, radii and velocities (SI), the
/// particles' ids and masses (kg), at simulated time `t` (s); their
/// moisture contents X_w (kg/kg) when the camera sees wet beads (else empty).
pub struct Snapshot {
    pub t: f64,
    pub beads: Vec<Bead>,
    pub ids: Vec<u32>,
    pub mass: Vec<f64>,
    pub x_w: Vec<f64>,
}

impl Snapshot {
    /// The snapshot of a run's particles at time `t`, s; with `wet` =
    /// (darkening k, X_w per particle) the beads are shaded by [`wet_shade`].
    pub fn of_particles(t: f64, p: &crate::dem::particles::Particles, wet: Option<(f64, &[f64])>) -> Self {
        let shade = |k: usize| wet.map_or(1.0, |(d, x)| wet_shade(d, x[k]));
        let beads = (0..p.len())
            .map(|k| Bead {
                x: p.pos[k][0],
                y: p.pos[k][1],
                z: p.pos[k][2],
                r: p.radius[k],
                vel: [p.vel[k][0], p.vel[k][1], p.vel[k][2]],
                index: k as u32,
                shade: shade(k),
            })
            .collect();
        Snapshot { t, beads, ids: p.id.clone(), mass: p.mass.clone(), x_w: wet.map_or_else(Vec::new, |(_, x)| x.to_vec()) }
    }
}

/// How the beads are imaged: bed depth D (m), occlusion rule, positions
/// averaged over the exposure.
#[derive(Debug, Clone, Copy)]
pub struct Optics {
    pub depth_m: f64,
    pub mode: RenderMode,
    pub blur_samples: usize,
}

/// A recorded frame pair and its noise-free renderings (for the truth).
pub struct FramePair {
    pub rendered_a: Rendered,
    pub rendered_b: Rendered,
    pub a: Img,
    pub b: Img,
}

/// The noise seeds of frames A and B of pair k of a run with `seed`.
pub fn pair_seeds(seed: u64, k: usize) -> (u64, u64) {
    let base = seed.wrapping_mul(1_000_003);
    (base.wrapping_add(2 * k as u64), base.wrapping_add(2 * k as u64 + 1))
}

/// Render and expose the two snapshots of a pair.
pub fn record_pair(cam: &CameraDef, optics: Optics, a: &Snapshot, b: &Snapshot, seeds: (u64, u64)) -> FramePair {
    let rendered_a = render(cam, &a.beads, optics.depth_m, optics.mode, optics.blur_samples);
    let rendered_b = render(cam, &b.beads, optics.depth_m, optics.mode, optics.blur_samples);
    let fa = expose(cam, &rendered_a.img, seeds.0);
    let fb = expose(cam, &rendered_b.img, seeds.1);
    FramePair { rendered_a, rendered_b, a: fa, b: fb }
}
