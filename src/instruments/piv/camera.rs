//! Camera definitions (instruments/camera_*.toml) and the renderer of
//! opaque beads (instruments.md, PIV emulator).
//!
//! Projection: the camera looks through the front wall (y = 0) along +y at
//! the x-z plane; image x = (x - x0) M - 1/2, image y = (z1 - z) M - 1/2
//! with M the magnification (px/m), (x0, z0) the lower-left corner of the
//! field of view and z1 = z0 + H / M (pixel-centre convention).
//!
//! Each bead is a Gaussian blob over its projected disc (e^-2 at the rim,
//! i.e. e^-2 diameter = projected diameter) with peak intensity falling
//! linearly with depth: I0 = FS [f - (f - b f) (y - r) / (D - 2r)], f the
//! front brightness and b the back/front ratio. Opaque beads: per pixel
//! the bead whose surface is nearest the front wall wins (exact sphere
//! surface depth y - sqrt(r^2 - rho^2)); "max" mode keeps the brightest
//! instead. Black back wall (background level only).

use super::image::Img;
use crate::error::InputError;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;
use serde::Deserialize;
use std::path::Path;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraDef {
    pub name: String,
    pub width_px: usize,
    pub height_px: usize,
    pub bits: u32,
    pub frame_rate_hz: f64,
    pub exposure_s: f64,
    pub magnification_px_per_m: f64,
    pub fov_origin_m: [f64; 2],
    pub front_brightness: f64,
    pub back_brightness: f64,
    #[serde(default)]
    pub illumination_gradient: [f64; 2],
    #[serde(default)]
    pub vignetting: f64,
    #[serde(default)]
    pub background: f64,
    #[serde(default)]
    pub read_noise_dn: f64,
    #[serde(default)]
    pub gain_e_per_dn: f64,
}

impl CameraDef {
    pub fn load(path: &Path) -> Result<Self, InputError> {
        let text = std::fs::read_to_string(path).map_err(|e| InputError::new(path, "", format!("cannot read camera definition: {e}")))?;
        let v: toml::Value = toml::from_str(&text).map_err(|e| InputError::new(path, "", e.to_string()))?;
        let c: CameraDef = crate::instruments::parse_table(path, &v, "").map_err(|e| InputError::new(path, e.field.trim_start_matches('.'), e.problem))?;
        c.validate(path)?;
        Ok(c)
    }

    pub fn validate(&self, path: &Path) -> Result<(), InputError> {
        let bad = |f: &str, m: String| Err(InputError::new(path, f, m));
        if !(16..=8192).contains(&self.width_px) || !(16..=8192).contains(&self.height_px) {
            return bad("width_px/height_px", format!("{} x {} must be 16..8192 px", self.width_px, self.height_px));
        }
        if !(8..=16).contains(&self.bits) {
            return bad("bits", format!("{} must be 8..16", self.bits));
        }
        if !(self.frame_rate_hz > 0.0) {
            return bad("frame_rate_hz", "must be > 0".into());
        }
        if !(self.exposure_s >= 0.0 && self.exposure_s <= 1.0 / self.frame_rate_hz) {
            return bad("exposure_s", format!("{} s must be in [0, 1/frame_rate]", self.exposure_s));
        }
        if !(self.magnification_px_per_m > 0.0) {
            return bad("magnification_px_per_m", "must be > 0".into());
        }
        if !(self.front_brightness > 0.0 && self.front_brightness <= 1.0) {
            return bad("front_brightness", "must be in (0, 1]".into());
        }
        if !(self.back_brightness >= 0.0 && self.back_brightness <= 1.0) {
            return bad("back_brightness", "must be in [0, 1]".into());
        }
        if !(self.background >= 0.0 && self.background < 0.5) {
            return bad("background", "must be in [0, 0.5)".into());
        }
        if !(self.read_noise_dn >= 0.0) || !(self.gain_e_per_dn >= 0.0) {
            return bad("read_noise_dn/gain_e_per_dn", "must be >= 0".into());
        }
        if self.illumination_gradient.iter().any(|g| !(g.abs() < 1.0)) || !(self.vignetting >= 0.0 && self.vignetting < 1.0) {
            return bad("illumination_gradient/vignetting", "must be in (-1, 1) / [0, 1)".into());
        }
        Ok(())
    }

    pub fn full_scale(&self) -> f64 {
        ((1u64 << self.bits) - 1) as f64
    }

    /// Frame separation, s (1 / frame rate).
    pub fn dt(&self) -> f64 {
        1.0 / self.frame_rate_hz
    }

    /// Noise standard deviation of a particle-free pixel (background level
    /// only), grey levels: read noise and shot noise (`expose`).
    pub fn background_noise_dn(&self) -> f64 {
        let bg = self.background * self.full_scale();
        let shot = if self.gain_e_per_dn > 0.0 { bg / self.gain_e_per_dn } else { 0.0 };
        (self.read_noise_dn * self.read_noise_dn + shot).sqrt()
    }

    /// (x, z) in m -> image (x, y) in px.
    pub fn project(&self, x: f64, z: f64) -> (f64, f64) {
        let m = self.magnification_px_per_m;
        let z1 = self.fov_origin_m[1] + self.height_px as f64 / m;
        ((x - self.fov_origin_m[0]) * m - 0.5, (z1 - z) * m - 0.5)
    }

    /// Relative illumination at pixel (c, r): 1 + gradient + radial fall-off.
    pub fn illumination(&self, c: usize, r: usize) -> f64 {
        let xn = (c as f64 + 0.5) / self.width_px as f64 - 0.5;
        let yn = (r as f64 + 0.5) / self.height_px as f64 - 0.5;
        (1.0 + self.illumination_gradient[0] * xn * 2.0 * 0.5 + self.illumination_gradient[1] * yn) * (1.0 - self.vignetting * 2.0 * (xn * xn + yn * yn))
    }
}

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
        for bi in r0 / band..=r1 / band {
            bins[bi].push(k as u32);
        }
    }
    let illum: Vec<f32> = (0..w * h).map(|i| cam.illumination(i % w, i / w) as f32).collect();
    let peak = |b: &Bead| -> f64 {
        let f = cam.front_brightness;
        let span = (depth_m - 2.0 * b.r).max(1e-12);
        let s = ((b.y - b.r) / span).clamp(0.0, 1.0);
        fs * (f - (f - cam.back_brightness * f) * s)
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
